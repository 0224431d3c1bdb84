//! Surfaces in their own frame: the surface lies in the local x-y plane (z = 0) or is bent
//! out of it, its front normal is local +z, and surface coordinates `(u, v)` are local
//! `(x, y)` in mm (arc length for bent surfaces), so textures are bound to the surface.

use serde::{Deserialize, Serialize};

/// A surface shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Shape {
    /// A flat polygon (a leaf outline); vertices in mm, counter-clockwise.
    Polygon {
        /// Outline vertices `(u, v)` in mm.
        outline: Vec<[f64; 2]>,
    },
    /// A polygon bent about an axis parallel to local y through `(0, 0, radius)`: a cylinder
    /// sheet. Bending is isometric, so the 3D area is the outline's area.
    BentPolygon {
        /// Outline vertices `(u, v)` in mm; u is the arc length along the bend.
        outline: Vec<[f64; 2]>,
        /// Radius of curvature (mm); positive curls toward +z, negative toward −z.
        radius_mm: f64,
    },
    /// A flat disc centred on the origin.
    Disc {
        /// Radius (mm).
        radius_mm: f64,
    },
    /// A flat rectangle centred on the origin.
    Rect {
        /// Extent along local x (mm).
        width_mm: f64,
        /// Extent along local y (mm).
        height_mm: f64,
    },
}

/// A hit on a surface, in the surface's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalHit {
    /// Ray parameter.
    pub t: f64,
    /// Surface coordinates (mm).
    pub uv: [f64; 2],
    /// Front normal at the hit, local frame (unit).
    pub normal: [f64; 3],
}

/// Even–odd point-in-polygon test.
pub fn inside_polygon(outline: &[[f64; 2]], u: f64, v: f64) -> bool {
    let mut inside = false;
    let n = outline.len();
    for i in 0..n {
        let [x1, y1] = outline[i];
        let [x2, y2] = outline[(i + n - 1) % n];
        if (y1 > v) != (y2 > v) && u < x1 + (v - y1) * (x2 - x1) / (y2 - y1) {
            inside = !inside;
        }
    }
    inside
}

/// Area (mm²) and centroid of a simple polygon (shoelace formula).
pub fn polygon_area_centroid(outline: &[[f64; 2]]) -> (f64, [f64; 2]) {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    let n = outline.len();
    for i in 0..n {
        let [x1, y1] = outline[i];
        let [x2, y2] = outline[(i + 1) % n];
        let cross = x1 * y2 - x2 * y1;
        a += cross;
        cx += (x1 + x2) * cross;
        cy += (y1 + y2) * cross;
    }
    let a = a / 2.0;
    if a.abs() < f64::MIN_POSITIVE {
        return (0.0, [0.0, 0.0]);
    }
    (a.abs(), [cx / (6.0 * a), cy / (6.0 * a)])
}

/// A leaf outline: base at the origin, tip at `(length, 0)`, `2·n` vertices.
///
/// `ovate` leaves are widest below the middle (half-width ∝ sin(π s^0.7)), elliptic ones at
/// the middle (∝ √(1 − (2s − 1)²)); s is the position along the midrib on [0, 1].
pub fn leaf_outline(length_mm: f64, width_mm: f64, ovate: bool, n: usize) -> Vec<[f64; 2]> {
    let half = |s: f64| {
        let f = if ovate {
            (std::f64::consts::PI * s.powf(0.7)).sin()
        } else {
            (1.0 - (2.0 * s - 1.0).powi(2)).max(0.0).sqrt()
        };
        0.5 * width_mm * f
    };
    let n = n.max(3);
    let mut pts: Vec<[f64; 2]> = (0..=n)
        .map(|i| i as f64 / n as f64)
        .map(|s| [s * length_mm, -half(s)])
        .collect();
    pts.extend(
        (1..n)
            .rev()
            .map(|i| i as f64 / n as f64)
            .map(|s| [s * length_mm, half(s)]),
    );
    pts
}

fn bounds_2d(outline: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in outline {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Smallest ray parameter accepted: hits closer than this (mm) are the surface the ray
/// starts on (shadow rays).
pub const T_MIN: f64 = 1e-6;

impl Shape {
    /// True 3D area (mm²).
    pub fn area_mm2(&self) -> f64 {
        match self {
            Self::Polygon { outline } | Self::BentPolygon { outline, .. } => {
                polygon_area_centroid(outline).0
            }
            Self::Disc { radius_mm } => std::f64::consts::PI * radius_mm * radius_mm,
            Self::Rect {
                width_mm,
                height_mm,
            } => width_mm * height_mm,
        }
    }

    /// The surface point and front normal at surface coordinates `(u, v)`, local frame.
    pub fn point_normal(&self, u: f64, v: f64) -> ([f64; 3], [f64; 3]) {
        match *self {
            Self::BentPolygon { radius_mm: r, .. } if r != 0.0 => {
                let a = u / r;
                (
                    [r * a.sin(), v, r * (1.0 - a.cos())],
                    [-a.sin(), 0.0, a.cos()],
                )
            }
            _ => ([u, v, 0.0], [0.0, 0.0, 1.0]),
        }
    }

    /// Surface coordinates of the centroid of the surface (mm).
    pub fn centroid_uv(&self) -> [f64; 2] {
        match self {
            Self::Polygon { outline } | Self::BentPolygon { outline, .. } => {
                polygon_area_centroid(outline).1
            }
            _ => [0.0, 0.0],
        }
    }

    /// Axis-aligned bounds in the local frame.
    pub fn local_bounds(&self) -> ([f64; 3], [f64; 3]) {
        match self {
            Self::Polygon { outline } => {
                let (lo, hi) = bounds_2d(outline);
                ([lo[0], lo[1], 0.0], [hi[0], hi[1], 0.0])
            }
            Self::BentPolygon { outline, radius_mm } => {
                let (lo, hi) = bounds_2d(outline);
                let r = radius_mm.abs();
                let reach = lo[0].abs().max(hi[0].abs());
                let sag = if reach >= r * std::f64::consts::FRAC_PI_2 {
                    r
                } else {
                    r * (1.0 - (reach / r).cos())
                };
                let (zlo, zhi) = if *radius_mm >= 0.0 {
                    (0.0, sag)
                } else {
                    (-sag, 0.0)
                };
                let xr = reach.min(r);
                ([-xr, lo[1], zlo], [xr, hi[1], zhi])
            }
            Self::Disc { radius_mm } => {
                ([-radius_mm, -radius_mm, 0.0], [*radius_mm, *radius_mm, 0.0])
            }
            Self::Rect {
                width_mm,
                height_mm,
            } => (
                [-width_mm / 2.0, -height_mm / 2.0, 0.0],
                [width_mm / 2.0, height_mm / 2.0, 0.0],
            ),
        }
    }

    /// Nearest intersection of the local ray `o + t·d` with `t > T_MIN`.
    pub fn intersect(&self, o: [f64; 3], d: [f64; 3]) -> Option<LocalHit> {
        let flat = |inside: &dyn Fn(f64, f64) -> bool| {
            if d[2] == 0.0 {
                return None;
            }
            let t = -o[2] / d[2];
            if t <= T_MIN {
                return None;
            }
            let (u, v) = (o[0] + t * d[0], o[1] + t * d[1]);
            inside(u, v).then_some(LocalHit {
                t,
                uv: [u, v],
                normal: [0.0, 0.0, 1.0],
            })
        };
        match self {
            Self::Polygon { outline } => flat(&|u, v| inside_polygon(outline, u, v)),
            Self::Disc { radius_mm } => flat(&|u, v| u * u + v * v <= radius_mm * radius_mm),
            Self::Rect {
                width_mm,
                height_mm,
            } => flat(&|u, v| u.abs() <= width_mm / 2.0 && v.abs() <= height_mm / 2.0),
            Self::BentPolygon { outline, radius_mm } => {
                if radius_mm.abs() < 1e-9 || !radius_mm.is_finite() {
                    return None;
                }
                // Mirror z for negative radii so the centre of curvature is at +|r|.
                let s = radius_mm.signum();
                let r = radius_mm.abs();
                let (oz, dz) = (s * o[2], s * d[2]);
                // (ox + t dx)² + (oz + t dz − r)² = r²
                let a = d[0] * d[0] + dz * dz;
                if a == 0.0 {
                    return None;
                }
                let b = 2.0 * (o[0] * d[0] + (oz - r) * dz);
                let c = o[0] * o[0] + (oz - r) * (oz - r) - r * r;
                let disc = b * b - 4.0 * a * c;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                let mut roots = [(-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)];
                roots.sort_by(f64::total_cmp);
                roots.into_iter().filter(|&t| t > T_MIN).find_map(|t| {
                    let (x, z) = (o[0] + t * d[0], oz + t * dz);
                    // Only the half of the cylinder that contains the origin (z < r).
                    if z >= r {
                        return None;
                    }
                    let angle = x.atan2(r - z);
                    let (u, v) = (r * angle, o[1] + t * d[1]);
                    inside_polygon(outline, u, v).then(|| LocalHit {
                        t,
                        uv: [u, v],
                        normal: [-angle.sin(), 0.0, s * angle.cos()],
                    })
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_area_and_inside() {
        let sq = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [0.0, 3.0]];
        assert_eq!(polygon_area_centroid(&sq), (6.0, [1.0, 1.5]));
        assert!(inside_polygon(&sq, 1.0, 1.0) && !inside_polygon(&sq, 2.5, 1.0));
        let leaf = leaf_outline(60.0, 30.0, false, 400);
        // An elliptic outline approaches the ellipse area π·a·b.
        let (a, c) = polygon_area_centroid(&leaf);
        assert!(
            (a / (std::f64::consts::PI * 30.0 * 15.0) - 1.0).abs() < 1e-3,
            "{a}"
        );
        assert!((c[0] - 30.0).abs() < 1e-6 && c[1].abs() < 1e-9);
    }

    #[test]
    fn bent_surface_hits_lie_on_the_sheet() {
        let shape = Shape::BentPolygon {
            outline: vec![[-20.0, -5.0], [20.0, -5.0], [20.0, 5.0], [-20.0, 5.0]],
            radius_mm: 30.0,
        };
        for (x, y) in [(0.0, 0.0), (10.0, 2.0), (-15.0, -4.0)] {
            let hit = shape
                .intersect([x, y, -100.0], [0.0, 0.0, 1.0])
                .expect("hit");
            let (p, n) = shape.point_normal(hit.uv[0], hit.uv[1]);
            assert!(
                (p[0] - x).abs() < 1e-9
                    && (p[1] - y).abs() < 1e-9
                    && (p[2] - (-100.0 + hit.t)).abs() < 1e-9
            );
            assert!((n[0] - hit.normal[0]).abs() < 1e-12 && (n[2] - hit.normal[2]).abs() < 1e-12);
        }
        let down = Shape::BentPolygon {
            outline: vec![[-20.0, -5.0], [20.0, -5.0], [20.0, 5.0], [-20.0, 5.0]],
            radius_mm: -30.0,
        };
        let hit = down
            .intersect([10.0, 0.0, 100.0], [0.0, 0.0, -1.0])
            .expect("hit");
        assert!(100.0 - hit.t < 0.0, "curls down");
    }
}
