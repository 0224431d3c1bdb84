//! Seeded randomness: SplitMix64 (Steele, Lea & Flood 2014), small and reproducible on
//! every platform, and a hash for procedural textures.

use phyllo_image::rng::SplitMix64;
pub use phyllo_image::rng::mix;

/// A seeded generator ([`SplitMix64`]) with the draws scenes need.
#[derive(Clone, Debug)]
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform on [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0.uniform()
    }

    /// Uniform on [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(f64::MIN_POSITIVE);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Von Mises angle (radians, in (−π, π] around `mean_rad`) with concentration `kappa`
    /// (> 0), by the rejection method of Best & Fisher (1979).
    pub fn von_mises(&mut self, mean_rad: f64, kappa: f64) -> f64 {
        let a = 1.0 + (1.0 + 4.0 * kappa * kappa).sqrt();
        let b = (a - (2.0 * a).sqrt()) / (2.0 * kappa);
        let r = (1.0 + b * b) / (2.0 * b);
        loop {
            let (u1, u2, u3) = (self.uniform(), self.uniform(), self.uniform());
            let z = (std::f64::consts::PI * u1).cos();
            let f = (1.0 + r * z) / (r + z);
            let c = kappa * (r - f);
            let u2 = u2.max(f64::MIN_POSITIVE);
            if c * (2.0 - c) - u2 > 0.0 || (c / u2).ln() + 1.0 - c >= 0.0 {
                let theta = f.clamp(-1.0, 1.0).acos();
                return mean_rad + if u3 < 0.5 { -theta } else { theta };
            }
        }
    }
}

/// A deterministic value in [0, 1) for integer lattice point `(i, j)` and a seed.
pub fn lattice(seed: u64, i: i64, j: i64) -> f64 {
    let h = mix(seed
        ^ mix((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Von Mises draws: circular mean at the given mean, mean resultant length
    /// I₁(κ)/I₀(κ) (0.6978 for κ = 2, 0.9352 for κ = 8; Abramowitz & Stegun 9.8).
    #[test]
    fn von_mises_moments() {
        for (kappa, want_r) in [(2.0, 0.6978), (8.0, 0.9352)] {
            let mut rng = Rng::new(11);
            let n = 40_000;
            let (mut c, mut s) = (0.0, 0.0);
            for _ in 0..n {
                let t = rng.von_mises(1.0, kappa);
                c += t.cos();
                s += t.sin();
            }
            let (c, s) = (c / n as f64, s / n as f64);
            let r = c.hypot(s);
            assert!((r - want_r).abs() < 0.006, "kappa {kappa}: R {r}");
            assert!((s.atan2(c) - 1.0).abs() < 0.02, "mean {}", s.atan2(c));
        }
    }
}
