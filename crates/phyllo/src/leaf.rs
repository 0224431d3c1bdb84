//! Leaf patches: the 3D points of labelled image regions, their planes and angles.
//!
//! A patch is a set of pixels of the (rectified) left image with a label (a segment, a manual
//! polygon, a synthetic object id). Its points come from the point map, its plane from the
//! seeded RANSAC + PCA fit of [`phyllo_geometry::plane`], its 3D area from the triangles of
//! the pixel grid ([`phyllo_geometry::area`]).

use std::collections::BTreeMap;

use nalgebra::Vector3;
use phyllo_geometry::plane::{PlaneFit, RansacParams, fit_plane};
use phyllo_image::Image;

use crate::formats::rois::Region;

/// One patch's geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// The label.
    pub id: u32,
    /// Pixels of the patch with a valid 3D point.
    pub pixels_with_points: usize,
    /// Pixels of the patch.
    pub pixels: usize,
    /// The plane, when at least 3 points were found.
    pub plane: Option<PlaneFit>,
    /// 3D area of the patch surface (mm²): every pixel of the patch (with or without a
    /// disparity) projected along its ray onto the fitted plane; NaN without a plane.
    pub area_mm2: f64,
    /// 3D area from the point map's own triangles (mm²; holes where the disparity is
    /// missing do not count).
    pub mesh_area_mm2: f64,
    /// The mean pixel position of the patch in the left image (px).
    pub centroid_px: [f64; 2],
    /// Where the patch's normal ends in the left image (px): the projection of the plane
    /// centroid moved along the normal (turned towards the camera) by half the square root of
    /// the patch's area. For drawing; `None` without a plane or behind the camera.
    pub normal_tip_px: Option<[f64; 2]>,
}

/// Pinhole constants of the point map's camera for
/// [`plane_footprint_area_mm2`](phyllo_geometry::area::plane_footprint_area_mm2): (f, cx, cy)
/// in px.
pub type PinholePx = (f64, f64, f64);

/// One label's pixels and points, gathered in one pass over the image.
#[derive(Default)]
struct Group {
    pixels: Vec<(usize, usize)>,
    points: Vec<Vector3<f64>>,
}

/// Fits a plane to every labelled patch of a point map (label 0 = none); `camera` gives the
/// plane-projected area. Each patch's work is confined to its own pixels and bounding box.
pub fn fit_patches(
    points: &Image<[f32; 3]>,
    labels: &Image<u32>,
    ransac: &RansacParams,
    camera: PinholePx,
) -> Vec<Patch> {
    let (w, h) = points.size();
    let mut groups: BTreeMap<u32, Group> = BTreeMap::new();
    for y in 0..h {
        for x in 0..w {
            let id = labels[(x, y)];
            if id == 0 {
                continue;
            }
            let g = groups.entry(id).or_default();
            g.pixels.push((x, y));
            let p = points[(x, y)];
            if p.iter().all(|v| v.is_finite()) {
                g.points.push(Vector3::new(
                    f64::from(p[0]),
                    f64::from(p[1]),
                    f64::from(p[2]),
                ));
            }
        }
    }
    groups
        .into_iter()
        .map(|(id, g)| {
            // The mesh area on the patch's bounding box (its triangles lie inside it).
            let (x0, y0, x1, y1) = g
                .pixels
                .iter()
                .fold((usize::MAX, usize::MAX, 0, 0), |b, &(x, y)| {
                    (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y))
                });
            let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
            let mask = Image::from_fn(bw, bh, |x, y| labels[(x0 + x, y0 + y)] == id);
            let crop = Image::from_fn(bw, bh, |x, y| points[(x0 + x, y0 + y)]);
            let (mesh_area_mm2, _) = phyllo_geometry::area::point_map_area_mm2(
                &crop,
                &mask,
                1,
                phyllo_geometry::area::Boundary::InsideVertices,
            );
            let params = RansacParams {
                seed: ransac.seed ^ u64::from(id),
                ..*ransac
            };
            let plane = fit_plane(&g.points, &params);
            let area_mm2 = plane.as_ref().map_or(f64::NAN, |f| {
                phyllo_geometry::area::plane_footprint_area_mm2(
                    &g.pixels,
                    &f.normal,
                    &f.centroid_mm,
                    camera.0,
                    camera.1,
                    camera.2,
                )
            });
            let n = g.pixels.len().max(1) as f64;
            let centroid_px = g.pixels.iter().fold([0.0, 0.0], |c, &(x, y)| {
                [c[0] + x as f64 / n, c[1] + y as f64 / n]
            });
            let normal_tip_px = plane.as_ref().and_then(|f| {
                let towards = if f.normal.dot(&f.centroid_mm) > 0.0 {
                    -f.normal
                } else {
                    f.normal
                };
                let len = 0.5 * area_mm2.max(0.0).sqrt();
                let tip = f.centroid_mm + towards * len;
                (tip.z > 1e-6).then(|| {
                    [
                        camera.0 * tip.x / tip.z + camera.1,
                        camera.0 * tip.y / tip.z + camera.2,
                    ]
                })
            });
            Patch {
                id,
                pixels_with_points: g.points.len(),
                pixels: g.pixels.len(),
                plane,
                area_mm2,
                mesh_area_mm2,
                centroid_px,
                normal_tip_px,
            }
        })
        .collect()
}

/// The dissertation's automatic patch filters (Biskup 2009, §5.1, Fig. 2 legend), all
/// configurable (the `[filters]` table of the leaf-angle settings).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PatchFilters {
    /// Largest plane-fit variance (mm²). Seed: 1.
    pub max_variance_mm2: f64,
    /// Allowed 3D area (mm²). Seed: 200–5000.
    pub area_mm2: (f64, f64),
    /// Largest zenith (degrees). Seed: 80.
    pub max_zenith_deg: f64,
    /// Allowed segment size (px) at 691 × 461 px; scaled with the image area. Seed: 100–1000.
    pub pixels_at_691x461: (f64, f64),
    /// Smallest share of RANSAC inliers. Seed: 0.2.
    pub min_inlier_share: f64,
    /// Zenith range (degrees) of the patches that give azimuths. Seed: 20–70.
    pub azimuth_zenith_deg: (f64, f64),
}

impl Default for PatchFilters {
    fn default() -> Self {
        Self {
            max_variance_mm2: 1.0,
            area_mm2: (200.0, 5000.0),
            max_zenith_deg: 80.0,
            pixels_at_691x461: (100.0, 1000.0),
            min_inlier_share: 0.2,
            azimuth_zenith_deg: (20.0, 70.0),
        }
    }
}

/// One patch in the leaf-angle table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PatchRow {
    /// Segment label (or ROI number).
    pub id: u32,
    /// The region's own id, for manual regions.
    pub name: Option<String>,
    /// Pixels of the segment.
    pub pixels: usize,
    /// Pixels with a 3D point.
    pub pixels_with_points: usize,
    /// 3D area (mm²).
    pub area_mm2: f64,
    /// Zenith φ (degrees), NaN without a plane.
    pub zenith_deg: f64,
    /// Azimuth ψ (degrees), when defined and φ is within the azimuth range.
    pub azimuth_deg: Option<f64>,
    /// Plane-fit variance (mm²).
    pub variance_mm2: f64,
    /// Share of RANSAC inliers.
    pub inlier_share: f64,
    /// Whether the patch passed every filter.
    pub kept: bool,
    /// The first filter it failed.
    pub rejected_by: Option<&'static str>,
    /// The plane's centroid (mm, rectified left camera frame), when fitted.
    pub centroid_mm: Option<[f64; 3]>,
    /// The mean pixel position of the patch (px, rectified left image).
    pub centroid_px: [f64; 2],
    /// See [`Patch::normal_tip_px`].
    pub normal_tip_px: Option<[f64; 2]>,
    /// The plane's unit normal in the reference frame (east, north, up), turned upward,
    /// when fitted: what the light model needs (the azimuth is only given within the
    /// azimuth range).
    pub normal_enu: Option<[f64; 3]>,
}

/// The patch filters in the order [`patch_table`] checks them (`rejected_by` names the first
/// one a patch failed).
pub const FILTERS: [&str; 6] = ["plane", "variance", "area", "zenith", "pixels", "inliers"];

/// Applies the angles and filters to fitted patches, for an image of `size` px.
pub fn patch_table(
    patches: &[Patch],
    frame: &phyllo_geometry::plane::ReferenceFrame,
    filters: &PatchFilters,
    size: (usize, usize),
) -> Vec<PatchRow> {
    let scale = (size.0 * size.1) as f64 / (691.0 * 461.0);
    let (pmin, pmax) = (
        filters.pixels_at_691x461.0 * scale,
        filters.pixels_at_691x461.1 * scale,
    );
    patches
        .iter()
        .map(|p| {
            let (zenith, variance, share, normal) = match &p.plane {
                Some(f) => (
                    frame.zenith_deg(&f.normal),
                    f.variance_mm2,
                    f.inlier_share,
                    Some(f.normal),
                ),
                None => (f64::NAN, f64::NAN, 0.0, None),
            };
            // In the order of FILTERS.
            let passed = [
                normal.is_some(),
                variance < filters.max_variance_mm2,
                p.area_mm2 >= filters.area_mm2.0 && p.area_mm2 <= filters.area_mm2.1,
                zenith <= filters.max_zenith_deg,
                (p.pixels as f64) >= pmin && (p.pixels as f64) <= pmax,
                share >= filters.min_inlier_share,
            ];
            let rejected_by = FILTERS.iter().zip(passed).find(|c| !c.1).map(|c| *c.0);
            let azimuth = normal
                .filter(|_| {
                    zenith >= filters.azimuth_zenith_deg.0 && zenith <= filters.azimuth_zenith_deg.1
                })
                .and_then(|n| frame.azimuth_deg(&n));
            PatchRow {
                id: p.id,
                name: None,
                pixels: p.pixels,
                pixels_with_points: p.pixels_with_points,
                area_mm2: p.area_mm2,
                zenith_deg: zenith,
                azimuth_deg: azimuth,
                variance_mm2: variance,
                inlier_share: share,
                kept: rejected_by.is_none(),
                rejected_by,
                centroid_mm: p
                    .plane
                    .as_ref()
                    .map(|f| [f.centroid_mm.x, f.centroid_mm.y, f.centroid_mm.z]),
                centroid_px: p.centroid_px,
                normal_tip_px: p.normal_tip_px,
                normal_enu: normal.map(|n| frame.to_enu(&n)),
            }
        })
        .collect()
}

/// Segments the left image automatically (the seed's §5.1): Felzenszwalb labels, with the
/// pixels outside the foliage mask or without a valid disparity removed.
///
/// With `surface_step_px`, segments are then split where the disparity between 4-neighbours
/// steps by more than that ([`phyllo_segment::surfaces::split_at_steps`]), so that no patch
/// spans two surfaces (not in the seed; [`DEFAULT_SURFACE_STEP_PX`] is phyllo's default).
pub fn automatic_labels(
    left_rgb: &phyllo_image::RgbU8,
    disparity: &phyllo_image::GrayF32,
    foliage: &phyllo_segment::foliage::FoliageParams,
    fh: &phyllo_segment::felzenszwalb::FhParams,
    surface_step_px: Option<f32>,
) -> Image<u32> {
    let mask = phyllo_segment::foliage::foliage_mask(left_rgb, foliage);
    let seg = phyllo_segment::felzenszwalb::segment_rgb(left_rgb, fh);
    let (w, h) = left_rgb.size();
    let labels = Image::from_fn(w, h, |x, y| {
        if mask[(x, y)] && disparity[(x, y)].is_finite() {
            seg.labels[(x, y)] + 1
        } else {
            0
        }
    });
    match surface_step_px {
        Some(step) => phyllo_segment::surfaces::split_at_steps(&labels, disparity, step),
        None => labels,
    }
}

/// phyllo's default largest disparity step inside one leaf patch (px): see
/// [`automatic_labels`]. On four rendered canopies (432 leaflets, parallel rig) the split
/// raises the share of a kept patch's pixels that lie on its main leaflet from 0.83 to 0.89,
/// and cuts the kept patches more than 10° off from 12 to 9 of about 155. It shifts the mean
/// zenith error from −0.1° to −1.0° (median −0.2° to −0.5°).
pub const DEFAULT_SURFACE_STEP_PX: f32 = 1.0;

/// What the analysis of one pair produced (in the rectified left image).
#[derive(Clone, Debug)]
pub struct LeafAngles {
    /// The rectified left image.
    pub left_rgb: phyllo_image::RgbU8,
    /// Disparity (px, NaN invalid).
    pub disparity: phyllo_image::GrayF32,
    /// Segment labels (0 = not foliage or no disparity).
    pub labels: Image<u32>,
    /// Point map (mm) in the rectified left camera's frame.
    pub points: Image<[f32; 3]>,
    /// One row per segment.
    pub rows: Vec<PatchRow>,
    /// The orientation of each manual region with a base and a tip, by region id (`None`
    /// where its plane or an end could not be found).
    pub orientations: Vec<(String, Option<crate::orientation::Orientation>)>,
    /// Seconds per stage: rectify, match, segment, planes.
    pub timings_s: [f64; 4],
    /// The disparities searched (px).
    pub disparities: phyllo_stereo::matcher::DisparitySpan,
}

/// Even-odd point-in-polygon test.
fn inside(poly: &[(f64, f64)], x: f64, y: f64) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a.1 > y) != (b.1 > y) && x < (b.0 - a.0) * (y - a.1) / (b.1 - a.1) + a.0 {
            c = !c;
        }
    }
    c
}

/// Labels (1 + index) of the regions, rasterised in the rectified left image.
pub(crate) fn region_labels(
    regions: &[Region],
    pair: &crate::stereo::StereoPair,
    size: (usize, usize),
) -> Image<u32> {
    let mut labels = Image::new(size.0, size.1, 0u32);
    for (k, r) in regions.iter().enumerate() {
        let poly: Vec<(f64, f64)> = r
            .polygon
            .iter()
            .filter_map(|p| pair.to_rectified_px(p[0], p[1]))
            .collect();
        if poly.len() < 3 {
            continue;
        }
        let (x0, x1) = poly
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let (y0, y1) = poly
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
        for y in (y0.floor().max(0.0) as usize)
            ..=(y1.ceil().max(0.0) as usize).min(size.1.saturating_sub(1))
        {
            for x in (x0.floor().max(0.0) as usize)
                ..=(x1.ceil().max(0.0) as usize).min(size.0.saturating_sub(1))
            {
                if inside(&poly, x as f64, y as f64) {
                    labels[(x, y)] = k as u32 + 1;
                }
            }
        }
    }
    labels
}

/// Shrinks every labelled region by `inset_px`: a pixel closer than that to a pixel of
/// another label, an unlabelled pixel or the image border loses its label (the
/// dissertation drops about 10 px at the edges of its manual regions, at 691 × 461 px,
/// where the stereo points mix leaf and background).
pub fn inset_labels(labels: &Image<u32>, inset_px: f64) -> Image<u32> {
    if inset_px.is_nan() || inset_px <= 0.0 {
        return labels.clone();
    }
    let (w, h) = labels.size();
    let interior = Image::from_fn(w, h, |x, y| {
        let l = labels[(x, y)];
        l != 0
            && x > 0
            && y > 0
            && x + 1 < w
            && y + 1 < h
            && [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)]
                .iter()
                .all(|&q| labels[q] == l)
    });
    let distance = phyllo_image::filter::distance::distance_transform(&interior);
    Image::from_fn(w, h, |x, y| {
        if f64::from(distance[(x, y)]) >= inset_px {
            labels[(x, y)]
        } else {
            0
        }
    })
}

/// Clears the labels of pixels that `exclude` (a mask in the *original* left image's
/// pixels: true = excluded, such as the reference board or a pot) covers, mapping each
/// rectified pixel to its source pixel.
pub fn exclude_labels(
    labels: &mut Image<u32>,
    exclude: &phyllo_image::Mask,
    pair: &crate::stereo::StereoPair,
) {
    let (w, h) = labels.size();
    let (mw, mh) = exclude.size();
    let maps = pair.rectification.as_ref().map(|r| r.maps(false));
    for y in 0..h {
        for x in 0..w {
            let (u, v) = match &maps {
                Some((mx, my)) => (f64::from(mx[(x, y)]).round(), f64::from(my[(x, y)]).round()),
                None => (x as f64, y as f64),
            };
            let inside = u >= 0.0 && v >= 0.0 && (u as usize) < mw && (v as usize) < mh;
            if inside && exclude[(u as usize, v as usize)] {
                labels[(x, y)] = 0;
            }
        }
    }
}

/// The finite 3D point nearest to rectified pixel `(u, v)` within 5 px.
pub(crate) fn point_near(points: &Image<[f32; 3]>, u: f64, v: f64) -> Option<Vector3<f64>> {
    let (w, h) = points.size();
    let mut best: Option<(f64, Vector3<f64>)> = None;
    for dy in -5i64..=5 {
        for dx in -5i64..=5 {
            let (x, y) = (u.round() as i64 + dx, v.round() as i64 + dy);
            if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                continue;
            }
            let p = points[(x as usize, y as usize)];
            let d2 = (dx * dx + dy * dy) as f64;
            if p.iter().all(|c| c.is_finite()) && best.as_ref().is_none_or(|b| d2 < b.0) {
                best = Some((
                    d2,
                    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])),
                ));
            }
        }
    }
    best.map(|b| b.1)
}

impl LeafAngles {
    /// The valid 3D points with their colour and the id of the kept patch they belong to (0
    /// for points outside kept patches), in the rectified left camera's frame (mm).
    pub fn cloud(&self) -> phyllo_geometry::ply::PointCloud {
        let kept: std::collections::BTreeSet<u32> =
            self.rows.iter().filter(|r| r.kept).map(|r| r.id).collect();
        let (w, h) = self.points.size();
        let mut cloud = phyllo_geometry::ply::PointCloud {
            colors: Some(Vec::new()),
            patch_ids: Some(Vec::new()),
            comments: vec![
                "phyllo leaf-angles: points with the id of their leaf patch (0: none)".into(),
                "frame: rectified left camera (x right, y down, z forward); unit: mm".into(),
            ],
            ..phyllo_geometry::ply::PointCloud::default()
        };
        for y in 0..h {
            for x in 0..w {
                let p = self.points[(x, y)];
                if !p.iter().all(|c| c.is_finite()) {
                    continue;
                }
                let label = self.labels[(x, y)];
                cloud.points_mm.push(p);
                if let Some(c) = cloud.colors.as_mut() {
                    c.push(self.left_rgb.get(x, y).unwrap_or([0, 0, 0]));
                }
                if let Some(ids) = cloud.patch_ids.as_mut() {
                    ids.push(if kept.contains(&label) {
                        label as i32
                    } else {
                        0
                    });
                }
            }
        }
        cloud
    }
}

/// The left image with every kept patch coloured by its zenith (viridis over 0°–90°,
/// half-transparent) and the rest dimmed; each kept patch's normal is drawn as a white line
/// from its centroid (a black dot), towards the camera, half the square root of its area
/// long.
pub fn overlay(result: &LeafAngles) -> phyllo_image::RgbU8 {
    let zen: BTreeMap<u32, f64> = result
        .rows
        .iter()
        .filter(|r| r.kept)
        .map(|r| (r.id, r.zenith_deg))
        .collect();
    let (w, h) = result.left_rgb.size();
    let mut out = Image::from_fn(w, h, |x, y| {
        let p = result.left_rgb[(x, y)];
        match zen.get(&result.labels[(x, y)]) {
            Some(&z) => {
                let c = crate::preview::Colormap::Viridis.color((z / 90.0) as f32);
                [0, 1, 2].map(|k| ((u16::from(p[k]) + 3 * u16::from(c[k])) / 4) as u8)
            }
            None => p.map(|v| v / 3),
        }
    });
    for r in result.rows.iter().filter(|r| r.kept) {
        if let Some(tip) = r.normal_tip_px {
            draw_line(&mut out, r.centroid_px, tip, [255, 255, 255]);
        }
        let (cx, cy) = (r.centroid_px[0].round(), r.centroid_px[1].round());
        for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            put(&mut out, cx + dx, cy + dy, [0, 0, 0]);
        }
    }
    out
}

/// Sets one pixel if it lies inside the image.
fn put(img: &mut phyllo_image::RgbU8, x: f64, y: f64, c: [u8; 3]) {
    let (w, h) = img.size();
    if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
        img[(x as usize, y as usize)] = c;
    }
}

/// A straight line of pixels from `a` to `b` (px), one sample per pixel of its longer side.
fn draw_line(img: &mut phyllo_image::RgbU8, a: [f64; 2], b: [f64; 2], c: [u8; 3]) {
    let steps = (b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil().min(1e4) as usize;
    for k in 0..=steps {
        let t = if steps == 0 {
            0.0
        } else {
            k as f64 / steps as f64
        };
        let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
        put(img, x.round(), y.round(), c);
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    #[test]
    fn an_inset_shrinks_each_region_from_its_edges() {
        // Two 20 × 20 regions side by side, and background around.
        let labels = Image::from_fn(60, 30, |x, y| match (x, y) {
            (5..25, 5..25) => 1,
            (25..45, 5..25) => 2,
            _ => 0,
        });
        let count = |l: &Image<u32>, k: u32| l.as_slice().iter().filter(|&&v| v == k).count();
        assert_eq!(inset_labels(&labels, 0.0), labels);
        let shrunk = inset_labels(&labels, 3.0);
        // Each region loses a band of about 3 px at every edge, the shared edge included:
        // 20 × 20 → about 14 × 14 (the boundary pixels themselves are at distance 0).
        for k in [1, 2] {
            let n = count(&shrunk, k);
            assert!((12 * 12..=15 * 15).contains(&n), "region {k}: {n} px");
        }
        assert_eq!(shrunk[(15, 15)], 1);
        assert_eq!(shrunk[(24, 15)], 0, "next to the other region");
        assert_eq!(shrunk[(6, 15)], 0, "next to the background");
    }
    use phyllo_geometry::plane::InlierRule;

    /// A 30°-tilted plane 1 m in front of a 500 px camera, one square patch: the drawn normal
    /// ends where the true normal (towards the camera) from the centroid projects, and the
    /// overlay shows it.
    #[test]
    fn patch_normal_is_drawn_where_it_projects() {
        let (f, c) = (500.0, 50.0);
        let t = 30.0f64.to_radians();
        let n = Vector3::new(0.0, t.sin(), -t.cos());
        let p0 = Vector3::new(0.0, 0.0, 1000.0);
        let points = Image::from_fn(101, 101, |x, y| {
            let r = Vector3::new((x as f64 - c) / f, (y as f64 - c) / f, 1.0);
            let p = r * (n.dot(&p0) / n.dot(&r));
            [p.x as f32, p.y as f32, p.z as f32]
        });
        let labels = Image::from_fn(101, 101, |x, y| {
            u32::from((30..=70).contains(&x) && (30..=70).contains(&y))
        });
        let ransac = RansacParams {
            rule: InlierRule::ThresholdMm(0.5),
            ..RansacParams::default()
        };
        let patches = fit_patches(&points, &labels, &ransac, (f, c, c));
        assert_eq!(patches.len(), 1);
        let p = &patches[0];
        assert!((p.centroid_px[0] - 50.0).abs() < 1e-9 && (p.centroid_px[1] - 50.0).abs() < 1e-9);
        let fit = p.plane.as_ref().unwrap();
        let tip = fit.centroid_mm + n * (0.5 * p.area_mm2.sqrt());
        let want = [f * tip.x / tip.z + c, f * tip.y / tip.z + c];
        let got = p.normal_tip_px.unwrap();
        assert!(
            (got[0] - want[0]).abs() < 0.1 && (got[1] - want[1]).abs() < 0.1,
            "tip {got:?}, want {want:?}"
        );
        // The tip is a visible distance away: the normal leans 30° off the view axis.
        assert!((got[1] - 50.0).abs() > 5.0, "tip {got:?}");
        let frame = phyllo_geometry::plane::ReferenceFrame::new(
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(0.0, -1.0, 0.0),
        )
        .unwrap();
        let filters = PatchFilters {
            pixels_at_691x461: (0.0, 1e9),
            area_mm2: (0.0, 1e9),
            ..PatchFilters::default()
        };
        let rows = patch_table(&patches, &frame, &filters, (101, 101));
        assert!(rows[0].kept, "{:?}", rows[0].rejected_by);
        let result = LeafAngles {
            left_rgb: Image::new(101, 101, [90, 160, 60]),
            disparity: Image::new(101, 101, 1.0),
            labels,
            points,
            rows,
            orientations: Vec::new(),
            timings_s: [0.0; 4],
            disparities: phyllo_stereo::matcher::DisparitySpan::new(0, 1),
        };
        let img = overlay(&result);
        assert_eq!(img[(50, 50)], [0, 0, 0]);
        let (tx, ty) = (want[0].round() as usize, want[1].round() as usize);
        assert_eq!(img[(tx, ty)], [255, 255, 255]);
    }
}
