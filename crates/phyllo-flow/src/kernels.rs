//! Optimized spatio-temporal derivative filters for 3- and 5-frame optical flow.
//!
//! Each filter set is separable: the derivative along one axis is a 1D derivative kernel
//! `d` along that axis times a 1D smoothing kernel `p` along each other axis, as in Scharr's
//! optimized filter families (Scharr, Körkel & Jähne 1997; Scharr 2000, 2005). The temporal
//! kernels have as many taps as there are frames and are evaluated at the central frame only.
//!
//! # How the kernels were obtained
//!
//! The taps are not copied from a table: [`optimize`] derives them, and a test checks that
//! it reproduces the constants below.
//!
//! - Kernels of radius `r` are `p = (p_r … p_1, p₀, p_1 … p_r)` with `p₀ = 1 − 2Σ p_j` (so
//!   a constant passes unchanged), and `d = (−d_r … −d_1, 0, d_1 … d_r)` with `2Σ j·d_j = 1`
//!   (so a unit ramp has derivative 1). Their transfer functions are
//!   `P(k) = p₀ + 2Σ p_j cos(jk)` and `D(k) = 2Σ d_j sin(jk)`.
//! - Each pair is also held consistent to third order, `D(k)/P(k) = k + O(k⁵)`, i.e.
//!   `Σ j³d_j / 3 = Σ j²p_j`: without it the low frequencies, where images hold most of their
//!   energy, carry a relative velocity bias ∝ k² (about 1e-3 at k = 0.5 rad/px, measured).
//!   This leaves the 3-tap pair no freedom, `(−1, 0, 1)/2` with `(1, 4, 1)/6`, and each
//!   5-tap pair two free taps, `d₂` and `p₂`.
//! - For a pattern translating with velocity `(u_x, u_y)` px/frame, a plane wave of spatial
//!   frequency `(k_x, k_y)` has the temporal frequency `k_t = −(u_x k_x + u_y k_y)`. The
//!   filters estimate its normal velocity as `−G_t / |G_s|` from the filtered gradient
//!   `G = (D_s(k_x)P_s(k_y)P_t(k_t), P_s(k_x)D_s(k_y)P_t(k_t), P_s(k_x)P_s(k_y)D_t(k_t))`;
//!   the truth is `−k_t / |k_s|`.
//! - The cost is the squared normal-velocity error relative to the speed |u| (depth errors
//!   are relative errors of `u_x`), weighted by `w(k) = cos⁴(k_x/2)·cos⁴(k_y/2)` (a low-pass
//!   weight: images hold more energy at low frequencies, and the spectrum vanishes at the
//!   Nyquist frequency), summed over a 32 × 32 grid of spatial frequencies on (−π, π)² and
//!   velocities `u_x ∈ {±0.2, ±0.4, …, ±1}`, `u_y ∈ {−0.4, −0.2, 0, 0.2, 0.4}` px/frame (the
//!   method's working range; stage motion has `u_y = 0`), skipping waves whose temporal
//!   frequency aliases (|k_t| > π).
//! - Minimizer: Nelder–Mead from binomial kernels, restarted until it stops improving.
//!
//! Spatial kernels have radius 2 (5 taps) in both sets: the 3-frame set pairs them with the
//! 3-tap temporal kernels, so the optimizer can make the spatial taps compensate the short
//! temporal derivative.

/// One separable spatio-temporal filter set.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterSet {
    /// Spatial derivative kernel (correlation taps, left to right; antisymmetric).
    pub spatial_derivative: Vec<f32>,
    /// Spatial smoothing kernel (symmetric, sums to 1).
    pub spatial_smoothing: Vec<f32>,
    /// Temporal derivative kernel, one tap per frame (antisymmetric).
    pub temporal_derivative: Vec<f32>,
    /// Temporal smoothing kernel, one tap per frame (symmetric, sums to 1).
    pub temporal_smoothing: Vec<f32>,
}

/// Free parameters of the 3-frame set: spatial `d₂, p₂` (the 3-tap temporal pair has none
/// left: `(−1, 0, 1)/2` and `(1, 4, 1)/6`) (from [`optimize`]`(3)`).
pub const FRAMES3_PARAMS: [f64; 2] = [0.10610758068863428, 0.03284313474725635];
/// Free parameters of the 5-frame set: spatial `d₂, p₂`, temporal `d₂, p₂`
/// (from [`optimize`]`(5)`).
pub const FRAMES5_PARAMS: [f64; 4] = [
    0.09336889241503621,
    0.02697289057721422,
    0.09834765946481427,
    0.029028940134163177,
];

/// The optimized filter set for `frames` frames (3 or 5), or `None` for other counts.
pub fn for_frames(frames: usize) -> Option<FilterSet> {
    match frames {
        3 => Some(FilterSet::from_params(1, &FRAMES3_PARAMS)),
        5 => Some(FilterSet::from_params(2, &FRAMES5_PARAMS)),
        _ => None,
    }
}

/// The plain filter set for `frames` frames (3 or 5): central differences `(−1, 0, 1)/2`
/// and binomial smoothing, the yardstick the optimized kernels are measured against.
pub fn plain(frames: usize) -> Option<FilterSet> {
    let (spatial, temporal) = plain_kernels(frames)?;
    Some(FilterSet::from_kernels(&spatial, &temporal))
}

/// Central difference (d₁ = 1/2, d₂ = 0) with binomial smoothing (1 4 6 4 1)/16 in space and
/// in time for 5 frames; (1 2 1)/4 in time for 3 frames.
fn plain_kernels(frames: usize) -> Option<(Kernel1, Kernel1)> {
    let binomial = Kernel1 {
        derivative: vec![0.5, 0.0],
        smoothing: vec![0.25, 0.0625],
    };
    let temporal = match frames {
        3 => Kernel1 {
            derivative: vec![0.5],
            smoothing: vec![0.25],
        },
        5 => binomial.clone(),
        _ => return None,
    };
    Some((binomial, temporal))
}

/// Half-kernels: `derivative[j−1] = d_j`, `smoothing[j−1] = p_j` for j = 1..=r.
#[derive(Clone, Debug, PartialEq)]
struct Kernel1 {
    derivative: Vec<f64>,
    smoothing: Vec<f64>,
}

impl Kernel1 {
    fn radius(&self) -> usize {
        self.derivative.len()
    }

    /// From the free parameters: none for r = 1; `[d₂, p₂]` for r = 2. The remaining taps
    /// follow from the constraints (unit gain, unit ramp slope, and `D(k)/P(k) = k + O(k⁵)`).
    fn from_free(r: usize, free: &[f64]) -> Self {
        if r == 1 {
            Self {
                derivative: vec![0.5],
                smoothing: vec![1.0 / 6.0],
            }
        } else {
            let (d2, p2) = (free[0], free[1]);
            Self {
                derivative: vec![(1.0 - 4.0 * d2) / 2.0, d2],
                smoothing: vec![(0.5 + 6.0 * d2) / 3.0 - 4.0 * p2, p2],
            }
        }
    }

    fn p0(&self) -> f64 {
        1.0 - 2.0 * self.smoothing.iter().sum::<f64>()
    }

    fn taps_derivative(&self) -> Vec<f32> {
        let r = self.radius();
        (0..=2 * r)
            .map(|i| {
                let j = i as i64 - r as i64;
                match j.cmp(&0) {
                    std::cmp::Ordering::Less => -self.derivative[(-j) as usize - 1],
                    std::cmp::Ordering::Equal => 0.0,
                    std::cmp::Ordering::Greater => self.derivative[j as usize - 1],
                }
            })
            .map(|v| v as f32)
            .collect()
    }

    fn taps_smoothing(&self) -> Vec<f32> {
        let r = self.radius();
        (0..=2 * r)
            .map(|i| {
                let j = (i as i64 - r as i64).unsigned_abs() as usize;
                if j == 0 {
                    self.p0()
                } else {
                    self.smoothing[j - 1]
                }
            })
            .map(|v| v as f32)
            .collect()
    }

    /// `D(k)` and `P(k)` from `(cos jk, sin jk)` for j = 1..=r.
    fn transfer(&self, cs: &[(f64, f64)]) -> (f64, f64) {
        let mut d = 0.0;
        let mut p = self.p0();
        for (j, &(c, s)) in cs.iter().enumerate().take(self.radius()) {
            d += 2.0 * self.derivative[j] * s;
            p += 2.0 * self.smoothing[j] * c;
        }
        (d, p)
    }
}

impl FilterSet {
    fn from_kernels(spatial: &Kernel1, temporal: &Kernel1) -> Self {
        Self {
            spatial_derivative: spatial.taps_derivative(),
            spatial_smoothing: spatial.taps_smoothing(),
            temporal_derivative: temporal.taps_derivative(),
            temporal_smoothing: temporal.taps_smoothing(),
        }
    }

    fn from_params(r_t: usize, params: &[f64]) -> Self {
        let (s, t) = split(r_t, params);
        Self::from_kernels(&s, &t)
    }

    /// Number of frames the set needs.
    pub fn frames(&self) -> usize {
        self.temporal_derivative.len()
    }

    /// `√(Var I_x / Var I_t)` under white sensor noise: the factor that gives the temporal
    /// derivative the noise level of the spatial ones, so that total least squares (which
    /// assumes equal noise in every component) is unbiased (equilibration; Mühlich & Mester
    /// 1998).
    pub fn noise_balance(&self) -> f64 {
        let sq = |k: &[f32]| k.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>();
        let var_x = sq(&self.spatial_derivative)
            * sq(&self.spatial_smoothing)
            * sq(&self.temporal_smoothing);
        let var_t = sq(&self.spatial_smoothing)
            * sq(&self.spatial_smoothing)
            * sq(&self.temporal_derivative);
        (var_x / var_t).sqrt()
    }

    /// Spatial radius (px).
    pub fn spatial_radius(&self) -> usize {
        self.spatial_derivative.len() / 2
    }
}

fn split(r_t: usize, params: &[f64]) -> (Kernel1, Kernel1) {
    let spatial = Kernel1::from_free(2, &params[..2]);
    let temporal = Kernel1::from_free(r_t, &params[2..]);
    (spatial, temporal)
}

/// One sample of the cost: the trigonometric tables of a plane wave and its weight.
struct Sample {
    x: [(f64, f64); 2],
    y: [(f64, f64); 2],
    t: [(f64, f64); 2],
    /// True normal velocity −k_t/|k_s|.
    normal_velocity: f64,
    /// The velocity's magnitude |u|: errors count relative to it.
    speed: f64,
    weight: f64,
}

fn samples() -> Vec<Sample> {
    let n = 32;
    let mut out = Vec::new();
    let table = |k: f64| [(k.cos(), k.sin()), ((2.0 * k).cos(), (2.0 * k).sin())];
    for iy in 0..n {
        let ky = -std::f64::consts::PI + (iy as f64 + 0.5) * std::f64::consts::TAU / n as f64;
        for ix in 0..n {
            let kx = -std::f64::consts::PI + (ix as f64 + 0.5) * std::f64::consts::TAU / n as f64;
            let weight = (kx / 2.0).cos().powi(4) * (ky / 2.0).cos().powi(4);
            let ks = kx.hypot(ky);
            for iu in 0..10 {
                // u_x ∈ {−1, −0.8, …, −0.2, 0.2, …, 1}: the working range, both directions.
                let ux = if iu < 5 {
                    -1.0 + 0.2 * iu as f64
                } else {
                    0.2 * (iu - 4) as f64
                };
                for iv in 0..5 {
                    let uy = -0.4 + 0.2 * iv as f64;
                    let kt = -(ux * kx + uy * ky);
                    if kt.abs() > std::f64::consts::PI {
                        continue;
                    }
                    out.push(Sample {
                        x: table(kx),
                        y: table(ky),
                        t: table(kt),
                        normal_velocity: -kt / ks,
                        speed: ux.hypot(uy),
                        weight,
                    });
                }
            }
        }
    }
    out
}

/// The cost of [`optimize`] for a spatial/temporal kernel pair.
fn cost(spatial: &Kernel1, temporal: &Kernel1, samples: &[Sample]) -> f64 {
    let mut total = 0.0;
    for s in samples {
        let (dx, px) = spatial.transfer(&s.x);
        let (dy, py) = spatial.transfer(&s.y);
        let (dt, pt) = temporal.transfer(&s.t);
        let gx = dx * py * pt;
        let gy = px * dy * pt;
        let gt = px * py * dt;
        let gs = gx.hypot(gy);
        let est = if gs > 1e-12 { -gt / gs } else { 0.0 };
        let e = (est - s.normal_velocity) / s.speed;
        total += s.weight * e * e;
    }
    total
}

/// The cost of a filter set's free parameters (lower is better); see the module docs.
pub fn filter_cost(frames: usize, params: &[f64]) -> Option<f64> {
    let r_t = match (frames, params.len()) {
        (3, 2) => 1,
        (5, 4) => 2,
        _ => return None,
    };
    let (s, t) = split(r_t, params);
    Some(cost(&s, &t, &samples()))
}

/// The cost of the [`plain`] filters for `frames` frames.
pub fn plain_cost(frames: usize) -> Option<f64> {
    let (spatial, temporal) = plain_kernels(frames)?;
    Some(cost(&spatial, &temporal, &samples()))
}

/// Derives the free parameters of the filter set for `frames` frames (3 or 5) by minimizing
/// the weighted normal-velocity error (module docs). Deterministic.
pub fn optimize(frames: usize) -> Option<Vec<f64>> {
    // Start from the spatial taps of the consistent 5-tap pair with d₂ = p₂ = 0 relaxed to
    // small values; 5 frames start from the 3-frame optimum in space.
    let start: Vec<f64> = match frames {
        3 => vec![0.05, 0.02],
        5 => {
            let p3 = optimize(3)?;
            vec![p3[0], p3[1], 0.05, 0.02]
        }
        _ => return None,
    };
    let s = samples();
    let r_t = if frames == 3 { 1 } else { 2 };
    let f = |p: &[f64]| {
        let (a, b) = split(r_t, p);
        cost(&a, &b, &s)
    };
    let mut best = start;
    let mut best_cost = f(&best);
    for _ in 0..8 {
        let (p, c) = nelder_mead(&f, &best, 0.05, 4000);
        let improved = c < best_cost * (1.0 - 1e-9);
        best = p;
        best_cost = c;
        if !improved {
            break;
        }
    }
    Some(best)
}

/// Nelder–Mead simplex minimisation (Nelder & Mead 1965, standard coefficients) from `x0`
/// with initial step `step`, for at most `max_evals` evaluations.
fn nelder_mead(
    f: &impl Fn(&[f64]) -> f64,
    x0: &[f64],
    step: f64,
    max_evals: usize,
) -> (Vec<f64>, f64) {
    let n = x0.len();
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    simplex.push((x0.to_vec(), f(x0)));
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += step;
        let v = f(&x);
        simplex.push((x, v));
    }
    let mut evals = n + 1;
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let spread = simplex[n].1 - simplex[0].1;
        if spread.abs() <= 1e-15 * simplex[0].1.abs().max(1e-300) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|s| s.0[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (simplex[n].0[j] - centroid[j]))
                .collect()
        };
        let reflected = along(-1.0);
        let fr = f(&reflected);
        evals += 1;
        if fr < simplex[0].1 {
            let expanded = along(-2.0);
            let fe = f(&expanded);
            evals += 1;
            simplex[n] = if fe < fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (reflected, fr);
        } else {
            let contracted = if fr < simplex[n].1 {
                along(-0.5)
            } else {
                along(0.5)
            };
            let fc = f(&contracted);
            evals += 1;
            if fc < fr.min(simplex[n].1) {
                simplex[n] = (contracted, fc);
            } else {
                let best = simplex[0].0.clone();
                for s in simplex.iter_mut().skip(1) {
                    for (v, b) in s.0.iter_mut().zip(&best) {
                        *v = b + 0.5 * (*v - b);
                    }
                    s.1 = f(&s.0);
                }
                evals += n;
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, v) = simplex.swap_remove(0);
    (x, v)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "tests fail loudly")]
mod tests {
    use super::*;

    #[test]
    fn optimizer_reproduces_the_committed_kernels() {
        for (frames, committed) in [(3, &FRAMES3_PARAMS[..]), (5, &FRAMES5_PARAMS[..])] {
            let derived = optimize(frames).unwrap();
            for (d, c) in derived.iter().zip(committed) {
                assert!((d - c).abs() < 1e-9, "{frames} frames: derived {derived:?}");
            }
            let optimized = filter_cost(frames, committed).unwrap();
            let plain = plain_cost(frames).unwrap();
            assert!(optimized < plain / 100.0, "{optimized} vs plain {plain}");
        }
    }

    #[test]
    fn kernels_pass_constants_and_unit_ramps() {
        for frames in [3, 5] {
            let set = for_frames(frames).unwrap();
            assert_eq!(set.frames(), frames);
            for (d, p) in [
                (&set.spatial_derivative, &set.spatial_smoothing),
                (&set.temporal_derivative, &set.temporal_smoothing),
            ] {
                let r = d.len() as f32 / 2.0 - 0.5;
                let sum_p: f32 = p.iter().sum();
                let ramp: f32 = d.iter().enumerate().map(|(i, t)| t * (i as f32 - r)).sum();
                let sum_d: f32 = d.iter().sum();
                assert!(
                    (sum_p - 1.0).abs() < 1e-6 && (ramp - 1.0).abs() < 1e-6,
                    "{set:?}"
                );
                assert!(sum_d.abs() < 1e-7);
                assert!(p.iter().zip(p.iter().rev()).all(|(a, b)| a == b));
            }
        }
        assert!(for_frames(4).is_none());
    }
}
