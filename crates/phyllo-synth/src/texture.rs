//! Procedural surface appearance, bound to surface coordinates (mm) so every view agrees.

use serde::{Deserialize, Serialize};

use crate::rng::lattice;

/// Reflectance of a surface point: RGB albedo on [0, 1] and near-infrared reflectance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Albedo {
    /// Red, green, blue reflectance on [0, 1].
    pub rgb: [f64; 3],
    /// Near-infrared reflectance on [0, 1] (leaves reflect strongly, soil and water weakly).
    pub nir: f64,
}

/// How a surface looks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Texture {
    /// One colour.
    Solid {
        /// RGB on [0, 1].
        rgb: [f64; 3],
        /// NIR reflectance on [0, 1].
        nir: f64,
    },
    /// A leaf: a green base modulated by multi-octave value noise, darker veins (midrib along
    /// +x and lateral veins), and optional spray dots.
    Leaf {
        /// Base RGB on [0, 1] (the seed's HSV bounds accept the defaults).
        rgb: [f64; 3],
        /// Relative brightness variation of the noise (0..1).
        variation: f64,
        /// Size of the coarsest noise octave (mm).
        feature_mm: f64,
        /// Lateral vein spacing (mm); 0 for none.
        vein_spacing_mm: f64,
        /// Diameter of spray dots (mm); 0 for none.
        dot_mm: f64,
        /// Seed of the pattern.
        seed: u64,
    },
    /// Multi-octave value noise around a base colour (soil, backgrounds, stereo texture).
    Noise {
        /// Base RGB on [0, 1].
        rgb: [f64; 3],
        /// Relative variation (0..1).
        variation: f64,
        /// Size of the coarsest octave (mm).
        feature_mm: f64,
        /// NIR reflectance on [0, 1].
        nir: f64,
        /// Seed of the pattern.
        seed: u64,
    },
    /// A chessboard of `cols × rows` squares of `square_mm`, centred, in a white margin.
    Checker {
        /// Squares along x.
        cols: u32,
        /// Squares along y.
        rows: u32,
        /// Square size (mm).
        square_mm: f64,
    },
}

/// Value noise at `(x, y)` in units of the lattice: smooth (quintic) interpolation of lattice
/// values, on [0, 1).
fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (xi, yi) = (x.floor(), y.floor());
    let (fx, fy) = (x - xi, y - yi);
    let s = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let (sx, sy) = (s(fx), s(fy));
    let (i, j) = (xi as i64, yi as i64);
    let a = lattice(seed, i, j);
    let b = lattice(seed, i + 1, j);
    let c = lattice(seed, i, j + 1);
    let d = lattice(seed, i + 1, j + 1);
    let top = a + sx * (b - a);
    let bottom = c + sx * (d - c);
    top + sy * (bottom - top)
}

/// Four octaves of value noise, each half the size and half the weight, on about [−1, 1].
pub fn fractal_noise(seed: u64, x_mm: f64, y_mm: f64, feature_mm: f64) -> f64 {
    let (mut sum, mut weight, mut total, mut scale) = (0.0, 1.0, 0.0, 1.0 / feature_mm.max(1e-9));
    for octave in 0..4u64 {
        sum += weight
            * (2.0 * value_noise(seed.wrapping_add(octave * 7919), x_mm * scale, y_mm * scale)
                - 1.0);
        total += weight;
        weight *= 0.5;
        scale *= 2.0;
    }
    sum / total
}

fn scale_rgb(rgb: [f64; 3], k: f64) -> [f64; 3] {
    rgb.map(|c| (c * k).clamp(0.0, 1.0))
}

impl Texture {
    /// The albedo at surface coordinates `(u, v)` in mm.
    pub fn at(&self, u: f64, v: f64) -> Albedo {
        match *self {
            Self::Solid { rgb, nir } => Albedo { rgb, nir },
            Self::Noise {
                rgb,
                variation,
                feature_mm,
                nir,
                seed,
            } => {
                let k = 1.0 + variation * fractal_noise(seed, u, v, feature_mm);
                Albedo {
                    rgb: scale_rgb(rgb, k),
                    nir: (nir * k).clamp(0.0, 1.0),
                }
            }
            Self::Leaf {
                rgb,
                variation,
                feature_mm,
                vein_spacing_mm,
                dot_mm,
                seed,
            } => {
                let mut k = 1.0 + variation * fractal_noise(seed, u, v, feature_mm);
                // Midrib along +x, lateral veins at 45° toward the tip.
                if v.abs() < 0.6 {
                    k *= 0.8;
                }
                if vein_spacing_mm > 0.0 {
                    let phase = ((u - v.abs()) / vein_spacing_mm).rem_euclid(1.0);
                    if phase < 0.06 {
                        k *= 0.88;
                    }
                }
                if dot_mm > 0.0 {
                    // One dot per cell of 3 dot diameters, at a seeded position in the cell.
                    let cell = 3.0 * dot_mm;
                    let (ci, cj) = ((u / cell).floor() as i64, (v / cell).floor() as i64);
                    let cx = (ci as f64 + 0.2 + 0.6 * lattice(seed ^ 0xD07, ci, cj)) * cell;
                    let cy = (cj as f64 + 0.2 + 0.6 * lattice(seed ^ 0xD08, ci, cj)) * cell;
                    if (u - cx).hypot(v - cy) < dot_mm / 2.0 {
                        k *= 1.6;
                    }
                }
                Albedo {
                    rgb: scale_rgb(rgb, k),
                    nir: (0.55 * k).clamp(0.0, 1.0),
                }
            }
            Self::Checker {
                cols,
                rows,
                square_mm,
            } => {
                let (w, h) = (f64::from(cols) * square_mm, f64::from(rows) * square_mm);
                let (x, y) = (u + w / 2.0, v + h / 2.0);
                let inside = (0.0..w).contains(&x) && (0.0..h).contains(&y);
                let white = !inside
                    || ((x / square_mm).floor() as i64 + (y / square_mm).floor() as i64) % 2 == 1;
                let c = if white { 0.9 } else { 0.06 };
                Albedo {
                    rgb: [c; 3],
                    nir: c,
                }
            }
        }
    }
}

/// Leaf green that the seed's HSV bounds (H 49°–169°, S ≥ 19.6 %, V ≥ 13.7 %) accept.
pub const LEAF_GREEN: [f64; 3] = [0.22, 0.45, 0.12];
