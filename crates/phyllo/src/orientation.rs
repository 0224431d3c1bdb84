//! A leaflet's orientation from its midvein (Biskup 2009, §5.1): given the base and the tip
//! of the midvein in a manual region, the signed inclination of the midvein, the leaflet's
//! roll about it and the dihedral angle between its two halves.
//!
//! The dissertation's leaflets droop, with signed angles between −45° and −75°, and it names
//! the separate principal orientations of a leaflet (normal, midvein, transverse axis) as
//! future work. A plane's zenith angle alone cannot say whether a leaflet droops or rises, nor
//! separate a droop of the midvein from a roll about it.
//!
//! Definitions, in the reference frame (east, north, up):
//! - **midvein** `m`: from the base to the tip, both on the region's fitted plane (each
//!   point's ray intersected with the plane, so a missing disparity at the point does not
//!   matter);
//! - **midvein inclination**: the angle of `m` above the horizontal, negative when the tip is
//!   below the base (a drooping leaflet);
//! - **midvein azimuth**: the compass bearing of `m`'s horizontal part (clockwise from north);
//! - **roll**: the rotation about the midvein from the level position, in which the
//!   transverse axis `t = n × m̂` (`n` the upward normal) is horizontal. `t` points to the
//!   leaflet's left half, seen from above with the tip ahead; the roll is positive when the
//!   left half is raised. It is `atan2(t·v, t·h)` with `h = up × m̂` (horizontal, to the
//!   left) and `v = m̂ × h`. It differs from `t`'s own angle above the horizontal when the
//!   midvein is inclined (a 20° roll of a midvein at −50° raises `t` by 12.7°);
//! - **dihedral angle**: the region's points split by the plane through the midvein along
//!   `n`, a plane fitted to each half, and the angle between the halves measured across the
//!   upper surface: 180° for a flat leaflet, less when the halves fold up (a V), more when
//!   they fold down.

use nalgebra::Vector3;
use phyllo_geometry::plane::{PlaneFit, RansacParams, ReferenceFrame, fit_plane, pca_plane};
use phyllo_image::Image;
use serde::Serialize;

use crate::leaf::PinholePx;

/// A leaflet's orientation (see the module's documentation for the definitions).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Orientation {
    /// Length of the midvein from base to tip (mm).
    pub midvein_length_mm: f64,
    /// Signed inclination of the midvein (°, negative: tip below base).
    pub midvein_inclination_deg: f64,
    /// Bearing of the midvein's horizontal part (°, clockwise from north); `None` for a
    /// vertical midvein.
    pub midvein_azimuth_deg: Option<f64>,
    /// Roll about the midvein (°, positive: the left half raised); `None` for a vertical
    /// midvein.
    pub roll_deg: Option<f64>,
    /// Angle between the two halves across the upper surface (°, 180 flat); `None` when a
    /// half has fewer than [`MIN_HALF_POINTS`] points or no plane.
    pub dihedral_deg: Option<f64>,
    /// Points of the left and right halves used for the dihedral angle.
    pub half_points: (usize, usize),
}

/// Points a half needs for its plane.
pub const MIN_HALF_POINTS: usize = 30;

/// A dihedral angle further than this from 180° (°) makes a leaflet folded: its normal is
/// then the bisector of its halves' normals.
pub const FOLDED_DEG: f64 = 10.0;

/// Where the ray through rectified pixel `(u, v)` meets `plane` (mm, camera frame).
fn on_plane(plane: &PlaneFit, (u, v): (f64, f64), (f, cx, cy): PinholePx) -> Option<Vector3<f64>> {
    let d = Vector3::new((u - cx) / f, (v - cy) / f, 1.0);
    let denom = plane.normal.dot(&d);
    if denom.abs() < 1e-9 {
        return None;
    }
    let t = plane.normal.dot(&plane.centroid_mm) / denom;
    (t > 0.0).then(|| d * t)
}

/// The normal of the least-squares plane of `points`, refitted without the points beyond 3
/// robust SDs (1.4826 · MAD, at least 0.1 mm) of the first fit.
fn trimmed_normal(points: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    let (n, c) = pca_plane(points)?;
    let mut d: Vec<f64> = points.iter().map(|p| (p - c).dot(&n).abs()).collect();
    let mid = d.len() / 2;
    let (_, mad, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    let limit = (3.0 * 1.4826 * *mad).max(0.1);
    let kept: Vec<Vector3<f64>> = points
        .iter()
        .filter(|p| (*p - c).dot(&n).abs() <= limit)
        .copied()
        .collect();
    pca_plane(&kept).map(|(n, _)| n)
}

fn deg_above_horizontal(v: &Vector3<f64>, up: &Vector3<f64>) -> f64 {
    (v.dot(up) / v.norm()).clamp(-1.0, 1.0).asin().to_degrees()
}

/// The orientation of the region labelled `label` in `labels` (rectified left image), whose
/// points are `points` (mm, rectified left camera frame) and whose plane is `plane`, with
/// the midvein from `base_px` to `tip_px` (rectified pixels). `None` when either end's ray
/// misses the plane or the two ends coincide.
#[allow(
    clippy::too_many_arguments,
    reason = "one leaflet's inputs, each named"
)]
pub fn orientation(
    points: &Image<[f32; 3]>,
    labels: &Image<u32>,
    label: u32,
    plane: &PlaneFit,
    base_px: (f64, f64),
    tip_px: (f64, f64),
    camera: PinholePx,
    frame: &ReferenceFrame,
    ransac: &RansacParams,
) -> Option<Orientation> {
    let base = on_plane(plane, base_px, camera)?;
    let tip = on_plane(plane, tip_px, camera)?;
    let m = tip - base;
    let length = m.norm();
    if length < 1e-6 {
        return None;
    }
    let m_hat = m / length;
    let up = frame.up;
    let upward = |v: Vector3<f64>| if v.dot(&up) < 0.0 { -v } else { v };
    // The halves: each side of the plane through the midvein along the normal, leaving out a
    // strip of 2 % of the midvein's length along it (the fold itself).
    let strip = 0.02 * length;
    let region: Vec<Vector3<f64>> = points
        .as_slice()
        .iter()
        .zip(labels.as_slice())
        .filter(|(p, l)| **l == label && p.iter().all(|v| v.is_finite()))
        .map(|(p, _)| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        .collect();
    let split = |t: &Vector3<f64>| {
        let (mut left, mut right) = (Vec::new(), Vec::new());
        for q in &region {
            let side = (q - base).dot(t);
            if side > strip {
                left.push(*q);
            } else if side < -strip {
                right.push(*q);
            }
        }
        (left, right)
    };
    let half_normal = |pts: &[Vector3<f64>]| {
        if pts.len() < MIN_HALF_POINTS {
            return None;
        }
        Some(upward(fit_plane(pts, ransac)?.normal))
    };
    // The leaflet's normal: the least-squares plane of all its points, once more without
    // those beyond 3 robust SDs of it. RANSAC's plane (the patch's) of a folded leaflet is
    // one half's; this one lies between the halves.
    let dihedral_of = |halves: (Option<Vector3<f64>>, Option<Vector3<f64>>), t: &Vector3<f64>| {
        let (Some(nl), Some(nr)) = halves else {
            return None;
        };
        let angle = nl.dot(&nr).clamp(-1.0, 1.0).acos().to_degrees();
        // Folded up (a V): the left half's normal leans to the right (−t), the right
        // half's to the left (+t).
        Some(if (nr - nl).dot(t) >= 0.0 {
            180.0 - angle
        } else {
            180.0 + angle
        })
    };
    let n = upward(trimmed_normal(&region).unwrap_or(plane.normal));
    let mut t = n.cross(&m_hat).try_normalize(1e-12)?;
    let (mut left, mut right) = split(&t);
    let mut halves = (half_normal(&left), half_normal(&right));
    let mut dihedral = dihedral_of(halves, &t);
    // A folded leaflet is not one plane: its normal is then the bisector of its halves'
    // (the least-squares plane leans to the half with more points), and the halves are split
    // again across it. Below FOLDED_DEG the single plane is the better estimate: stereo
    // tilts each half's plane by a few degrees at its edges.
    if dihedral.is_some_and(|d| (d - 180.0).abs() > FOLDED_DEG)
        && let (Some(nl), Some(nr)) = halves
        && let Some(b) = (nl + nr).try_normalize(1e-9)
        && let Some(tb) = b.cross(&m_hat).try_normalize(1e-12)
    {
        t = tb;
        (left, right) = split(&t);
        halves = (half_normal(&left), half_normal(&right));
        dihedral = dihedral_of(halves, &t);
    }
    let (east, north) = (frame.east(), frame.north);
    let (me, mn) = (m_hat.dot(&east), m_hat.dot(&north));
    let azimuth = (me.hypot(mn) > 1e-9).then(|| me.atan2(mn).to_degrees().rem_euclid(360.0));
    let roll = up.cross(&m_hat).try_normalize(1e-9).map(|h| {
        let v = m_hat.cross(&h);
        t.dot(&v).atan2(t.dot(&h)).to_degrees()
    });
    Some(Orientation {
        midvein_length_mm: length,
        midvein_inclination_deg: deg_above_horizontal(&m_hat, &up),
        midvein_azimuth_deg: azimuth,
        roll_deg: roll,
        dihedral_deg: dihedral,
        half_points: (left.len(), right.len()),
    })
}

/// The columns of `orientations.csv`.
pub const CSV_COLUMNS: &[&str] = &[
    "left",
    "right",
    "region",
    "midvein_length_mm",
    "midvein_inclination_deg",
    "midvein_azimuth_deg",
    "roll_deg",
    "dihedral_deg",
    "left_half_points",
    "right_half_points",
];

/// The rows of `orientations.csv` for one pair: one per region with a base and a tip, by
/// region id, with empty fields where its orientation could not be measured.
pub fn csv_rows(
    left: &str,
    right: &str,
    list: &[(String, Option<Orientation>)],
) -> Vec<Vec<String>> {
    let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.2}"));
    list.iter()
        .map(|(id, o)| {
            vec![
                left.to_string(),
                right.to_string(),
                id.clone(),
                f(o.map(|o| o.midvein_length_mm)),
                f(o.map(|o| o.midvein_inclination_deg)),
                f(o.and_then(|o| o.midvein_azimuth_deg)),
                f(o.and_then(|o| o.roll_deg)),
                f(o.and_then(|o| o.dihedral_deg)),
                o.map_or(String::new(), |o| o.half_points.0.to_string()),
                o.map_or(String::new(), |o| o.half_points.1.to_string()),
            ]
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    /// A camera looking straight down (camera z = −up, x = east, y = south), f = 500 px,
    /// 1000 mm above a leaflet whose midvein runs north from the origin, pitched by
    /// `pitch_deg` (tip up positive) and rolled by `roll_deg` (left half up positive), each
    /// half folded up by `fold_deg`.
    fn leaflet(
        pitch_deg: f64,
        roll_deg: f64,
        fold_deg: f64,
    ) -> (Image<[f32; 3]>, Image<u32>, ReferenceFrame) {
        let (f, c) = (500.0, 100.0);
        // World (east, north, up) → camera: x = e, y = −n, z = 1000 − u.
        let to_cam = |w: Vector3<f64>| Vector3::new(w.x, -w.y, 1000.0 - w.z);
        let frame = ReferenceFrame::new(Vector3::new(0.0, 0.0, -1.0), Vector3::new(0.0, -1.0, 0.0))
            .unwrap();
        let pitch = Rotation3::from_axis_angle(&Vector3::x_axis(), pitch_deg.to_radians());
        let roll = Rotation3::from_axis_angle(
            &Unit::new_normalize(pitch * Vector3::y()),
            roll_deg.to_radians(),
        );
        // Leaflet coordinates: s along the midvein (0..60 mm), w across (−15..15 mm, +w west).
        let mut pts = Image::new(201, 201, [f32::NAN; 3]);
        let mut labels = Image::new(201, 201, 0u32);
        let fold = fold_deg.to_radians();
        for si in 0..=120 {
            for wi in -60..=60 {
                let (s, w) = (f64::from(si) * 0.5, f64::from(wi) * 0.25);
                // Fold: each half rises by |w|·sin(fold), and moves in by cos(fold).
                let local =
                    Vector3::new(-w.signum() * w.abs() * fold.cos(), s, w.abs() * fold.sin());
                let world = roll * (pitch * local);
                let q = to_cam(world);
                let (u, v) = (f * q.x / q.z + c, f * q.y / q.z + c);
                let (x, y) = (u.round(), v.round());
                if (0.0..201.0).contains(&x) && (0.0..201.0).contains(&y) {
                    pts[(x as usize, y as usize)] = [q.x as f32, q.y as f32, q.z as f32];
                    labels[(x as usize, y as usize)] = 1;
                }
            }
        }
        (pts, labels, frame)
    }

    fn measure(pitch: f64, roll: f64, fold: f64) -> Orientation {
        let (pts, labels, frame) = leaflet(pitch, roll, fold);
        let all: Vec<Vector3<f64>> = pts
            .as_slice()
            .iter()
            .filter(|p| p[0].is_finite())
            .map(|p| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
            .collect();
        let plane = fit_plane(&all, &RansacParams::default()).unwrap();
        // Base and tip: the projections of the midvein's ends.
        let pose = |s: f64| {
            let pitch_r = Rotation3::from_axis_angle(&Vector3::x_axis(), pitch.to_radians());
            let w = pitch_r * Vector3::new(0.0, s, 0.0);
            let q = Vector3::new(w.x, -w.y, 1000.0 - w.z);
            (500.0 * q.x / q.z + 100.0, 500.0 * q.y / q.z + 100.0)
        };
        orientation(
            &pts,
            &labels,
            1,
            &plane,
            pose(0.0),
            pose(60.0),
            (500.0, 100.0, 100.0),
            &frame,
            &RansacParams::default(),
        )
        .unwrap()
    }

    #[test]
    fn a_drooping_leaflet_has_a_negative_midvein() {
        let o = measure(-50.0, 0.0, 0.0);
        assert!((o.midvein_inclination_deg + 50.0).abs() < 0.5, "{o:?}");
        assert!(o.roll_deg.unwrap().abs() < 0.5, "{o:?}");
        assert!((o.midvein_azimuth_deg.unwrap() - 0.0).abs() < 0.5, "{o:?}");
        let up = measure(30.0, 0.0, 0.0);
        assert!((up.midvein_inclination_deg - 30.0).abs() < 0.5, "{up:?}");
        assert!((up.dihedral_deg.unwrap() - 180.0).abs() < 0.5, "{up:?}");
    }

    #[test]
    fn csv_rows_leave_unmeasured_fields_empty() {
        let o = measure(-50.0, 0.0, 0.0);
        let rows = csv_rows(
            "l.png",
            "r.png",
            &[("a".into(), Some(o)), ("b".into(), None)],
        );
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].len(), CSV_COLUMNS.len());
        assert_eq!(rows[0][2], "a");
        assert_eq!(rows[0][4], "-50.00");
        assert_eq!(rows[1][2..], ["b", "", "", "", "", "", "", ""]);
    }

    #[test]
    fn roll_and_fold_are_told_apart_from_the_droop() {
        let o = measure(-50.0, 20.0, 0.0);
        assert!((o.midvein_inclination_deg + 50.0).abs() < 0.5, "{o:?}");
        assert!((o.roll_deg.unwrap() - 20.0).abs() < 0.5, "{o:?}");
        let o = measure(-10.0, -15.0, 0.0);
        assert!((o.roll_deg.unwrap() + 15.0).abs() < 0.5, "{o:?}");
        // Halves folded up by 20° each: a V of 140°; folded down by 15°: 210°.
        let v = measure(0.0, 0.0, 20.0);
        assert!((v.dihedral_deg.unwrap() - 140.0).abs() < 1.0, "{v:?}");
        assert!(
            v.roll_deg.unwrap().abs() < 0.5 && v.half_points.0 > 150,
            "{v:?}"
        );
        let a = measure(-40.0, 10.0, -15.0);
        assert!((a.dihedral_deg.unwrap() - 210.0).abs() < 1.0, "{a:?}");
        assert!((a.midvein_inclination_deg + 40.0).abs() < 0.5, "{a:?}");
    }
}
