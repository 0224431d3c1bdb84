//! Leaf-disc segmentation of GROWSCREEN 3D (the seed's §5.4 and Appendix S1), step by step:
//!
//! 1. flat-field correction with a reference (background) image;
//! 2. a mask from minimum and maximum gray thresholds;
//! 3. erosion by thresholding the distance transform (mask pixels closer than 10 px to the
//!    mask's border are discarded), so touching discs and debris separate; the centroid of
//!    each remaining component is a candidate;
//! 4. the radial profile ∂A2D/∂r of the (uneroded) mask around the centroid: the disc bound
//!    `r_max` is the first radius where the ring holds fewer than 0.6 × 2πr mask pixels. The
//!    disc itself is the mask reconstructed from the eroded core (mask pixels within the
//!    erosion depth of it), bounded by 1.5 `r_max`: cutting at `r_max`, as the seed's profile
//!    would, truncates the ends of a disc seen at an angle (an ellipse; 11 % of the area of a
//!    disc inclined by 36°, measured), while the reconstruction keeps its outline and still
//!    leaves thin attachments (stalks, < 2 × the erosion depth wide) cut;
//! 5. candidates of the two images of a stereo pair matched by their expected centroid
//!    disparity (650 ± 100 px);
//! 6. plant ids: a disc keeps the id of a known disc within 360 px;
//! 7. A2D as the pixel count of the first image's disc mask;
//! 8. ROI crops of image and mask.

use phyllo_image::filter::distance::distance_transform;
use phyllo_image::label::{Connectivity, label_components};
use phyllo_image::{GrayF32, Image, Mask, Rect};

/// Settings of the segmentation (the seed's values by default).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscParams {
    /// Smallest gray value (after flat-field correction) of disc pixels.
    pub min_gray: f32,
    /// Largest gray value of disc pixels.
    pub max_gray: f32,
    /// Erosion depth (px): mask pixels closer than this to the mask's border are dropped
    /// when finding candidates. The seed: 10.
    pub erosion_px: f32,
    /// Ring fill below which the radial profile ends the disc (× 2πr). The seed: 0.6.
    pub ring_fraction: f64,
    /// Smallest disc (px of A2D); smaller candidates are debris.
    pub min_area_px: usize,
    /// Expected centroid disparity x_first − x_second between the images of a pair (px).
    /// The seed: 650. Not a settings key: the disc pipeline takes it from its disparity range.
    #[serde(skip)]
    pub expected_disparity_px: f64,
    /// Accepted deviation from it (px). The seed: 100.
    pub disparity_tolerance_px: f64,
    /// Largest vertical centroid offset between the images of a pair (px).
    pub max_dy_px: f64,
    /// A disc within this distance (px) of a known disc is the same plant. The seed: 360.
    pub track_radius_px: f64,
    /// Margin (px) around the disc's bounding box in the ROI crops.
    pub roi_margin_px: usize,
}

impl Default for DiscParams {
    fn default() -> Self {
        Self {
            min_gray: 100.0,
            max_gray: 255.0,
            erosion_px: 10.0,
            ring_fraction: 0.6,
            min_area_px: 500,
            expected_disparity_px: 650.0,
            disparity_tolerance_px: 100.0,
            max_dy_px: 50.0,
            track_radius_px: 360.0,
            roi_margin_px: 20,
        }
    }
}

/// Why segmentation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DiscError {
    /// Image and reference differ in size.
    #[error("the image is {}×{} px but the reference is {}×{} px", image.0, image.1, reference.0, reference.1)]
    ReferenceSize {
        /// Image size.
        image: (usize, usize),
        /// Reference size.
        reference: (usize, usize),
    },
    /// A parameter is out of range.
    #[error("invalid {name}: {reason}")]
    Parameter {
        /// The parameter.
        name: &'static str,
        /// What is required.
        reason: &'static str,
    },
}

/// Step 1: `image × mean(reference) / reference` (0 where the reference is not positive).
pub fn flat_field(image: &GrayF32, reference: &GrayF32) -> Result<GrayF32, DiscError> {
    if image.size() != reference.size() {
        return Err(DiscError::ReferenceSize {
            image: image.size(),
            reference: reference.size(),
        });
    }
    let finite: Vec<f64> = reference
        .as_slice()
        .iter()
        .filter(|v| v.is_finite() && **v > 0.0)
        .map(|v| f64::from(*v))
        .collect();
    let mean = if finite.is_empty() {
        1.0
    } else {
        finite.iter().sum::<f64>() / finite.len() as f64
    } as f32;
    let mut out = image.clone();
    for (o, r) in out.as_mut_slice().iter_mut().zip(reference.as_slice()) {
        *o = if *r > 0.0 { *o * mean / r } else { 0.0 };
    }
    Ok(out)
}

/// One segmented disc in one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Disc {
    /// Centroid of the eroded candidate (px).
    pub centroid_px: (f64, f64),
    /// Radius where the radial profile ends the disc (px).
    pub r_max_px: f64,
    /// The disc's mask pixels within `roi` (same size as `roi`).
    pub mask: Mask,
    /// Where `mask` lies in the image (the disc's bounding box plus the margin, clipped).
    pub roi: Rect,
    /// A2D: the disc's mask pixels.
    pub a2d_px: usize,
}

fn check(p: &DiscParams) -> Result<(), DiscError> {
    if p.min_gray.is_nan() || p.max_gray.is_nan() || p.min_gray > p.max_gray {
        return Err(DiscError::Parameter {
            name: "min_gray/max_gray",
            reason: "min_gray must not exceed max_gray",
        });
    }
    let ok = p.erosion_px >= 0.0 && p.ring_fraction > 0.0 && p.ring_fraction < 1.0;
    if !ok {
        return Err(DiscError::Parameter {
            name: "erosion_px/ring_fraction",
            reason: "erosion ≥ 0 and 0 < ring fraction < 1",
        });
    }
    Ok(())
}

/// Steps 2–4 and 7–8 on one (flat-field corrected) image: its discs, ordered by their
/// centroids (y, then x).
pub fn segment_discs(image: &GrayF32, p: &DiscParams) -> Result<Vec<Disc>, DiscError> {
    check(p)?;
    let (w, h) = image.size();
    let mask = image.map(|v| v >= p.min_gray && v <= p.max_gray);
    let dist = distance_transform(&mask);
    let eroded = dist.map(|d| d >= p.erosion_px.max(0.5));
    let labels = label_components(&eroded, Connectivity::Eight);
    let mut discs = Vec::new();
    for comp in &labels.components {
        let (cx, cy) = comp.centroid_px;
        // Radial profile of the mask around the centroid, ring r = [r, r + 1).
        let r_limit = (w.max(h)) as f64;
        let mut ring = Vec::new();
        let reach = |r: usize| -> Rect {
            let x0 = (cx - r as f64).floor().max(0.0) as usize;
            let y0 = (cy - r as f64).floor().max(0.0) as usize;
            let x1 = ((cx + r as f64).ceil() as usize + 1).min(w);
            let y1 = ((cy + r as f64).ceil() as usize + 1).min(h);
            Rect {
                x: x0,
                y: y0,
                width: x1 - x0,
                height: y1 - y0,
            }
        };
        // Grow the profile until it ends (doubling the scanned window).
        let mut r_max = None;
        let mut span = 64usize;
        while r_max.is_none() && (span as f64) < 2.0 * r_limit {
            let b = reach(span);
            ring.clear();
            ring.resize(span + 1, 0usize);
            for y in b.y..b.y + b.height {
                for x in b.x..b.x + b.width {
                    if !mask[(x, y)] {
                        continue;
                    }
                    let r = (x as f64 - cx).hypot(y as f64 - cy).floor() as usize;
                    if r <= span {
                        ring[r] += 1;
                    }
                }
            }
            r_max = (1..span).find(|&r| {
                (ring[r] as f64) < p.ring_fraction * std::f64::consts::TAU * (r as f64 + 0.5)
            });
            span *= 2;
        }
        let Some(r_max) = r_max else { continue };
        let r_max = r_max as f64;
        // The disc: the mask reconstructed from the eroded core (mask pixels within the
        // erosion depth of the core), which restores the disc's own outline, elliptic ones
        // seen at an angle included, while thin attachments stay cut; bounded by 1.5 r_max.
        let grow = p.erosion_px.ceil() as usize + 2;
        let cb = comp.bbox;
        let b = Rect {
            x: cb.x.saturating_sub(grow),
            y: cb.y.saturating_sub(grow),
            width: (cb.x + cb.width + grow).min(w) - cb.x.saturating_sub(grow),
            height: (cb.y + cb.height + grow).min(h) - cb.y.saturating_sub(grow),
        };
        let not_core = Image::from_fn(b.width, b.height, |x, y| {
            labels.image[(x + b.x, y + b.y)] != comp.label
        });
        let to_core = distance_transform(&not_core);
        let reach_px = p.erosion_px + 0.5;
        let mut disc_mask = Image::new(b.width, b.height, false);
        let mut area = 0usize;
        let (mut x_lo, mut y_lo, mut x_hi, mut y_hi) = (usize::MAX, usize::MAX, 0, 0);
        for y in b.y..b.y + b.height {
            for x in b.x..b.x + b.width {
                if mask[(x, y)]
                    && to_core[(x - b.x, y - b.y)] <= reach_px
                    && (x as f64 - cx).hypot(y as f64 - cy) < 1.5 * r_max
                {
                    disc_mask[(x - b.x, y - b.y)] = true;
                    area += 1;
                    x_lo = x_lo.min(x);
                    y_lo = y_lo.min(y);
                    x_hi = x_hi.max(x);
                    y_hi = y_hi.max(y);
                }
            }
        }
        if area < p.min_area_px.max(1) {
            continue;
        }
        // The ROI: the disc's bounding box plus the margin.
        let m = p.roi_margin_px;
        let roi = Rect {
            x: x_lo.saturating_sub(m),
            y: y_lo.saturating_sub(m),
            width: (x_hi + m + 1).min(w) - x_lo.saturating_sub(m),
            height: (y_hi + m + 1).min(h) - y_lo.saturating_sub(m),
        };
        let mask_roi = Image::from_fn(roi.width, roi.height, |x, y| {
            let (gx, gy) = (x + roi.x, y + roi.y);
            gx >= b.x
                && gy >= b.y
                && gx < b.x + b.width
                && gy < b.y + b.height
                && disc_mask[(gx - b.x, gy - b.y)]
        });
        discs.push(Disc {
            centroid_px: (cx, cy),
            r_max_px: r_max,
            mask: mask_roi,
            roi,
            a2d_px: area,
        });
    }
    discs.sort_by(|a, b| {
        a.centroid_px
            .1
            .total_cmp(&b.centroid_px.1)
            .then(a.centroid_px.0.total_cmp(&b.centroid_px.0))
    });
    Ok(discs)
}

/// Step 5: for each disc of the first image, the disc of the second whose centroid lies at
/// the expected disparity (within the tolerance, and within `max_dy_px` vertically), or
/// `None` (the pair is INVALID for that disc).
pub fn match_discs(first: &[Disc], second: &[Disc], p: &DiscParams) -> Vec<Option<usize>> {
    first
        .iter()
        .map(|a| {
            second
                .iter()
                .enumerate()
                .filter_map(|(j, b)| {
                    let dx = a.centroid_px.0 - b.centroid_px.0 - p.expected_disparity_px;
                    let dy = a.centroid_px.1 - b.centroid_px.1;
                    (dx.abs() <= p.disparity_tolerance_px && dy.abs() <= p.max_dy_px)
                        .then_some((j, dx.hypot(dy)))
                })
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .map(|(j, _)| j)
        })
        .collect()
}

/// Step 6: the id of the known disc (id, centroid) nearest to `centroid_px` within
/// `radius_px`, if any.
pub fn track(known: &[(u64, (f64, f64))], centroid_px: (f64, f64), radius_px: f64) -> Option<u64> {
    known
        .iter()
        .map(|(id, c)| (*id, (c.0 - centroid_px.0).hypot(c.1 - centroid_px.1)))
        .filter(|(_, d)| *d <= radius_px)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(id, _)| id)
}

/// Step 8: the ROI of `image` (a copy).
pub fn crop(image: &GrayF32, roi: Rect) -> GrayF32 {
    Image::from_fn(roi.width, roi.height, |x, y| image[(x + roi.x, y + roi.y)])
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "tests fail loudly")]
mod tests {
    use super::*;

    fn scene(discs: &[(f64, f64, f64)]) -> GrayF32 {
        GrayF32::from_fn(640, 400, |x, y| {
            let inside = discs
                .iter()
                .any(|&(cx, cy, r)| (x as f64 - cx).hypot(y as f64 - cy) < r);
            if inside { 200.0 } else { 30.0 }
        })
    }

    #[test]
    fn finds_discs_their_area_and_pairs() {
        let left = scene(&[(480.0, 120.0, 60.0), (520.0, 300.0, 45.0)]);
        let right = scene(&[(480.0 - 350.0, 122.0, 60.0), (520.0 - 352.0, 301.0, 45.0)]);
        let p = DiscParams {
            expected_disparity_px: 350.0,
            ..DiscParams::default()
        };
        let l = segment_discs(&left, &p).unwrap();
        let r = segment_discs(&right, &p).unwrap();
        assert_eq!(l.len(), 2);
        let truth = std::f64::consts::PI * 60.0 * 60.0;
        assert!(
            ((l[0].a2d_px as f64) - truth).abs() / truth < 0.01,
            "{}",
            l[0].a2d_px
        );
        assert!((l[0].r_max_px - 60.0).abs() <= 1.5, "{}", l[0].r_max_px);
        assert_eq!(match_discs(&l, &r, &p), vec![Some(0), Some(1)]);
        let none = DiscParams {
            expected_disparity_px: 650.0,
            ..p.clone()
        };
        assert_eq!(match_discs(&l, &r, &none), vec![None, None]);
        assert_eq!(
            track(
                &[(7, (478.0, 118.0)), (9, (100.0, 100.0))],
                l[0].centroid_px,
                360.0
            ),
            Some(7)
        );
        assert_eq!(crop(&left, l[0].roi).size(), l[0].mask.size());
    }

    #[test]
    fn touching_discs_separate_and_a_stalk_is_cut() {
        // Two touching discs and a thin stalk: the erosion splits them, the radial profile
        // bounds each.
        let mut img = scene(&[(200.0, 200.0, 60.0), (319.5, 200.0, 60.0)]);
        for y in 195..205 {
            for x in 380..600 {
                img[(x, y)] = 200.0;
            }
        }
        let d = segment_discs(&img, &DiscParams::default()).unwrap();
        assert_eq!(
            d.len(),
            2,
            "{:?}",
            d.iter().map(|d| d.centroid_px).collect::<Vec<_>>()
        );
        for disc in &d {
            let truth = std::f64::consts::PI * 3600.0;
            let err = (disc.a2d_px as f64 - truth).abs() / truth;
            assert!(err < 0.03, "{} vs {truth}", disc.a2d_px);
        }
    }

    #[test]
    fn flat_field_removes_vignetting() {
        let reference = GrayF32::from_fn(100, 80, |x, _| 200.0 - x as f32);
        let image = GrayF32::from_fn(100, 80, |x, _| 0.5 * (200.0 - x as f32));
        let f = flat_field(&image, &reference).unwrap();
        let (lo, hi) = f.finite_range().unwrap();
        assert!((hi - lo).abs() < 1e-3);
        assert!(flat_field(&image, &GrayF32::new(10, 10, 1.0)).is_err());
    }
}
