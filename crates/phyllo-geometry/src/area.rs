//! 3D surface areas: the one mesh-area routine of phyllo, and the area of pixels projected
//! onto a fitted plane.
//!
//! [`surface_area_mm2`]: the pixel grid (optionally subsampled to every `step`-th vertex;
//! GROWSCREEN 3D uses 7, Biskup 2009, §5.4) is split into two triangles per cell, `(x0, y0)`–
//! `(x0 + s, y0)`–`(x0 + s, y0 + s)` and `(x0, y0)`–`(x0 + s, y0 + s)`–`(x0, y0 + s)`, and the
//! patch's area is the sum of those triangles' areas (mm²). [`Boundary`] says how the cells on
//! the patch's outline count: only triangles whose vertices are all inside (which under-
//! estimates by about half a cell along the outline), or every cell holding patch pixels with
//! the share of its pixels inside (its outer vertices then take the surface continued beyond
//! the outline; the leaf-disc pipeline's rule, whose bias its tests measure).
//!
//! [`plane_footprint_area_mm2`]: the area that a set of pixels covers on a plane, each pixel's
//! footprint the parallelogram spanned by the plane points of the rays through its corners
//! (the leaf patches' A3D, every pixel counted whether it has a disparity or not).

use nalgebra::Vector3;
use phyllo_image::{Image, Mask};

/// How the cells on a patch's outline count in [`surface_area_mm2`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boundary {
    /// A triangle counts when its three vertices are in the patch and have points.
    InsideVertices,
    /// A cell counts when it holds patch pixels and all four vertices have points, with the
    /// share of its `s × s` pixels (`[x0, x0 + s) × [y0, y0 + s)`) inside the patch.
    CoverageWeighted,
}

/// Area of one triangle (mm²).
fn triangle(p: [f64; 3], q: [f64; 3], r: [f64; 3]) -> f64 {
    let u = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
    let v = [r[0] - p[0], r[1] - p[1], r[2] - p[2]];
    let c = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
}

/// Area (mm²) of the patch `mask` of a surface whose points (mm) `point(x, y)` gives (`None`
/// where unknown), on the grid subsampled by `step` (≥ 1), with the outline counted by
/// `boundary`; and the number of triangles summed (a cell's two count as two).
pub fn surface_area_mm2(
    mask: &Mask,
    step: usize,
    boundary: Boundary,
    point: impl Fn(usize, usize) -> Option<[f64; 3]>,
) -> (f64, usize) {
    let (w, h) = mask.size();
    let s = step.max(1);
    let (mut total, mut triangles) = (0.0, 0usize);
    let mut y0 = 0;
    while y0 + s < h {
        let mut x0 = 0;
        while x0 + s < w {
            match boundary {
                Boundary::CoverageWeighted => {
                    let covered = (y0..y0 + s)
                        .flat_map(|y| (x0..x0 + s).map(move |x| (x, y)))
                        .filter(|&(x, y)| mask[(x, y)])
                        .count();
                    if covered > 0
                        && let [Some(p00), Some(p10), Some(p01), Some(p11)] = [
                            point(x0, y0),
                            point(x0 + s, y0),
                            point(x0, y0 + s),
                            point(x0 + s, y0 + s),
                        ]
                    {
                        let area = triangle(p00, p10, p11) + triangle(p00, p11, p01);
                        total += area * covered as f64 / (s * s) as f64;
                        triangles += 2;
                    }
                }
                Boundary::InsideVertices => {
                    let at = |x: usize, y: usize| if mask[(x, y)] { point(x, y) } else { None };
                    let (p00, p10, p01, p11) = (
                        at(x0, y0),
                        at(x0 + s, y0),
                        at(x0, y0 + s),
                        at(x0 + s, y0 + s),
                    );
                    if let (Some(a), Some(b), Some(c)) = (p00, p10, p11) {
                        total += triangle(a, b, c);
                        triangles += 1;
                    }
                    if let (Some(a), Some(c), Some(d)) = (p00, p11, p01) {
                        total += triangle(a, c, d);
                        triangles += 1;
                    }
                }
            }
            x0 += s;
        }
        y0 += s;
    }
    (total, triangles)
}

/// [`surface_area_mm2`] of a point map (mm, NaN where unknown).
pub fn point_map_area_mm2(
    points: &Image<[f32; 3]>,
    mask: &Mask,
    step: usize,
    boundary: Boundary,
) -> (f64, usize) {
    surface_area_mm2(mask, step, boundary, |x, y| {
        let p = points[(x, y)];
        p.iter()
            .all(|v| v.is_finite())
            .then(|| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
    })
}

/// The area (mm²) the given pixels cover on the plane `n·P = n·c` of a pinhole camera with
/// focal length `f_px` and principal point `(cx, cy)`: each pixel's footprint is the
/// parallelogram spanned by the plane points of the rays through its corners.
pub fn plane_footprint_area_mm2(
    pixels: &[(usize, usize)],
    normal: &Vector3<f64>,
    centroid: &Vector3<f64>,
    f_px: f64,
    cx: f64,
    cy: f64,
) -> f64 {
    let d = normal.dot(centroid);
    let hit = |x: f64, y: f64| {
        let r = Vector3::new((x - cx) / f_px, (y - cy) / f_px, 1.0);
        let den = normal.dot(&r);
        (den.abs() > 1e-9).then(|| r * (d / den))
    };
    let mut area = 0.0;
    for &(x, y) in pixels {
        let (xf, yf) = (x as f64, y as f64);
        if let (Some(a), Some(b), Some(c)) = (
            hit(xf - 0.5, yf - 0.5),
            hit(xf + 0.5, yf - 0.5),
            hit(xf - 0.5, yf + 0.5),
        ) {
            area += (b - a).cross(&(c - a)).norm();
        }
    }
    area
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
        for (step, boundary) in [
            (1, Boundary::InsideVertices),
            (5, Boundary::InsideVertices),
            (5, Boundary::CoverageWeighted),
        ] {
            let (a, _) = point_map_area_mm2(&pts, &all, step, boundary);
            // (w − 1) × (h − 1) cells of 1 × 1 px; each px² is 1 mm × 1 mm of this surface.
            let expected = 40.0 * 30.0;
            assert!(
                (a - expected).abs() < 1e-3 * expected,
                "step {step}: {a} vs {expected}"
            );
        }
        let none = Mask::new(w, h, false);
        for boundary in [Boundary::InsideVertices, Boundary::CoverageWeighted] {
            assert_eq!(point_map_area_mm2(&pts, &none, 1, boundary), (0.0, 0));
        }
    }
}
