//! Overlapping views cut to non-overlapping regions (the seed's §5.2 and Fig. 5c,d): each
//! surface point is kept from the view that sees it closest to its optical axis, so that the
//! merged cloud has no doubled layers where views overlap.
//!
//! Two passes:
//! 1. **Regions.** A point of view A is dropped when another view B sees its direction closer
//!    to B's optical axis (a smaller `tan²` of the off-axis angle), the point projects into B's
//!    image, and B measured the same surface there: a point of B that projects to the same
//!    pixel, with a range from B's camera that differs by at most
//!    [`CutParams::same_surface_tolerance`] of the range. Where B has no point (texture too weak, an occluder in front), A's point
//!    stays, so the cut leaves no hole that the views did not already have. For a pan/tilt
//!    head, whose views share nearly one centre, this is the partition of the viewing sphere
//!    into the regions nearest each view's axis.
//! 2. **Seams.** Along the region borders the two views' samples interleave. The points are
//!    visited from the most central (smallest off-axis angle in their own view) outward, and a
//!    point is dropped when a kept point of another view lies closer than the sampling
//!    distance: [`CutParams::seam_separation_px`] times the larger of the two points'
//!    footprints, `range / f` (the width of one pixel at the point's range).
//!
//! After the cut no two points of different views lie closer than that sampling distance.
//! A view's projection (`f_x`, `f_y`, `c_x`, `c_y`) is fitted to its points and their pixels
//! by least squares, so views from depth maps and from point clouds are treated alike.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3};

use super::{MosaicView, PanTiltHead};

/// Parameters of [`cut`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CutParams {
    /// Largest relative range difference (of the range from the better view's camera) at
    /// which that view's point is taken for the same surface (dimensionless; 0.02 = 2 %).
    pub same_surface_tolerance: f64,
    /// Smallest distance between points of different views after the cut, in units of the
    /// points' footprint `range / f` (px).
    pub seam_separation_px: f64,
}

impl Default for CutParams {
    fn default() -> Self {
        Self {
            same_surface_tolerance: 0.02,
            seam_separation_px: 1.0,
        }
    }
}

/// What [`cut`] keeps.
#[derive(Clone, Debug, PartialEq)]
pub struct Cut {
    /// Per view, per point (in the order of [`MosaicView::points_mm`]): whether it is kept.
    pub keep: Vec<Vec<bool>>,
    /// Points dropped because another view sees their surface closer to its axis.
    pub dropped_overlap: usize,
    /// Points dropped at the region borders (a kept point of another view too close).
    pub dropped_seam: usize,
    /// Views whose projection could not be fitted (fewer than 3 points in front of the camera,
    /// or all on one line): they neither drop nor lose points in the region pass.
    pub unfitted_views: usize,
}

impl Cut {
    /// Points kept.
    pub fn kept(&self) -> usize {
        self.keep.iter().flatten().filter(|k| **k).count()
    }
}

/// A view's pinhole projection, fitted to its points and pixels, with its measured ranges
/// per pixel.
struct Projection {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: usize,
    height: usize,
    /// Range (mm) of the view's nearest point at each pixel; NaN where none.
    range_mm: Vec<f32>,
}

/// Fits `pixel = f·(X/Z) + c` along one axis; `None` when degenerate.
fn fit_axis(samples: impl Iterator<Item = (f64, f64)>) -> Option<(f64, f64)> {
    let (mut n, mut sa, mut saa, mut sp, mut sap) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (a, p) in samples {
        n += 1.0;
        sa += a;
        saa += a * a;
        sp += p;
        sap += a * p;
    }
    let det = n * saa - sa * sa;
    if n < 3.0 || det.abs() <= 1e-12 * n * n {
        return None;
    }
    let f = (n * sap - sa * sp) / det;
    let c = (sp - f * sa) / n;
    (f.is_finite() && f > 0.0 && c.is_finite()).then_some((f, c))
}

/// Pixels of a view's range grid beyond which the region pass skips the view (its size is
/// not that of an image).
const MAX_GRID_PX: usize = 1 << 28;

fn projection(view: &MosaicView) -> Option<Projection> {
    let front = || {
        view.points_mm
            .iter()
            .zip(&view.pixels)
            .filter(|(p, _)| p[2] > 0.0 && p.iter().all(|c| c.is_finite()))
    };
    let (fx, cx) =
        fit_axis(front().map(|(p, px)| (f64::from(p[0]) / f64::from(p[2]), f64::from(px[0]))))?;
    let (fy, cy) =
        fit_axis(front().map(|(p, px)| (f64::from(p[1]) / f64::from(p[2]), f64::from(px[1]))))?;
    let (width, height) = view.size_px;
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_GRID_PX {
        return None;
    }
    // Each point at its own projection, not at the pixel it came from: a flow point sits
    // where its window's estimate holds, up to a few pixels from its pixel.
    let mut range_mm = vec![f32::NAN; width * height];
    for (p, _) in front() {
        let (a, b) = (
            f64::from(p[0]) / f64::from(p[2]),
            f64::from(p[1]) / f64::from(p[2]),
        );
        let (x, y) = ((fx * a + cx).round(), (fy * b + cy).round());
        if x >= 0.0 && y >= 0.0 && (x as usize) < width && (y as usize) < height {
            let r = norm(p);
            let cell = &mut range_mm[y as usize * width + x as usize];
            if cell.is_nan() || r < *cell {
                *cell = r;
            }
        }
    }
    Some(Projection {
        fx,
        fy,
        cx,
        cy,
        width,
        height,
        range_mm,
    })
}

fn norm(p: &[f32; 3]) -> f32 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

/// `tan²` of the angle between a camera-frame direction and the optical axis; infinite
/// behind the camera.
fn off_axis(q: &Point3<f64>) -> f64 {
    if q.z > 0.0 {
        (q.x * q.x + q.y * q.y) / (q.z * q.z)
    } else {
        f64::INFINITY
    }
}

impl Projection {
    /// Whether this view measured the surface at camera-frame point `q`: a point that
    /// projects to the same pixel and whose range agrees to `tolerance`.
    fn sees(&self, q: &Point3<f64>, tolerance: f64) -> bool {
        let u = (self.fx * q.x / q.z + self.cx).round();
        let v = (self.fy * q.y / q.z + self.cy).round();
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64) {
            return false;
        }
        let r = q.coords.norm();
        let m = f64::from(self.range_mm[v as usize * self.width + u as usize]);
        (m - r).abs() <= tolerance * r
    }

    fn focal(&self) -> f64 {
        0.5 * (self.fx + self.fy)
    }
}

/// Cuts the overlaps of `views` on `head` (see the module's documentation). Deterministic:
/// the same views give the same cut.
pub fn cut(head: &PanTiltHead, views: &[MosaicView], params: &CutParams) -> Cut {
    let poses: Vec<Isometry3<f64>> = views
        .iter()
        .map(|v| head.world_from_camera(v.pan_deg, v.tilt_deg))
        .collect();
    let inverse: Vec<Isometry3<f64>> = poses.iter().map(Isometry3::inverse).collect();
    let projections: Vec<Option<Projection>> = views.iter().map(projection).collect();
    let mut keep: Vec<Vec<bool>> = views
        .iter()
        .map(|v| vec![true; v.points_mm.len()])
        .collect();
    let mut dropped_overlap = 0;
    // Pass 1: regions.
    for (a, view) in views.iter().enumerate() {
        if projections[a].is_none() {
            continue;
        }
        for (k, p) in view.points_mm.iter().enumerate() {
            let local = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let own = off_axis(&local);
            if !own.is_finite() {
                continue;
            }
            let world = poses[a] * local;
            let better = (0..views.len()).any(|b| {
                if b == a {
                    return false;
                }
                let Some(proj) = &projections[b] else {
                    return false;
                };
                let q = inverse[b] * world;
                off_axis(&q) < own && proj.sees(&q, params.same_surface_tolerance)
            });
            if better {
                keep[a][k] = false;
                dropped_overlap += 1;
            }
        }
    }
    // Pass 2: seams. Every kept point with its world position, footprint and score.
    struct Sample {
        view: usize,
        index: usize,
        world: [f64; 3],
        footprint_mm: f64,
        score: f64,
    }
    let mut samples = Vec::new();
    for (a, view) in views.iter().enumerate() {
        let Some(proj) = &projections[a] else {
            continue;
        };
        let focal = proj.focal();
        for (k, p) in view.points_mm.iter().enumerate() {
            if !keep[a][k] {
                continue;
            }
            let local = Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let score = off_axis(&local);
            if !score.is_finite() {
                continue;
            }
            let w = poses[a] * local;
            samples.push(Sample {
                view: a,
                index: k,
                world: [w.x, w.y, w.z],
                footprint_mm: params.seam_separation_px * local.coords.norm() / focal,
                score,
            });
        }
    }
    samples.sort_by(|s, t| {
        s.score
            .total_cmp(&t.score)
            .then(s.view.cmp(&t.view))
            .then(s.index.cmp(&t.index))
    });
    let cell = samples
        .iter()
        .map(|s| s.footprint_mm)
        .fold(0.0f64, f64::max);
    let mut dropped_seam = 0;
    if cell > 0.0 && cell.is_finite() && views.len() > 1 {
        let key = |w: &[f64; 3]| w.map(|c| (c / cell).floor() as i64);
        let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (i, s) in samples.iter().enumerate() {
            let c = key(&s.world);
            let mut clash = false;
            'cells: for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                            continue;
                        };
                        for &j in list {
                            let t = &samples[j];
                            if t.view == s.view {
                                continue;
                            }
                            let limit = s.footprint_mm.max(t.footprint_mm);
                            let d2: f64 = (0..3).map(|e| (s.world[e] - t.world[e]).powi(2)).sum();
                            if d2 < limit * limit {
                                clash = true;
                                break 'cells;
                            }
                        }
                    }
                }
            }
            if clash {
                keep[s.view][s.index] = false;
                dropped_seam += 1;
            } else {
                grid.entry(c).or_default().push(i);
            }
        }
    }
    Cut {
        keep,
        dropped_overlap,
        dropped_seam,
        unfitted_views: projections.iter().filter(|p| p.is_none()).count(),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "tests fail loudly")]
mod tests {
    use super::*;
    use phyllo_image::Image;

    /// A wall 1 m ahead of a head at the origin, seen by views 10° apart with f = 100 px.
    fn wall_view(pan_deg: f64, head: &PanTiltHead) -> MosaicView {
        let pose = head.world_from_camera(pan_deg, 0.0);
        let f = 100.0;
        let map = Image::from_fn(80, 60, |x, y| {
            let d = nalgebra::Vector3::new((x as f64 - 39.5) / f, (y as f64 - 29.5) / f, 1.0);
            // The wall is the plane y_world = 1000 (north of the head).
            let dir = pose.rotation * d;
            let t = (1000.0 - pose.translation.vector.y) / dir.y;
            let p = d * t;
            [p.x as f32, p.y as f32, p.z as f32]
        });
        MosaicView::from_point_map(pan_deg, 0.0, &map)
    }

    #[test]
    fn overlapping_views_are_cut_at_the_bisector_and_keep_the_coverage() {
        let head = PanTiltHead::default();
        let views: Vec<MosaicView> = [-10.0, 0.0, 10.0].map(|p| wall_view(p, &head)).to_vec();
        let c = cut(&head, &views, &CutParams::default());
        assert_eq!(c.unfitted_views, 0);
        // Each point of view 0 (pan −10°) kept lies left of the bisector at pan −5°, give or
        // take the seam; the middle view keeps the middle.
        let pose = head.world_from_camera(-10.0, 0.0);
        for (p, k) in views[0].points_mm.iter().zip(&c.keep[0]) {
            let w = pose * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let bearing = w.x.atan2(w.y).to_degrees();
            if *k {
                assert!(bearing < -5.0 + 0.6, "kept at bearing {bearing}");
            }
        }
        // The field spans about ±21.6° around each view: 3 views overlap heavily, and the cut
        // keeps roughly the union of the field once.
        let total: usize = views.iter().map(|v| v.points_mm.len()).sum();
        let kept = c.kept();
        assert!(kept < total * 2 / 3, "{kept} of {total}");
        assert!(c.dropped_overlap > 0 && c.dropped_seam > 0, "{c:?}");
        // No two kept points of different views closer than a footprint (1000 mm / 100 px).
        let (pts, _) = super::super::merge(&head, &views);
        let owner: Vec<usize> = views
            .iter()
            .enumerate()
            .flat_map(|(i, v)| std::iter::repeat_n(i, v.points_mm.len()))
            .collect();
        let flags: Vec<bool> = c.keep.iter().flatten().copied().collect();
        let kept_pts: Vec<(usize, [f32; 3])> = pts
            .iter()
            .zip(&owner)
            .zip(&flags)
            .filter(|(_, k)| **k)
            .map(|((p, o), _)| (*o, *p))
            .collect();
        for (i, (oa, a)) in kept_pts.iter().enumerate() {
            for (ob, b) in &kept_pts[i + 1..] {
                if oa != ob {
                    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                        .sqrt();
                    assert!(d >= 10.0, "{d} mm between views {oa} and {ob}");
                }
            }
        }
        // Coverage: every point dropped has a kept point within 2 footprints.
        for (p, k) in pts.iter().zip(&flags) {
            if !*k {
                let near = kept_pts.iter().any(|(_, q)| {
                    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)
                        < 20.0 * 20.0
                });
                assert!(near, "a hole at {p:?}");
            }
        }
    }

    #[test]
    fn a_view_with_a_hole_keeps_the_neighbours_points_there() {
        let head = PanTiltHead::default();
        let mut views: Vec<MosaicView> = [0.0, 10.0].map(|p| wall_view(p, &head)).to_vec();
        // View 1 measured nothing in its left half: view 0 must keep its points there.
        let v = &mut views[1];
        let keep: Vec<bool> = v.pixels.iter().map(|px| px[0] >= 40.0).collect();
        let mut it = keep.iter();
        v.points_mm.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        v.pixels.retain(|_| *it.next().unwrap());
        let with_hole = cut(&head, &views, &CutParams::default());
        let full = cut(
            &head,
            &[wall_view(0.0, &head), wall_view(10.0, &head)],
            &CutParams::default(),
        );
        // View 0 keeps the bearings from 5° (the bisector) to 10° (view 1's centre), about
        // 8 or 9 columns of its 60 rows, that view 1 would have taken.
        let (a, b) = (
            with_hole.keep[0].iter().filter(|k| **k).count(),
            full.keep[0].iter().filter(|k| **k).count(),
        );
        assert!(a >= b + 7 * 60, "{a} with the hole, {b} without");
        // Views behind each other's backs, or one without points, cut nothing.
        let lone = cut(
            &head,
            &[
                wall_view(0.0, &head),
                MosaicView::from_points(0.0, 0.0, &[], (1.0, 1.0), (0.0, 0.0), (1, 1)),
            ],
            &CutParams::default(),
        );
        assert_eq!(lone.kept(), 80 * 60);
        assert_eq!(lone.unfitted_views, 1);
    }
}
