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
}

/// A deterministic value in [0, 1) for integer lattice point `(i, j)` and a seed.
pub fn lattice(seed: u64, i: i64, j: i64) -> f64 {
    let h = mix(seed
        ^ mix((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}
