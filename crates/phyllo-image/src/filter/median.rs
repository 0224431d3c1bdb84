//! Median over a disc, for any radius, with NaN as "unknown".
//!
//! The seed smooths disparity maps with a disc median of radius 25 px (§5.4, Appendix S1); a
//! naive median costs O(r²) per pixel. This one replaces every value by its rank among the
//! image's values (so the result is exact for floats), keeps the ranks inside the disc in a
//! 32-ary counting tree, and slides the disc along each row: per step it removes the left arc
//! and adds the right arc (2·(2r + 1) updates of ⌈log₃₂ n⌉ counters) and finds the median by
//! descending the tree (≤ 32 counters per level). Cost per pixel: O(r log₃₂ n).
//!
//! Border rule: the disc is clipped to the image. NaN pixels are ignored. The median of an even
//! number of values is the mean of the two middle ones; a disc without any value gives NaN.

use rayon::prelude::*;

use super::{ROWS_PER_TASK, disc_half_widths};
use crate::image::GrayF32;

const NO_RANK: u32 = u32::MAX;
const FANOUT_BITS: u32 = 5;
const FANOUT: usize = 1 << FANOUT_BITS;

/// Counts of ranks in `0..n`, with per-block totals at coarser levels for fast selection.
struct RankCounts {
    /// `levels[0][rank]`, `levels[1][rank >> 5]`, …; the last level has at most 32 entries.
    levels: Vec<Vec<u32>>,
    total: u32,
}

impl RankCounts {
    fn new(n: usize) -> Self {
        let mut levels = vec![vec![0u32; n.max(1)]];
        while levels.last().map_or(0, Vec::len) > FANOUT {
            let len = levels.last().map_or(0, Vec::len).div_ceil(FANOUT);
            levels.push(vec![0u32; len]);
        }
        Self { levels, total: 0 }
    }

    #[inline]
    fn add(&mut self, rank: u32) {
        if rank == NO_RANK {
            return;
        }
        let mut r = rank as usize;
        for level in &mut self.levels {
            level[r] += 1;
            r >>= FANOUT_BITS;
        }
        self.total += 1;
    }

    #[inline]
    fn remove(&mut self, rank: u32) {
        if rank == NO_RANK {
            return;
        }
        let mut r = rank as usize;
        for level in &mut self.levels {
            level[r] -= 1;
            r >>= FANOUT_BITS;
        }
        self.total -= 1;
    }

    /// The rank of the `k`-th smallest element (0-based); `k < total`.
    #[inline]
    fn select(&self, mut k: u32) -> u32 {
        let top = self.levels.len() - 1;
        let mut idx = 0usize;
        for (l, level) in self.levels.iter().enumerate().rev() {
            let (start, end) = if l == top {
                (0, level.len())
            } else {
                (idx * FANOUT, (idx * FANOUT + FANOUT).min(level.len()))
            };
            let mut i = start;
            while i < end && k >= level[i] {
                k -= level[i];
                i += 1;
            }
            idx = i;
        }
        idx as u32
    }
}

/// Median over the disc of `radius_px` (offsets with dx² + dy² ≤ r²) around each pixel.
pub fn median_disc(image: &GrayF32, radius_px: usize) -> GrayF32 {
    let (w, h) = image.size();
    if w == 0 || h == 0 {
        return image.clone();
    }
    // Rank transform: equal values share a rank, NaN has none.
    let mut order: Vec<u32> = (0..image.len() as u32)
        .filter(|&i| !image.as_slice()[i as usize].is_nan())
        .collect();
    order.par_sort_unstable_by(|&a, &b| {
        image.as_slice()[a as usize].total_cmp(&image.as_slice()[b as usize])
    });
    let mut ranks = vec![NO_RANK; image.len()];
    let mut values: Vec<f32> = Vec::new();
    for &i in &order {
        let v = image.as_slice()[i as usize];
        if values.last() != Some(&v) {
            values.push(v);
        }
        ranks[i as usize] = (values.len() - 1) as u32;
    }
    drop(order);
    let r = radius_px as isize;
    let half = disc_half_widths(radius_px);
    let mut out = GrayF32::new(w, h, f32::NAN);
    out.as_mut_slice()
        .par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        // One counting tree per worker thread, reused: each row leaves it empty.
        .for_each_init(
            || RankCounts::new(values.len()),
            |counts, (band, out)| {
                for (i, out_row) in out.chunks_exact_mut(w).enumerate() {
                    let y = (band * ROWS_PER_TASK + i) as isize;
                    // Rows of the disc that lie in the image, with their half-widths.
                    let rows: Vec<(usize, isize)> = (-r..=r)
                        .filter(|dy| (0..h as isize).contains(&(y + dy)))
                        .map(|dy| (((y + dy) as usize) * w, half[(dy + r) as usize] as isize))
                        .collect();
                    for &(base, hw) in &rows {
                        for x in 0..=hw.min(w as isize - 1) {
                            counts.add(ranks[base + x as usize]);
                        }
                    }
                    for x in 0..w as isize {
                        if x > 0 {
                            for &(base, hw) in &rows {
                                let gone = x - 1 - hw;
                                if gone >= 0 {
                                    counts.remove(ranks[base + gone as usize]);
                                }
                                let new = x + hw;
                                if new < w as isize {
                                    counts.add(ranks[base + new as usize]);
                                }
                            }
                        }
                        let n = counts.total;
                        out_row[x as usize] = if n == 0 {
                            f32::NAN
                        } else if n % 2 == 1 {
                            values[counts.select(n / 2) as usize]
                        } else {
                            let lo = f64::from(values[counts.select(n / 2 - 1) as usize]);
                            let hi = f64::from(values[counts.select(n / 2) as usize]);
                            ((lo + hi) / 2.0) as f32
                        };
                    }
                    // Empty the counts for the next row: remove what the last window holds.
                    let last = w as isize - 1;
                    for &(base, hw) in &rows {
                        for x in (last - hw).max(0)..=last {
                            counts.remove(ranks[base + x as usize]);
                        }
                    }
                    debug_assert_eq!(counts.total, 0);
                }
            },
        );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{assert_close, disc_values, random_f32_with_nan};
    use proptest::prelude::*;

    fn naive(image: &GrayF32, radius: usize) -> GrayF32 {
        let (w, h) = image.size();
        GrayF32::from_fn(w, h, |x, y| {
            let mut v = disc_values(image, x, y, radius);
            v.sort_by(f32::total_cmp);
            match v.len() {
                0 => f32::NAN,
                n if n % 2 == 1 => v[n / 2],
                n => ((f64::from(v[n / 2 - 1]) + f64::from(v[n / 2])) / 2.0) as f32,
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn matches_naive(w in 1usize..45, h in 1usize..45, r in 0usize..12, seed in 0u64.., nan in 0.0f32..0.6) {
            let img = random_f32_with_nan(w, h, seed, nan);
            assert_close(&median_disc(&img, r), &naive(&img, r), 0.0);
        }

        #[test]
        fn matches_naive_with_ties(w in 1usize..30, h in 1usize..30, r in 0usize..8, seed in 0u64..) {
            // Few distinct values: many ties, as in integer disparity maps.
            let img = random_f32_with_nan(w, h, seed, 0.1).map(|v| (v * 4.0).floor());
            assert_close(&median_disc(&img, r), &naive(&img, r), 0.0);
        }
    }

    #[test]
    fn large_radius_on_many_distinct_values() {
        // More than 32³ distinct values exercise four tree levels.
        let img = random_f32_with_nan(220, 170, 7, 0.05);
        assert_close(&median_disc(&img, 25), &naive(&img, 25), 0.0);
    }

    #[test]
    fn removes_impulse_noise() {
        let mut img = GrayF32::new(30, 30, 2.0);
        img[(10, 10)] = 1000.0;
        img[(11, 10)] = f32::NAN;
        let m = median_disc(&img, 2);
        assert!(m.as_slice().iter().all(|&v| v == 2.0));
    }
}
