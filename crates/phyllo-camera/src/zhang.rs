//! Zhang's closed-form calibration start (Zhang 2000, "A flexible new technique for camera
//! calibration", IEEE TPAMI 22(11)): plane-to-image homographies by the normalised DLT
//! (Hartley 1997), intrinsics from the image of the absolute conic, and each view's pose.
//!
//! These are the initial values that a Levenberg–Marquardt refinement over intrinsics,
//! distortion and poses then improves; distortion is not modelled here.

use nalgebra::{DMatrix, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::model::Intrinsics;

/// Similarity that moves points to their centroid and scales their mean distance to √2.
fn normaliser(points: &[[f64; 2]]) -> Matrix3<f64> {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let mean_dist = points
        .iter()
        .map(|p| (p[0] - mx).hypot(p[1] - my))
        .sum::<f64>()
        / n;
    let s = if mean_dist > 0.0 {
        std::f64::consts::SQRT_2 / mean_dist
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

fn apply(m: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let v = m * Vector3::new(p[0], p[1], 1.0);
    [v.x / v.z, v.y / v.z]
}

/// The homography H (image ∼ H · plane) from at least 4 correspondences of plane points
/// (mm, z = 0) and image points (px), by the normalised DLT. `None` if degenerate.
pub fn homography(plane: &[[f64; 2]], image: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    if plane.len() != image.len() || plane.len() < 4 {
        return None;
    }
    let (tp, ti) = (normaliser(plane), normaliser(image));
    let mut a = DMatrix::<f64>::zeros(2 * plane.len(), 9);
    for (k, (p, q)) in plane.iter().zip(image).enumerate() {
        let [x, y] = apply(&tp, *p);
        let [u, v] = apply(&ti, *q);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for j in 0..9 {
            a[(2 * k, j)] = r0[j];
            a[(2 * k + 1, j)] = r1[j];
        }
    }
    let h = smallest_right_singular_vector(a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = ti.try_inverse()? * hn * tp;
    let scale = hm[(2, 2)];
    (scale.abs() > f64::EPSILON).then(|| hm / scale)
}

/// The unit vector x minimising |A x| (last right singular vector).
fn smallest_right_singular_vector(a: DMatrix<f64>) -> Option<Vec<f64>> {
    let cols = a.ncols();
    // Through AᵀA (cols × cols) so the SVD is small whatever the number of rows.
    let ata = a.transpose() * &a;
    let svd = ata.svd(false, true);
    let v_t = svd.v_t?;
    let (i, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    Some((0..cols).map(|j| v_t[(i, j)]).collect())
}

fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// Intrinsics from the homographies of at least 3 views of a plane in different poses
/// (Zhang 2000, §3.1 and Appendix B). `None` for degenerate sets (e.g. all views parallel).
pub fn intrinsics_from_homographies(hs: &[Matrix3<f64>]) -> Option<Intrinsics> {
    if hs.len() < 3 {
        return None;
    }
    let mut v = DMatrix::<f64>::zeros(2 * hs.len(), 6);
    for (k, h) in hs.iter().enumerate() {
        let a = v_ij(h, 0, 1);
        let b11 = v_ij(h, 0, 0);
        let b22 = v_ij(h, 1, 1);
        for j in 0..6 {
            v[(2 * k, j)] = a[j];
            v[(2 * k + 1, j)] = b11[j] - b22[j];
        }
    }
    let b = smallest_right_singular_vector(v)?;
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    let k = Intrinsics {
        fx_px: alpha,
        fy_px: beta,
        cx_px: u0,
        cy_px: v0,
        skew_px: gamma,
    };
    [alpha, beta, u0, v0, gamma]
        .iter()
        .all(|x| x.is_finite())
        .then_some(k)
}

/// The pose `camera_from_plane` of one view from its homography and the intrinsics; the
/// rotation is the nearest one (SVD) to Zhang's estimate.
pub fn pose_from_homography(h: &Matrix3<f64>, k: &Intrinsics) -> Option<Isometry3<f64>> {
    let km = Matrix3::new(
        k.fx_px, k.skew_px, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0,
    );
    let kinv = km.try_inverse()?;
    let (h1, h2, h3) = (
        h.column(0).into_owned(),
        h.column(1).into_owned(),
        h.column(2).into_owned(),
    );
    let mut l = 1.0 / (kinv * h1).norm();
    // The plane is in front of the camera: t_z > 0.
    if (kinv * h3).z * l < 0.0 {
        l = -l;
    }
    let r1 = kinv * h1 * l;
    let r2 = kinv * h2 * l;
    let r3 = r1.cross(&r2);
    let t = kinv * h3 * l;
    let q = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = q.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        r = -r;
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Some(Isometry3::from_parts(Translation3::new(t.x, t.y, t.z), rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Camera, Distortion};
    use nalgebra::Point3;

    fn board() -> Vec<[f64; 2]> {
        (0..6)
            .flat_map(|j| (0..9).map(move |i| [f64::from(i) * 25.0, f64::from(j) * 25.0]))
            .collect()
    }

    fn views(cam: &Camera, noise_px: f64) -> (Vec<Matrix3<f64>>, Vec<Isometry3<f64>>) {
        let mut state = 12345u64;
        let mut gauss = || {
            // Deterministic pseudo-noise: sum of 12 uniforms − 6 ≈ N(0, 1).
            let mut s = 0.0;
            for _ in 0..12 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                s += (state >> 11) as f64 / (1u64 << 53) as f64;
            }
            s - 6.0
        };
        let mut hs = Vec::new();
        let mut poses = Vec::new();
        for k in 0..12 {
            let a = f64::from(k);
            let rot = UnitQuaternion::from_euler_angles(
                0.5 * (a * 0.7).sin(),
                0.45 * (a * 1.3).cos(),
                0.3 * (a * 0.4).sin(),
            );
            let pose = Isometry3::from_parts(
                Translation3::new(-100.0 + 5.0 * a, -60.0 + 3.0 * a, 600.0 + 20.0 * a),
                rot,
            );
            let plane = board();
            let image: Vec<[f64; 2]> = plane
                .iter()
                .map(|p| {
                    let (u, v) = cam
                        .project(&(pose * Point3::new(p[0], p[1], 0.0)).coords)
                        .expect("in front");
                    [u + noise_px * gauss(), v + noise_px * gauss()]
                })
                .collect();
            hs.push(homography(&plane, &image).expect("homography"));
            poses.push(pose);
        }
        (hs, poses)
    }

    #[test]
    fn recovers_intrinsics_and_poses_from_exact_projections() {
        let cam = Camera::new(
            640,
            480,
            Intrinsics::new(536.0, 533.0, 321.5, 236.0),
            Distortion::NONE,
        )
        .expect("camera");
        let (hs, poses) = views(&cam, 0.0);
        let k = intrinsics_from_homographies(&hs).expect("intrinsics");
        assert!(
            (k.fx_px - 536.0).abs() < 1e-6 && (k.fy_px - 533.0).abs() < 1e-6,
            "{k:?}"
        );
        assert!(
            (k.cx_px - 321.5).abs() < 1e-6
                && (k.cy_px - 236.0).abs() < 1e-6
                && k.skew_px.abs() < 1e-6,
            "{k:?}"
        );
        for (h, truth) in hs.iter().zip(&poses) {
            let p = pose_from_homography(h, &k).expect("pose");
            assert!((p.translation.vector - truth.translation.vector).norm() < 1e-5);
            assert!(p.rotation.angle_to(&truth.rotation) < 1e-8);
        }
    }

    #[test]
    fn closed_form_is_close_with_noise_and_refuses_degenerate_sets() {
        let cam = Camera::new(
            640,
            480,
            Intrinsics::new(536.0, 536.0, 321.5, 236.0),
            Distortion::NONE,
        )
        .expect("camera");
        let (hs, _) = views(&cam, 0.1);
        let k = intrinsics_from_homographies(&hs).expect("intrinsics");
        assert!(
            (k.fx_px / 536.0 - 1.0).abs() < 0.01 && (k.cx_px - 321.5).abs() < 3.0,
            "{k:?}"
        );
        assert!(intrinsics_from_homographies(&hs[..2]).is_none());
        assert!(homography(&board()[..3], &board()[..3]).is_none());
    }
}
