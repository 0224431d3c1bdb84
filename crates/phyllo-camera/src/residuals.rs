//! What a calibration's reprojection residuals say beyond their size: whether they follow the
//! board, a smooth field over its plane, as a bent board (or corners biased by the detector)
//! leaves them. Corner noise has no such structure: a quadratic field over `n` corners
//! explains about `6 / n` of it.
//!
//! Least-squares fits of the residuals (Biskup 2009, §3: the calibration report lists the
//! residuals per view; the field fits are phyllo's own).

use nalgebra::{DMatrix, DVector};

/// A view whose residuals are at least this share a smooth field over the board, and whose
/// field has an RMS of at least [`BENT_RMS_PX`], reads as bent.
pub const BENT_SHARE: f64 = 0.5;

/// The smallest RMS of that field that is reported as a bent board (px): below it the
/// structure is the detector's sub-pixel bias (0.1 px on OpenCV's 9 × 6 sample), not a bend.
pub const BENT_RMS_PX: f64 = 0.5;

/// The smooth part of one view's residuals over its board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoardPattern {
    /// Share of the residuals' squared sum that a quadratic field over the board's plane
    /// explains (0–1; about 6/n for noise).
    pub share: f64,
    /// RMS of that field (px).
    pub rms_px: f64,
}

/// Least squares `a · x ≈ b`; the fitted values.
fn fitted(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let ata = a.transpose() * a;
    let atb = a.transpose() * b;
    let x = ata.cholesky()?.solve(&atb);
    let f = a * x;
    f.iter().all(|v| v.is_finite()).then_some(f)
}

/// The quadratic field over the board (`object`: the corners on the board's plane, mm) that
/// best fits `residuals` (x, y interleaved, px): its share and RMS. `None` below 12 corners.
pub fn board_pattern(object: &[[f64; 3]], residuals: &[f64]) -> Option<BoardPattern> {
    let n = object.len();
    if n < 12 || residuals.len() != 2 * n {
        return None;
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for o in object {
        (x0, x1, y0, y1) = (x0.min(o[0]), x1.max(o[0]), y0.min(o[1]), y1.max(o[1]));
    }
    let norm = |v: f64, lo: f64, hi: f64| (2.0 * (v - lo) / (hi - lo).max(1e-12)) - 1.0;
    let a = DMatrix::from_fn(n, 6, |i, j| {
        let (u, v) = (norm(object[i][0], x0, x1), norm(object[i][1], y0, y1));
        [1.0, u, v, u * u, u * v, v * v][j]
    });
    let total: f64 = residuals.iter().map(|r| r * r).sum();
    if total <= 0.0 {
        return Some(BoardPattern {
            share: 0.0,
            rms_px: 0.0,
        });
    }
    let mut explained = 0.0;
    for c in 0..2 {
        let b = DVector::from_fn(n, |i, _| residuals[2 * i + c]);
        explained += fitted(&a, &b)?.norm_squared();
    }
    Some(BoardPattern {
        share: (explained / total).min(1.0),
        rms_px: (explained / n as f64).sqrt(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    fn grid() -> Vec<[f64; 3]> {
        (0..9 * 6)
            .map(|i| [25.0 * f64::from(i % 9), 25.0 * f64::from(i / 9), 0.0])
            .collect()
    }

    /// A reproducible pseudo-random sequence in [−1, 1] (a linear congruential generator).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn noise_has_no_pattern_and_a_bend_has_one() {
        let g = grid();
        let r = noise(2 * g.len(), 3);
        let p = board_pattern(&g, &r).unwrap();
        assert!(p.share < 0.25, "{p:?}");
        // A sag in the middle of the board pushes the corners outwards from its centre.
        let bent: Vec<f64> = g
            .iter()
            .zip(r.chunks(2))
            .flat_map(|(o, e)| {
                let (u, v) = ((o[0] - 100.0) / 100.0, (o[1] - 62.5) / 62.5);
                [
                    3.0 * u * (u * u + v * v) + 0.3 * e[0],
                    3.0 * v * (u * u + v * v) + 0.3 * e[1],
                ]
            })
            .collect();
        let p = board_pattern(&g, &bent).unwrap();
        assert!(p.share > BENT_SHARE, "{p:?}");
        assert!(board_pattern(&g[..10], &bent[..20]).is_none());
    }
}
