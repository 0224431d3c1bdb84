//! Filters. Each function documents its border rule; [`Border`] names the common ones.
//!
//! | filter | module | cost per pixel |
//! |---|---|---|
//! | separable Gaussian, Gaussian high-pass | [`gaussian`] | O(σ) |
//! | box sums and means | [`boxsum`] | O(1) (running sums) |
//! | disc median (NaN-aware) | [`median`] | O(r log₃₂ n) |
//! | disc mean (NaN-aware) | [`mean`] | O(r) (row prefix sums) |
//! | binary and gray erosion, dilation, opening, closing | [`morphology`] | O(1) binary disc (via the distance transform), O(1) rect, O(r) gray disc |
//! | exact Euclidean distance transform | [`distance`] | O(1) (Meijster et al. 2000) |
//! | normalized convolution | [`normconv`] | O(σ) |

pub mod boxsum;
pub mod distance;
pub mod gaussian;
pub mod mean;
pub mod median;
pub mod morphology;
pub mod normconv;

/// How a filter reads pixels outside the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Border {
    /// Mirror without repeating the edge pixel: `d c b | a b c d | c b a` (OpenCV's default,
    /// `BORDER_REFLECT_101`; scipy's `mode="mirror"`).
    #[default]
    Reflect101,
    /// Repeat the edge pixel: `a a a | a b c d | d d d`.
    Replicate,
    /// Zeros outside the image.
    Zero,
    /// Mirror repeating the edge pixel: `c b a | a b c d | d c b` (OpenCV's `BORDER_REFLECT`;
    /// scipy's and scikit-image's `mode="reflect"`).
    Reflect,
}

impl Border {
    /// The in-image index that stands for index `i` of a line of `n` pixels, or `None` for a
    /// zero. `n` must be at least 1.
    pub fn map(self, i: isize, n: usize) -> Option<usize> {
        let n_i = n as isize;
        if (0..n_i).contains(&i) {
            return Some(i as usize);
        }
        match self {
            Self::Zero => None,
            Self::Replicate => Some(i.clamp(0, n_i - 1) as usize),
            Self::Reflect => {
                let j = i.rem_euclid(2 * n_i);
                Some(if j >= n_i {
                    (2 * n_i - 1 - j) as usize
                } else {
                    j as usize
                })
            }
            Self::Reflect101 => {
                if n == 1 {
                    return Some(0);
                }
                let period = 2 * (n_i - 1);
                let j = i.rem_euclid(period);
                Some(if j >= n_i {
                    (period - j) as usize
                } else {
                    j as usize
                })
            }
        }
    }
}

/// Rows handed to one rayon task. Sixteen rows of a 1280-pixel image are ~20 000 pixels:
/// enough work to amortise task scheduling, few enough to balance load over a handful of cores.
pub(crate) const ROWS_PER_TASK: usize = 16;

/// Disc half-widths: `half_widths(r)[dy + r]` is the largest `dx` with `dx² + dy² ≤ r²`.
/// The disc of radius `r` is the set of offsets `(dx, dy)` with `dx² + dy² ≤ r²`.
pub fn disc_half_widths(radius: usize) -> Vec<usize> {
    let r = radius as i64;
    (-r..=r)
        .map(|dy| {
            let rem = r * r - dy * dy;
            let mut w = (rem as f64).sqrt() as i64;
            while w * w > rem {
                w -= 1;
            }
            while (w + 1) * (w + 1) <= rem {
                w += 1;
            }
            w as usize
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn border_rules() {
        let r = |i| Border::Reflect101.map(i, 4);
        assert_eq!(
            [r(-3), r(-2), r(-1), r(0), r(3), r(4), r(5), r(6)],
            [
                Some(3),
                Some(2),
                Some(1),
                Some(0),
                Some(3),
                Some(2),
                Some(1),
                Some(0)
            ]
        );
        assert_eq!(Border::Reflect101.map(-7, 1), Some(0));
        assert_eq!(Border::Replicate.map(-2, 4), Some(0));
        assert_eq!(Border::Replicate.map(9, 4), Some(3));
        assert_eq!(Border::Zero.map(4, 4), None);
        let f = |i| Border::Reflect.map(i, 4);
        assert_eq!(
            [f(-3), f(-1), f(4), f(6), f(8)],
            [Some(2), Some(0), Some(3), Some(1), Some(0)]
        );
    }

    #[test]
    fn disc_shape() {
        assert_eq!(disc_half_widths(0), vec![0]);
        assert_eq!(disc_half_widths(1), vec![0, 1, 0]);
        assert_eq!(disc_half_widths(2), vec![0, 1, 2, 1, 0]);
        let w = disc_half_widths(25);
        assert_eq!(w.len(), 51);
        assert_eq!(w[25], 25);
        assert_eq!(w[0], 0);
        // 5² + 24² = 601 > 625? no: 601 ≤ 625, 7² + 24² = 625.
        assert_eq!(w[1], 7);
    }
}
