//! The GROWSCREEN 3D leaf-disc pipeline (the seed's §5.4 and Appendix S1): one stereo pair
//! from a camera that a stage shifts by `b` → per disc its projected area A2D and its 3D
//! surface area A3D.
//!
//! Per pair: flat-field correction with reference images (optional); rotation of both images
//! about the image centre by the rig's scan-line angle; disc segmentation of the first image
//! and of the second, matched by expected disparity ([`phyllo_segment::discs`]); per matched
//! disc, C2 matching in its ROI (window and disparity range of the set-up profile), a disc
//! median filter on the disparity, normalized convolution filling unmatched pixels,
//! triangulation with the stage rig (R = I, t = (b, 0, 0): Z = f·b/d), a disc mean filter on
//! Z, and A3D as the area of the triangle mesh over every `grid_step`-th pixel.
//!
//! **Boundary.** The seed sums the triangles of the subsampled grid inside the mask. A cell
//! of the grid (s × s pixels, s = 7) that the disc's outline crosses is counted with the
//! share of its pixels inside the mask: A3D = Σ over cells of (area of the cell's two
//! triangles) × (mask pixels in the cell / s²). The cell's vertices outside the mask take the
//! filled, smoothed Z, which continues the disc's surface. Counting only cells wholly inside
//! the mask would drop a rim about s/2 px wide (≈ 4 % of a 300 px disc); the tests measure the
//! bias of this rule on rendered discs.

use phyllo_camera::Intrinsics;
use phyllo_image::filter::mean::mean_disc;
use phyllo_image::filter::median::median_disc;
use phyllo_image::filter::normconv::fill_unknown;
use phyllo_image::resample::rotate_about_centre;
use phyllo_image::{GrayF32, Mask};
use phyllo_segment::discs::{Disc, DiscParams, flat_field, match_discs, segment_discs};
use phyllo_stereo::matcher::{MatchParams, match_pair};

use crate::calibration::Error;

/// A set-up profile: the seed's values by default (its 1280×960 NIR camera on a 20 mm stage).
#[derive(Clone, Debug, PartialEq)]
pub struct DiscSetup {
    /// The camera (focal length and principal point, px).
    pub intrinsics: Intrinsics,
    /// Stage shift between the two images (mm). The seed: 20.
    pub baseline_mm: f64,
    /// Angle between the scan lines and the stage motion (°): both images are rotated by it.
    /// The seed: −0.09.
    pub scan_line_angle_deg: f64,
    /// Disparity range (px). The seed: 620..680.
    pub min_disparity: i32,
    /// Largest disparity (px).
    pub max_disparity: i32,
    /// C2 window (px). The seed: 35 × 15.
    pub window: (usize, usize),
    /// Disc median filter on disparity (px). The seed: 25.
    pub median_radius_px: usize,
    /// Disc mean filter on Z (px). The seed: 15.
    pub mean_radius_px: usize,
    /// Mesh grid step (px). The seed: 7.
    pub grid_step_px: usize,
    /// σ of the normalized convolution that fills unmatched pixels (px).
    pub fill_sigma_px: f64,
    /// Segmentation.
    pub segmentation: DiscParams,
}

impl Default for DiscSetup {
    fn default() -> Self {
        Self {
            intrinsics: Intrinsics::new(3500.0, 3500.0, 639.5, 479.5),
            baseline_mm: 20.0,
            scan_line_angle_deg: -0.09,
            min_disparity: 620,
            max_disparity: 680,
            window: (35, 15),
            median_radius_px: 25,
            mean_radius_px: 15,
            grid_step_px: 7,
            fill_sigma_px: 7.0,
            segmentation: DiscParams::default(),
        }
    }
}

/// What became of a disc.
#[derive(Clone, Debug, PartialEq)]
pub enum DiscStatus {
    /// Measured.
    Valid,
    /// Not measured, and why.
    Invalid(String),
}

/// One disc of a pair.
#[derive(Clone, Debug)]
pub struct DiscMeasurement {
    /// The segmented disc of the first image (in the rotated frame).
    pub disc: Disc,
    /// A2D (px).
    pub a2d_px: usize,
    /// A2D (mm²) at the disc's mean distance: a2d_px × (Z/f)².
    pub a2d_mm2: Option<f64>,
    /// A3D (mm²).
    pub a3d_mm2: Option<f64>,
    /// Mean Z over the disc (mm).
    pub mean_z_mm: Option<f64>,
    /// Share of the disc's pixels that the matcher matched (before filling).
    pub matched_share: f64,
    /// Valid or why not.
    pub status: DiscStatus,
}

/// The discs of one pair; an empty list with `invalid` set when the pair shows none.
#[derive(Clone, Debug)]
pub struct PairMeasurement {
    /// Every disc of the first image.
    pub discs: Vec<DiscMeasurement>,
    /// Why the whole pair is INVALID (no disc found, none matched).
    pub invalid: Option<String>,
}

fn crop_padded(image: &GrayF32, x0: isize, y0: isize, w: usize, h: usize) -> GrayF32 {
    let (iw, ih) = (image.width() as isize, image.height() as isize);
    GrayF32::from_fn(w, h, |x, y| {
        let (gx, gy) = (x0 + x as isize, y0 + y as isize);
        if gx >= 0 && gy >= 0 && gx < iw && gy < ih {
            image[(gx as usize, gy as usize)]
        } else {
            0.0
        }
    })
}

/// Measures the discs of one pair (`first`, `second`: gray images of one size, the stage
/// moving the camera by +b along x between them; `references`: the flat-field images of the
/// two positions).
pub fn measure_pair(
    first: &GrayF32,
    second: &GrayF32,
    references: Option<(&GrayF32, &GrayF32)>,
    setup: &DiscSetup,
) -> Result<PairMeasurement, Error> {
    if first.size() != second.size() {
        return Err(Error::Input(format!(
            "the images of a pair are {}×{} and {}×{} px: they must have one size",
            first.width(),
            first.height(),
            second.width(),
            second.height()
        )));
    }
    if setup.min_disparity > setup.max_disparity || setup.grid_step_px == 0 {
        return Err(Error::Input(
            "the set-up's disparity range is empty or its grid step is 0".into(),
        ));
    }
    let seg_err = |e: phyllo_segment::discs::DiscError| Error::Input(e.to_string());
    let (a, b) = match references {
        Some((ra, rb)) => (
            flat_field(first, ra).map_err(seg_err)?,
            flat_field(second, rb).map_err(seg_err)?,
        ),
        None => (first.clone(), second.clone()),
    };
    let (a, b) = if setup.scan_line_angle_deg == 0.0 {
        (a, b)
    } else {
        (
            rotate_about_centre(&a, setup.scan_line_angle_deg, 0.0),
            rotate_about_centre(&b, setup.scan_line_angle_deg, 0.0),
        )
    };
    let mut params = setup.segmentation.clone();
    params.expected_disparity_px = 0.5 * f64::from(setup.min_disparity + setup.max_disparity);
    let da = segment_discs(&a, &params).map_err(seg_err)?;
    if da.is_empty() {
        return Ok(PairMeasurement {
            discs: Vec::new(),
            invalid: Some("no disc found in the first image".into()),
        });
    }
    let db = segment_discs(&b, &params).map_err(seg_err)?;
    let matches = match_discs(&da, &db, &params);
    let mut out = Vec::with_capacity(da.len());
    for (disc, m) in da.into_iter().zip(matches) {
        let a2d_px = disc.a2d_px;
        if m.is_none() {
            out.push(DiscMeasurement {
                disc,
                a2d_px,
                a2d_mm2: None,
                a3d_mm2: None,
                mean_z_mm: None,
                matched_share: 0.0,
                status: DiscStatus::Invalid(format!(
                    "no disc in the second image at disparity {}..{} px",
                    setup.min_disparity, setup.max_disparity
                )),
            });
            continue;
        }
        out.push(measure_disc(&a, &b, disc, setup)?);
    }
    let invalid = out
        .iter()
        .all(|d| d.status != DiscStatus::Valid)
        .then(|| "no disc of the first image matched one of the second".to_string());
    Ok(PairMeasurement {
        discs: out,
        invalid,
    })
}

fn measure_disc(
    a: &GrayF32,
    b: &GrayF32,
    disc: Disc,
    setup: &DiscSetup,
) -> Result<DiscMeasurement, Error> {
    let (wx, wy) = (setup.window.0 / 2, setup.window.1 / 2);
    let roi = disc.roi;
    let span = (setup.max_disparity - setup.min_disparity) as usize;
    // Crops of one size: the first from the ROI's left edge (less the window) over the ROI
    // plus the disparity span; the second shifted left by the largest disparity.
    let lx0 = roi.x as isize - wx as isize;
    let ly0 = roi.y as isize - wy as isize;
    let (cw, ch) = (roi.width + 2 * wx + span, roi.height + 2 * wy);
    let rx0 = lx0 - setup.max_disparity as isize;
    let left = crop_padded(a, lx0, ly0, cw, ch);
    let right = crop_padded(b, rx0, ly0, cw, ch);
    let offset = setup.max_disparity; // d = d_crop + offset
    let p = MatchParams {
        window_width: setup.window.0,
        window_height: setup.window.1,
        min_disparity: setup.min_disparity - offset,
        max_disparity: 0,
        ..MatchParams::default()
    };
    let d = match_pair(&left, &right, &p).map_err(|e| Error::Input(e.to_string()))?;
    // Disparity over the ROI, NaN outside the disc.
    let mask = &disc.mask;
    let (w, h) = mask.size();
    let mut disp = GrayF32::from_fn(w, h, |x, y| {
        let v = d.disparity[(x + wx, y + wy)];
        if mask[(x, y)] && v.is_finite() {
            v + offset as f32
        } else {
            f32::NAN
        }
    });
    let inside = mask.count().max(1);
    let matched = disp.as_slice().iter().filter(|v| v.is_finite()).count();
    let matched_share = matched as f64 / inside as f64;
    if matched == 0 {
        return Ok(DiscMeasurement {
            a2d_px: disc.a2d_px,
            disc,
            a2d_mm2: None,
            a3d_mm2: None,
            mean_z_mm: None,
            matched_share,
            status: DiscStatus::Invalid("no pixel of the disc matched".into()),
        });
    }
    // The disc's trend continued outside its mask (a robust quadratic surface in x, y), so
    // the median and mean filters see a symmetric neighbourhood at the rim instead of
    // flattening it toward the interior.
    let trend = quadratic_fit(&disp);
    let extend = |img: &GrayF32| -> GrayF32 {
        GrayF32::from_fn(w, h, |x, y| {
            if mask[(x, y)] {
                img[(x, y)]
            } else {
                trend.map_or(f32::NAN, |q| q.at(x, y) as f32)
            }
        })
    };
    disp = median_disc(&extend(&disp), setup.median_radius_px);
    let certainty = GrayF32::from_fn(w, h, |x, y| {
        if mask[(x, y)] && disp[(x, y)].is_finite() {
            1.0
        } else {
            0.0
        }
    });
    let masked = GrayF32::from_fn(
        w,
        h,
        |x, y| if mask[(x, y)] { disp[(x, y)] } else { f32::NAN },
    );
    // Unmatched pixels inside the mask filled by normalized convolution (the seed's step);
    // outside the mask the trend again, for the rim cells' outer vertices and the mean filter.
    let filled = extend(
        &fill_unknown(&masked, &certainty, setup.fill_sigma_px)
            .map_err(|e| Error::Input(e.to_string()))?,
    );
    let k = &setup.intrinsics;
    let fb = k.fx_px * setup.baseline_mm;
    let z = filled.map(|d| {
        if d > 0.0 {
            (fb / f64::from(d)) as f32
        } else {
            f32::NAN
        }
    });
    let z = mean_disc(&z, setup.mean_radius_px);
    let point = |x: usize, y: usize| -> Option<[f64; 3]> {
        let zz = f64::from(z[(x, y)]);
        if !zz.is_finite() {
            return None;
        }
        let (gx, gy) = ((roi.x + x) as f64, (roi.y + y) as f64);
        Some([
            (gx - k.cx_px) * zz / k.fx_px,
            (gy - k.cy_px) * zz / k.fy_px,
            zz,
        ])
    };
    let a3d = mesh_area(mask, setup.grid_step_px, point);
    let zs: Vec<f64> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| mask[(x, y)] && z[(x, y)].is_finite())
        .map(|(x, y)| f64::from(z[(x, y)]))
        .collect();
    let mean_z = zs.iter().sum::<f64>() / zs.len().max(1) as f64;
    let a2d_mm2 = disc.a2d_px as f64 * (mean_z / k.fx_px) * (mean_z / k.fy_px);
    Ok(DiscMeasurement {
        a2d_px: disc.a2d_px,
        disc,
        a2d_mm2: Some(a2d_mm2),
        a3d_mm2: Some(a3d),
        mean_z_mm: Some(mean_z),
        matched_share,
        status: DiscStatus::Valid,
    })
}

/// A quadratic surface `c₀ + c₁u + c₂v + c₃u² + c₄uv + c₅v²` in coordinates normalised to
/// the ROI (`u = (x − s_x)/s_x`, `v = (y − s_y)/s_y`).
#[derive(Clone, Copy, Debug)]
struct Quadratic {
    c: [f64; 6],
    sx: f64,
    sy: f64,
}

impl Quadratic {
    fn basis(sx: f64, sy: f64, x: usize, y: usize) -> [f64; 6] {
        let (u, v) = ((x as f64 - sx) / sx.max(1.0), (y as f64 - sy) / sy.max(1.0));
        [1.0, u, v, u * u, u * v, v * v]
    }

    fn at(&self, x: usize, y: usize) -> f64 {
        Self::basis(self.sx, self.sy, x, y)
            .iter()
            .zip(&self.c)
            .map(|(b, c)| b * c)
            .sum()
    }
}

/// Least-squares quadratic through the finite values of `img`, refitted once without
/// residuals beyond 3 robust SDs; `None` for fewer than 12 values or a singular system.
fn quadratic_fit(img: &GrayF32) -> Option<Quadratic> {
    let (w, h) = img.size();
    let (sx, sy) = (w as f64 / 2.0, h as f64 / 2.0);
    let solve = |keep: &dyn Fn(usize, usize, f64) -> bool| -> Option<Quadratic> {
        let mut ata = nalgebra::Matrix6::<f64>::zeros();
        let mut atb = nalgebra::Vector6::<f64>::zeros();
        let mut n = 0usize;
        for y in 0..h {
            for x in 0..w {
                let v = f64::from(img[(x, y)]);
                if !v.is_finite() || !keep(x, y, v) {
                    continue;
                }
                let b = nalgebra::Vector6::from_row_slice(&Quadratic::basis(sx, sy, x, y));
                ata += b * b.transpose();
                atb += b * v;
                n += 1;
            }
        }
        if n < 12 {
            return None;
        }
        let c = ata.cholesky()?.solve(&atb);
        Some(Quadratic {
            c: [c[0], c[1], c[2], c[3], c[4], c[5]],
            sx,
            sy,
        })
    };
    let first = solve(&|_, _, _| true)?;
    let mut res: Vec<f64> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| img[(x, y)].is_finite())
        .map(|(x, y)| (f64::from(img[(x, y)]) - first.at(x, y)).abs())
        .collect();
    res.sort_by(f64::total_cmp);
    let mad = res[res.len() / 2] * 1.4826;
    if mad == 0.0 {
        return Some(first);
    }
    solve(&|x, y, v| (v - first.at(x, y)).abs() <= 3.0 * mad).or(Some(first))
}

/// A3D over the cells of the `s`-pixel grid, each counted with its share of mask pixels
/// (module docs).
fn mesh_area(mask: &Mask, s: usize, point: impl Fn(usize, usize) -> Option<[f64; 3]>) -> f64 {
    let (w, h) = mask.size();
    let tri = |p: [f64; 3], q: [f64; 3], r: [f64; 3]| {
        let u = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let v = [r[0] - p[0], r[1] - p[1], r[2] - p[2]];
        let c = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
    };
    let mut total = 0.0;
    let mut y0 = 0;
    while y0 + s < h {
        let mut x0 = 0;
        while x0 + s < w {
            // The cell [x0, x0 + s) × [y0, y0 + s) and its vertices at the corners.
            let covered = (y0..y0 + s)
                .flat_map(|y| (x0..x0 + s).map(move |x| (x, y)))
                .filter(|&(x, y)| mask[(x, y)])
                .count();
            if covered > 0 {
                let corners = [
                    point(x0, y0),
                    point(x0 + s, y0),
                    point(x0, y0 + s),
                    point(x0 + s, y0 + s),
                ];
                if let [Some(p00), Some(p10), Some(p01), Some(p11)] = corners {
                    let area = tri(p00, p10, p11) + tri(p00, p11, p01);
                    total += area * covered as f64 / (s * s) as f64;
                }
            }
            x0 += s;
        }
        y0 += s;
    }
    total
}

/// The ROI crops (image and mask) of a disc, for storage.
pub fn roi_crops(image: &GrayF32, disc: &Disc) -> (GrayF32, Mask) {
    (
        phyllo_segment::discs::crop(image, disc.roi),
        disc.mask.clone(),
    )
}

/// A set-up profile file (TOML); every key is optional and defaults to the seed's value:
///
/// ```toml
/// focal_px = 3500
/// principal_point_px = [639.5, 479.5]   # default: the image centre of a 1280×960 camera
/// baseline_mm = 20
/// scan_line_angle_deg = -0.09
/// disparities = [620, 680]
/// window = [35, 15]
/// median_radius_px = 25
/// mean_radius_px = 15
/// grid_step_px = 7
/// fill_sigma_px = 7
/// rgr_running_mean_h = 2.5              # 0 for none
/// lights_on_h = 6                       # light schedule (clock hours)
/// lights_off_h = 22
///
/// [segmentation]
/// min_gray = 100
/// max_gray = 255
/// erosion_px = 10
/// ring_fraction = 0.6
/// min_area_px = 500
/// disparity_tolerance_px = 100
/// max_dy_px = 50
/// track_radius_px = 360
/// roi_margin_px = 20
/// ```
#[derive(Clone, Debug, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct DiscConfig {
    /// Focal length (px).
    pub focal_px: Option<f64>,
    /// Principal point (px).
    pub principal_point_px: Option<[f64; 2]>,
    /// Stage shift (mm).
    pub baseline_mm: Option<f64>,
    /// Scan-line angle (°).
    pub scan_line_angle_deg: Option<f64>,
    /// Disparity range (px).
    pub disparities: Option<[i32; 2]>,
    /// C2 window (px).
    pub window: Option<[usize; 2]>,
    /// Disc median radius on disparity (px).
    pub median_radius_px: Option<usize>,
    /// Disc mean radius on Z (px).
    pub mean_radius_px: Option<usize>,
    /// Mesh grid step (px).
    pub grid_step_px: Option<usize>,
    /// Fill σ (px).
    pub fill_sigma_px: Option<f64>,
    /// Running mean of RGR (h); 0 for none. Default 2.5.
    pub rgr_running_mean_h: Option<f64>,
    /// Lights on (clock hour). Default 6.
    pub lights_on_h: Option<f64>,
    /// Lights off (clock hour). Default 22.
    pub lights_off_h: Option<f64>,
    /// Segmentation settings.
    #[serde(default)]
    pub segmentation: SegmentationConfig,
}

/// The `[segmentation]` table of [`DiscConfig`].
#[derive(Clone, Debug, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentationConfig {
    /// Smallest disc gray value.
    pub min_gray: Option<f32>,
    /// Largest disc gray value.
    pub max_gray: Option<f32>,
    /// Erosion depth (px).
    pub erosion_px: Option<f32>,
    /// Ring fill fraction.
    pub ring_fraction: Option<f64>,
    /// Smallest disc (px).
    pub min_area_px: Option<usize>,
    /// Disparity tolerance of pair matching (px).
    pub disparity_tolerance_px: Option<f64>,
    /// Largest vertical offset of pair matching (px).
    pub max_dy_px: Option<f64>,
    /// Tracking radius (px).
    pub track_radius_px: Option<f64>,
    /// ROI margin (px).
    pub roi_margin_px: Option<usize>,
}

impl DiscConfig {
    /// Reads a profile file; errors name the file and, from the TOML parser, the line.
    pub fn read(path: &std::path::Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Input(format!("{}: {e}", path.display())))?;
        toml::from_str(&text).map_err(|e| Error::Input(format!("{}: {e}", path.display())))
    }

    /// The set-up it describes, checked.
    pub fn setup(&self) -> Result<DiscSetup, Error> {
        let d = DiscSetup::default();
        let s = &self.segmentation;
        let ds = &d.segmentation;
        let f = self.focal_px.unwrap_or(d.intrinsics.fx_px);
        let [cx, cy] = self
            .principal_point_px
            .unwrap_or([d.intrinsics.cx_px, d.intrinsics.cy_px]);
        let [dmin, dmax] = self
            .disparities
            .unwrap_or([d.min_disparity, d.max_disparity]);
        let [ww, wh] = self.window.unwrap_or([d.window.0, d.window.1]);
        let setup = DiscSetup {
            intrinsics: Intrinsics::new(f, f, cx, cy),
            baseline_mm: self.baseline_mm.unwrap_or(d.baseline_mm),
            scan_line_angle_deg: self.scan_line_angle_deg.unwrap_or(d.scan_line_angle_deg),
            min_disparity: dmin,
            max_disparity: dmax,
            window: (ww, wh),
            median_radius_px: self.median_radius_px.unwrap_or(d.median_radius_px),
            mean_radius_px: self.mean_radius_px.unwrap_or(d.mean_radius_px),
            grid_step_px: self.grid_step_px.unwrap_or(d.grid_step_px),
            fill_sigma_px: self.fill_sigma_px.unwrap_or(d.fill_sigma_px),
            segmentation: DiscParams {
                min_gray: s.min_gray.unwrap_or(ds.min_gray),
                max_gray: s.max_gray.unwrap_or(ds.max_gray),
                erosion_px: s.erosion_px.unwrap_or(ds.erosion_px),
                ring_fraction: s.ring_fraction.unwrap_or(ds.ring_fraction),
                min_area_px: s.min_area_px.unwrap_or(ds.min_area_px),
                // measure_pair derives it from the disparity range.
                expected_disparity_px: ds.expected_disparity_px,
                disparity_tolerance_px: s
                    .disparity_tolerance_px
                    .unwrap_or(ds.disparity_tolerance_px),
                max_dy_px: s.max_dy_px.unwrap_or(ds.max_dy_px),
                track_radius_px: s.track_radius_px.unwrap_or(ds.track_radius_px),
                roi_margin_px: s.roi_margin_px.unwrap_or(ds.roi_margin_px),
            },
        };
        let finite = [
            f,
            cx,
            cy,
            setup.baseline_mm,
            setup.scan_line_angle_deg,
            setup.fill_sigma_px,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite || f <= 0.0 || setup.baseline_mm <= 0.0 {
            return Err(Error::Input(
                "the profile's focal length and baseline must be finite and > 0, and no value NaN"
                    .into(),
            ));
        }
        if dmin > dmax || ww % 2 == 0 || wh % 2 == 0 || setup.grid_step_px == 0 {
            return Err(Error::Input(
                "the profile needs disparities [min, max] with min ≤ max, an odd window and a grid step ≥ 1"
                    .into(),
            ));
        }
        Ok(setup)
    }

    /// The light schedule.
    pub fn schedule(&self) -> phyllo_analysis::growth::LightSchedule {
        phyllo_analysis::growth::LightSchedule {
            on_h: self.lights_on_h.unwrap_or(6.0),
            off_h: self.lights_off_h.unwrap_or(22.0),
        }
    }

    /// The RGR running-mean window (h), if any.
    pub fn running_mean_h(&self) -> Option<f64> {
        let w = self.rgr_running_mean_h.unwrap_or(2.5);
        (w > 0.0).then_some(w)
    }
}
