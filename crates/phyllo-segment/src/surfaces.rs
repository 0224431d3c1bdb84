//! Splitting image segments where the surface behind them jumps in depth.
//!
//! A colour segment can cover two surfaces: a leaf and the soil beside it, or two overlapping
//! leaves of the same green. A plane fitted to both bridges the depth step between them and
//! reports a steep, wrong angle. Requiring every segment to be connected in the image *and*
//! continuous in disparity separates them: two 4-neighbours stay in one segment only when
//! they have the same label and their disparities differ by at most a step. This is not in
//! the seed, whose segments come from colour alone; see `docs/leaf-angles.md`.
//!
//! The step to choose: on a leaf seen at slant α (angle between its normal and the view
//! ray) the disparity changes by about `d · p · tan α / Z` per pixel, with `p` the pixel
//! footprint (mm) at depth `Z`; leaves overlap or stand above the soil by centimetres, which
//! at working distances of metres is several pixels of disparity. 1 px keeps slants up to
//! ~80° together at the seed's canopy geometry.

use phyllo_image::{GrayF32, Image};

/// Relabels `labels` (0 = none) so that every output segment is 4-connected, has one input
/// label, and has no neighbour step in `disparity` larger than `max_step_px`. Output labels
/// are 1, 2, … in the order of each segment's first pixel (row-major); pixels with label 0 or
/// a non-finite disparity get 0.
pub fn split_at_steps(labels: &Image<u32>, disparity: &GrayF32, max_step_px: f32) -> Image<u32> {
    let (w, h) = labels.size();
    let mut out = Image::new(w, h, 0u32);
    let mut next = 0u32;
    let mut stack = Vec::new();
    let valid = |x: usize, y: usize| labels[(x, y)] != 0 && disparity[(x, y)].is_finite();
    for y0 in 0..h {
        for x0 in 0..w {
            if out[(x0, y0)] != 0 || !valid(x0, y0) {
                continue;
            }
            next += 1;
            out[(x0, y0)] = next;
            stack.push((x0, y0));
            while let Some((x, y)) = stack.pop() {
                let (l, d) = (labels[(x, y)], disparity[(x, y)]);
                let mut visit = |nx: usize, ny: usize| {
                    if out[(nx, ny)] == 0
                        && labels[(nx, ny)] == l
                        && (disparity[(nx, ny)] - d).abs() <= max_step_px
                    {
                        out[(nx, ny)] = next;
                        stack.push((nx, ny));
                    }
                };
                if x > 0 {
                    visit(x - 1, y);
                }
                if x + 1 < w {
                    visit(x + 1, y);
                }
                if y > 0 {
                    visit(x, y - 1);
                }
                if y + 1 < h {
                    visit(x, y + 1);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One colour segment over a leaf (a disparity ramp of 0.3 px per column) and the soil
    /// beside it (12 px less): two segments; a second colour label stays its own segment.
    #[test]
    fn a_depth_step_splits_a_segment() {
        let labels = Image::from_fn(20, 6, |x, _| if x < 16 { 7 } else { 9 });
        let disparity = Image::from_fn(20, 6, |x, y| {
            if y == 0 && x == 3 {
                f32::NAN
            } else if x < 8 {
                100.0 + 0.3 * x as f32
            } else {
                88.0 + 0.3 * x as f32
            }
        });
        let out = split_at_steps(&labels, &disparity, 1.0);
        assert_eq!(out[(3, 0)], 0);
        let (a, b, c) = (out[(0, 0)], out[(10, 0)], out[(18, 5)]);
        assert!(a != 0 && b != 0 && c != 0 && a != b && b != c && a != c);
        for y in 0..6 {
            for x in 0..20 {
                if (x, y) == (3, 0) {
                    continue;
                }
                let want = if x < 8 {
                    a
                } else if x < 16 {
                    b
                } else {
                    c
                };
                assert_eq!(out[(x, y)], want, "at ({x}, {y})");
            }
        }
        // A wide step keeps the leaf and the soil together.
        let joined = split_at_steps(&labels, &disparity, 20.0);
        assert_eq!(joined[(0, 0)], joined[(10, 0)]);
    }
}
