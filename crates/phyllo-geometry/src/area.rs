//! 3D surface area of a patch of a point map.
//!
//! The pixel grid (optionally subsampled to every `step`-th vertex, the seed's GROWSCREEN 3D
//! uses 7) is split into two triangles per cell; a triangle counts when its three vertices
//! are in the patch and have finite points, and the patch's area is the sum of those
//! triangles' areas (mm²). Cells on the patch's boundary whose corners are not all inside do
//! not count, which under-estimates by about half a cell along the boundary; the leaf-disc
//! issue measures and corrects that bias.

use nalgebra::Vector3;
use phyllo_image::{Image, Mask};

/// Area (mm²) of the patch `mask` of a point map (mm), on the grid subsampled by `step`
/// (≥ 1), and the number of triangles summed.
pub fn surface_area_mm2(points: &Image<[f32; 3]>, mask: &Mask, step: usize) -> (f64, usize) {
    let (w, h) = points.size();
    let step = step.max(1);
    let at = |x: usize, y: usize| -> Option<Vector3<f64>> {
        if !mask.get(x, y)? {
            return None;
        }
        let p = points[(x, y)];
        p.iter()
            .all(|v| v.is_finite())
            .then(|| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
    };
    let (mut area, mut triangles) = (0.0, 0usize);
    let mut y = 0;
    while y + step < h {
        let mut x = 0;
        while x + step < w {
            let (a, b, c, d) = (
                at(x, y),
                at(x + step, y),
                at(x, y + step),
                at(x + step, y + step),
            );
            if let (Some(a), Some(b), Some(c)) = (a, b, c) {
                area += 0.5 * (b - a).cross(&(c - a)).norm();
                triangles += 1;
            }
            if let (Some(b), Some(c), Some(d)) = (b, c, d) {
                area += 0.5 * (d - b).cross(&(c - b)).norm();
                triangles += 1;
            }
            x += step;
        }
        y += step;
    }
    (area, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilted_plane_area_is_exact_inside() {
        // A plane tilted 60° about x: every pixel covers 1 mm × 2 mm of surface.
        let (w, h) = (41, 31);
        let pts = Image::from_fn(w, h, |x, y| {
            [x as f32, y as f32 * 0.5, 1000.0 + y as f32 * 0.866_025_4]
        });
        let all = Mask::new(w, h, true);
        for step in [1, 5] {
            let (a, _) = surface_area_mm2(&pts, &all, step);
            // (w − 1) × (h − 1) cells of 1 × 1 px; each px² is 1 mm × 1 mm of this surface.
            let expected = 40.0 * 30.0;
            assert!(
                (a - expected).abs() < 1e-3 * expected,
                "step {step}: {a} vs {expected}"
            );
        }
        let none = Mask::new(w, h, false);
        assert_eq!(surface_area_mm2(&pts, &none, 1), (0.0, 0));
    }
}
