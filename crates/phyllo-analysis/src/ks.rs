//! The two-sample Kolmogorov–Smirnov test (two-sided).
//!
//! D = sup |F₁ − F₂| over the pooled values. The exact P = P(D' ≥ D) under the null is the
//! share of the C(m + n, m) monotone lattice paths from (0, 0) to (m, n) that reach a point
//! with |i/m − j/n| ≥ D (Hodges 1957); the share of paths that stay inside is accumulated
//! cell by cell as P(i, j) = (i·P(i−1, j) + j·P(i, j−1)) / (i + j), in integers for the band
//! test: |i·n − j·m| ≥ round(D·m·n). This is scipy's `ks_2samp(method="exact")`. Above
//! `EXACT_LIMIT` cells the asymptotic Kolmogorov distribution is used instead,
//! P ≈ 2 Σ (−1)^(k−1) exp(−2 k² λ²) with λ = √(mn/(m+n))·D.

/// Largest `m·n` for the exact P.
pub const EXACT_LIMIT: u64 = 50_000_000;

/// The result of [`ks_2samp`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KsResult {
    /// The statistic D.
    pub d: f64,
    /// Two-sided P value.
    pub p: f64,
    /// Whether P is exact.
    pub exact: bool,
}

/// Errors of the test.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum KsError {
    /// A sample is empty (after dropping non-finite values).
    #[error("the {which} sample has no finite values")]
    Empty {
        /// "first" or "second".
        which: &'static str,
    },
}

/// Two-sided two-sample KS test of `a` against `b` (non-finite values dropped).
pub fn ks_2samp(a: &[f64], b: &[f64]) -> Result<KsResult, KsError> {
    let mut x: Vec<f64> = a.iter().copied().filter(|v| v.is_finite()).collect();
    let mut y: Vec<f64> = b.iter().copied().filter(|v| v.is_finite()).collect();
    if x.is_empty() {
        return Err(KsError::Empty { which: "first" });
    }
    if y.is_empty() {
        return Err(KsError::Empty { which: "second" });
    }
    x.sort_by(f64::total_cmp);
    y.sort_by(f64::total_cmp);
    let (m, n) = (x.len(), y.len());
    // D over the pooled values: ECDFs counted with ties on the right.
    let (mut i, mut j, mut dmax_num) = (0usize, 0usize, 0i64);
    while i < m || j < n {
        let v = match (x.get(i), y.get(j)) {
            (Some(&a), Some(&b)) => a.min(b),
            (Some(&a), None) => a,
            (None, Some(&b)) => b,
            (None, None) => break,
        };
        while i < m && x[i] <= v {
            i += 1;
        }
        while j < n && y[j] <= v {
            j += 1;
        }
        // |i/m − j/n| · m·n in integers.
        dmax_num = dmax_num.max((i as i64 * n as i64 - j as i64 * m as i64).abs());
    }
    let d = dmax_num as f64 / (m as f64 * n as f64);
    let (p, exact) = if (m as u64) * (n as u64) <= EXACT_LIMIT {
        (exact_p(m, n, dmax_num), true)
    } else {
        (asymptotic_p(m, n, d), false)
    };
    Ok(KsResult {
        d,
        p: p.clamp(0.0, 1.0),
        exact,
    })
}

/// P(D' ≥ h/(m·n)) by lattice paths.
fn exact_p(m: usize, n: usize, h: i64) -> f64 {
    if h <= 0 {
        return 1.0;
    }
    let inside = |i: usize, j: usize| (i as i64 * n as i64 - j as i64 * m as i64).abs() < h;
    // One row of the (m + 1) × (n + 1) grid at a time.
    let mut prev = vec![0.0f64; n + 1];
    let mut cur = vec![0.0f64; n + 1];
    for i in 0..=m {
        for j in 0..=n {
            cur[j] = if !inside(i, j) {
                0.0
            } else if i == 0 && j == 0 {
                1.0
            } else {
                let up = if i > 0 { prev[j] * i as f64 } else { 0.0 };
                let left = if j > 0 { cur[j - 1] * j as f64 } else { 0.0 };
                (up + left) / (i + j) as f64
            };
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    1.0 - prev[n]
}

/// The asymptotic Kolmogorov distribution at λ = √(mn/(m+n))·D.
fn asymptotic_p(m: usize, n: usize, d: f64) -> f64 {
    let en = (m as f64 * n as f64) / (m + n) as f64;
    let lambda = en.sqrt() * d;
    if lambda < 0.2 {
        return 1.0;
    }
    let mut s = 0.0;
    for k in 1..200 {
        let kf = f64::from(k);
        let term = (-2.0 * kf * kf * lambda * lambda).exp();
        s += if k % 2 == 1 { term } else { -term };
        if term < 1e-17 {
            break;
        }
    }
    2.0 * s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_and_disjoint_samples() {
        let a = [1.0, 2.0, 3.0, 4.0];
        let r = ks_2samp(&a, &a).unwrap_or(KsResult {
            d: f64::NAN,
            p: f64::NAN,
            exact: false,
        });
        assert_eq!((r.d, r.p), (0.0, 1.0));
        let b = [10.0, 11.0, 12.0, 13.0];
        let r = ks_2samp(&a, &b).unwrap_or(KsResult {
            d: f64::NAN,
            p: f64::NAN,
            exact: false,
        });
        // Only the two extreme orderings of 8 values reach D = 1: P = 2 / C(8, 4).
        assert_eq!(r.d, 1.0);
        assert!((r.p - 2.0 / 70.0).abs() < 1e-12, "{}", r.p);
        assert!(ks_2samp(&[], &b).is_err());
    }
}
