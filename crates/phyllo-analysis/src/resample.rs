//! Monte-Carlo resampling of leaf patches to a fixed leaf area (the seed's §5.3, Rascher et
//! al.): the number of patches reconstructed differs between captures (illumination,
//! shadows), and distributions from different amounts of leaf area are not comparable. So for
//! each capture and treatment patches are drawn at random, without replacement, until their
//! 3D area reaches a budget — 0.15 × the ground area in the seed — and the distribution is
//! computed from the draw; the draw is repeated (10 times in the seed) and the results
//! averaged.
//!
//! Draws come from a seeded generator ([`phyllo_image::rng::SplitMix64`]), so a result is
//! reproducible from its parameters.

use phyllo_image::rng::SplitMix64;

use crate::angles::{histogram, mean_tilt_deg};

/// The resampling parameters. Defaults are the seed's share (0.15) and repetitions (10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResampleParams {
    /// Leaf area drawn per repetition (mm²): 0.15 × the ground area in the seed.
    pub budget_mm2: f64,
    /// Repetitions.
    pub repetitions: usize,
    /// Seed of the draws.
    pub seed: u64,
}

impl ResampleParams {
    /// The seed's budget for a ground area (mm²): 0.15 of it, 10 repetitions.
    pub fn for_ground_area(ground_mm2: f64, seed: u64) -> Self {
        Self {
            budget_mm2: 0.15 * ground_mm2,
            repetitions: 10,
            seed,
        }
    }
}

/// What the repetitions gave.
#[derive(Clone, Debug, PartialEq)]
pub struct Resampled {
    /// Mean over the repetitions of the area-weighted MTA (degrees).
    pub mta_deg: f64,
    /// Standard deviation of the MTA over the repetitions (degrees).
    pub mta_sd_deg: f64,
    /// Mean over the repetitions of the normalized 10° zenith histogram on [0°, 90°].
    pub zenith_share_10deg: Vec<f64>,
    /// Mean number of patches per draw.
    pub patches_per_draw: f64,
    /// Mean 3D area per draw (mm²).
    pub area_per_draw_mm2: f64,
    /// Whether the patches held at least the budget; if not, every draw is all of them and
    /// the result is not comparable with fuller captures.
    pub budget_reached: bool,
}

/// The indices of one draw: a random order of the patches, taken while the running area
/// stays within the budget (a patch that would exceed it is skipped and the next tried).
pub fn draw(area_mm2: &[f64], budget_mm2: f64, rng_seed: u64) -> Vec<usize> {
    let mut rng = SplitMix64(rng_seed);
    let mut order: Vec<usize> = (0..area_mm2.len()).collect();
    // Fisher–Yates.
    for i in (1..order.len()).rev() {
        let j = rng.below(i + 1);
        order.swap(i, j);
    }
    let mut total = 0.0;
    let mut out = Vec::new();
    for i in order {
        let a = area_mm2[i];
        if !(a.is_finite() && a > 0.0) {
            continue;
        }
        if total + a <= budget_mm2 {
            total += a;
            out.push(i);
        }
    }
    out
}

/// Resamples patches (zenith in degrees, 3D area in mm²) to the budget; `None` without
/// patches or repetitions.
pub fn resample(zenith_deg: &[f64], area_mm2: &[f64], p: &ResampleParams) -> Option<Resampled> {
    if zenith_deg.is_empty() || zenith_deg.len() != area_mm2.len() || p.repetitions == 0 {
        return None;
    }
    let total: f64 = area_mm2.iter().filter(|a| a.is_finite() && **a > 0.0).sum();
    let mut mtas = Vec::with_capacity(p.repetitions);
    let mut share = vec![0.0; 9];
    let (mut count, mut area) = (0.0, 0.0);
    for r in 0..p.repetitions {
        // One well-separated stream per repetition.
        let seed = SplitMix64(p.seed ^ (r as u64).wrapping_mul(0xd1b5_4a32_d192_ed03)).next_u64();
        let pick = draw(area_mm2, p.budget_mm2, seed);
        let z: Vec<f64> = pick.iter().map(|&i| zenith_deg[i]).collect();
        let a: Vec<f64> = pick.iter().map(|&i| area_mm2[i]).collect();
        let Some(m) = mean_tilt_deg(&z, &a) else {
            continue;
        };
        mtas.push(m);
        for (s, v) in share
            .iter_mut()
            .zip(histogram(&z, &a, 0.0, 90.0, 10.0).share)
        {
            *s += v;
        }
        count += pick.len() as f64;
        area += a.iter().sum::<f64>();
    }
    let k = mtas.len();
    if k == 0 {
        return None;
    }
    let kf = k as f64;
    let mean = mtas.iter().sum::<f64>() / kf;
    let sd = if k > 1 {
        (mtas.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (kf - 1.0)).sqrt()
    } else {
        0.0
    };
    Some(Resampled {
        mta_deg: mean,
        mta_sd_deg: sd,
        zenith_share_10deg: share.into_iter().map(|s| s / kf).collect(),
        patches_per_draw: count / kf,
        area_per_draw_mm2: area / kf,
        budget_reached: total >= p.budget_mm2,
    })
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    /// A population: zenith uniform on [0°, 90°), area 100–1100 mm², from a fixed stream.
    fn population(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut g = SplitMix64(seed);
        let u = |g: &mut SplitMix64| (g.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (0..n)
            .map(|_| (90.0 * u(&mut g), 100.0 + 1000.0 * u(&mut g)))
            .unzip()
    }

    #[test]
    fn a_draw_fills_the_budget_without_repeats() {
        let (_, area) = population(500, 3);
        let pick = draw(&area, 20_000.0, 9);
        let total: f64 = pick.iter().map(|&i| area[i]).sum();
        // Within the budget, and short of it by less than the smallest patch left out.
        assert!(total <= 20_000.0);
        let left_min = (0..area.len())
            .filter(|i| !pick.contains(i))
            .map(|i| area[i])
            .fold(f64::INFINITY, f64::min);
        assert!(
            20_000.0 - total < left_min,
            "total {total}, smallest left {left_min}"
        );
        let mut sorted = pick.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), pick.len());
        // The same seed draws the same patches; another seed others.
        assert_eq!(draw(&area, 20_000.0, 9), pick);
        assert_ne!(draw(&area, 20_000.0, 10), pick);
    }

    /// Two captures of one canopy with 2000 and 150 patches: resampled to the same area,
    /// both estimate the population's MTA, and the fuller capture's draws are as spread as
    /// the sparse one's (comparable sample sizes), which plain MTAs are not.
    #[test]
    fn resampling_makes_unequal_captures_comparable() {
        let (z, a) = population(2000, 1);
        let truth = mean_tilt_deg(&z, &a).unwrap();
        let p = ResampleParams {
            budget_mm2: 60_000.0,
            repetitions: 200,
            seed: 7,
        };
        let full = resample(&z, &a, &p).unwrap();
        let (zs, as_) = (&z[..150], &a[..150]);
        let sparse = resample(zs, as_, &p).unwrap();
        assert!(full.budget_reached && sparse.budget_reached);
        assert!(
            (full.mta_deg - truth).abs() < 0.6,
            "{} vs {truth}",
            full.mta_deg
        );
        // ~100 patches per draw either way.
        assert!((full.patches_per_draw - sparse.patches_per_draw).abs() < 10.0);
        assert!(full.area_per_draw_mm2 <= 60_000.0 && full.area_per_draw_mm2 > 59_000.0);
        // The MTA spread of a draw of ~100 patches: 26°/√100 ≈ 2.6° for uniform zeniths
        // (less for the sparse capture, whose draws share patches).
        assert!(
            (2.0..3.2).contains(&full.mta_sd_deg),
            "sd {}",
            full.mta_sd_deg
        );
        let shares: f64 = full.zenith_share_10deg.iter().sum();
        assert!((shares - 1.0).abs() < 1e-9);
        // Reproducible.
        assert_eq!(resample(&z, &a, &p).unwrap(), full);
    }

    #[test]
    fn too_little_area_is_flagged() {
        let r = resample(
            &[30.0, 40.0],
            &[100.0, 200.0],
            &ResampleParams::for_ground_area(1e6, 1),
        )
        .unwrap();
        assert!(!r.budget_reached);
        assert_eq!(r.patches_per_draw, 2.0);
        assert!(resample(&[], &[], &ResampleParams::for_ground_area(1e6, 1)).is_none());
    }
}
