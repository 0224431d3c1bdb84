//! Planes through leaf patches: seeded RANSAC, refinement by principal components, and the
//! leaf angles against a reference frame (the seed's §5.1).
//!
//! RANSAC (Fischler & Bolles 1981) draws 3-point samples; a sample's inliers are the points
//! whose distance to its plane lies within one standard deviation of all points' distances
//! (the seed's rule) or within a fixed threshold (mm). The sample with the most inliers wins,
//! and its inliers are refitted by the eigenvector of the smallest eigenvalue of their
//! covariance (total least squares); the rule is then applied again to the refitted plane
//! until the inliers no longer change (at most 10 rounds), which removes the tilt that a few
//! gross outliers inside the first 1-SD band would give. The model error is the variance of the inliers'
//! distances to the refined plane (mm²).
//!
//! Angles (DESIGN.md §3): zenith φ between the patch normal and the reference plane's upward
//! normal, folded into [0°, 90°]; azimuth ψ the compass bearing of the normal's projection
//! onto the reference plane, clockwise from north, [0°, 360°).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use phyllo_image::rng::SplitMix64;

/// How RANSAC decides inliers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InlierRule {
    /// Within one standard deviation of all points' distances to the sample plane (the seed).
    OneSd,
    /// Within this distance of the sample plane (mm).
    ThresholdMm(f64),
}

/// RANSAC settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    /// Number of 3-point samples.
    pub iterations: usize,
    /// Inlier rule.
    pub rule: InlierRule,
    /// Seed of the sample draws.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        Self {
            iterations: 200,
            rule: InlierRule::OneSd,
            seed: 1,
        }
    }
}

/// A fitted plane `n · p = d` (unit normal `n`, mm).
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneFit {
    /// Unit normal (in the points' frame), oriented towards the origin (the camera) when the
    /// points are camera coordinates.
    pub normal: Vector3<f64>,
    /// Centroid of the inliers (mm).
    pub centroid_mm: Vector3<f64>,
    /// Variance of the inliers' distances to the plane (mm²): the seed's model error.
    pub variance_mm2: f64,
    /// Share of the points that are inliers.
    pub inlier_share: f64,
    /// Which points are inliers.
    pub inliers: Vec<bool>,
}

/// Total least-squares plane of points: centroid and the eigenvector of the smallest
/// eigenvalue of the covariance.
pub fn pca_plane(points: &[Vector3<f64>]) -> Option<(Vector3<f64>, Vector3<f64>)> {
    if points.len() < 3 {
        return None;
    }
    let c = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - c;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let n = eig.eigenvectors.column(k).into_owned();
    (n.norm() > 0.0 && n.iter().all(|v| v.is_finite())).then(|| (n.normalize(), c))
}

/// Fits a plane to points (mm) by seeded RANSAC and PCA refinement; `None` for fewer than 3
/// points or a degenerate (collinear) set.
pub fn fit_plane(points: &[Vector3<f64>], p: &RansacParams) -> Option<PlaneFit> {
    let n = points.len();
    if n < 3 {
        return None;
    }
    let mut rng = SplitMix64(p.seed);
    let mut best: Option<(usize, Vec<bool>)> = None;
    let mut dist = vec![0.0f64; n];
    for _ in 0..p.iterations.max(1) {
        let (i, j, k) = (rng.below(n), rng.below(n), rng.below(n));
        if i == j || j == k || i == k {
            continue;
        }
        let normal = (points[j] - points[i]).cross(&(points[k] - points[i]));
        if normal.norm() < 1e-12 {
            continue;
        }
        let normal = normal.normalize();
        let d0 = normal.dot(&points[i]);
        for (d, q) in dist.iter_mut().zip(points) {
            *d = normal.dot(q) - d0;
        }
        let limit = match p.rule {
            InlierRule::ThresholdMm(t) => t,
            InlierRule::OneSd => {
                let mean = dist.iter().sum::<f64>() / n as f64;
                (dist.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n as f64).sqrt()
            }
        };
        let inl: Vec<bool> = dist.iter().map(|d| d.abs() <= limit).collect();
        let count = inl.iter().filter(|b| **b).count();
        if best.as_ref().is_none_or(|b| count > b.0) {
            best = Some((count, inl));
        }
    }
    let (_, mut inliers) = best?;
    // Refinement: PCA of the inliers, then the rule applied again to the refined plane, until
    // the inlier set no longer changes (at most 10 rounds).
    let mut fit = None;
    for _ in 0..10 {
        let chosen: Vec<Vector3<f64>> = points
            .iter()
            .zip(&inliers)
            .filter(|(_, b)| **b)
            .map(|(q, _)| *q)
            .collect();
        let Some((normal, centroid)) = pca_plane(&chosen) else {
            break;
        };
        fit = Some((normal, centroid));
        let d0 = normal.dot(&centroid);
        for (d, q) in dist.iter_mut().zip(points) {
            *d = normal.dot(q) - d0;
        }
        let limit = match p.rule {
            InlierRule::ThresholdMm(t) => t,
            InlierRule::OneSd => {
                let mean = dist.iter().sum::<f64>() / n as f64;
                (dist.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n as f64).sqrt()
            }
        };
        let next: Vec<bool> = dist.iter().map(|d| d.abs() <= limit).collect();
        if next == inliers || next.iter().filter(|b| **b).count() < 3 {
            break;
        }
        inliers = next;
    }
    let (mut normal, centroid) = match fit {
        Some(f) => f,
        None => {
            inliers = vec![true; n];
            pca_plane(points)?
        }
    };
    // Towards the origin (the camera looks along +z at the patch).
    if normal.dot(&centroid) > 0.0 {
        normal = -normal;
    }
    let d0 = normal.dot(&centroid);
    let ds: Vec<f64> = points
        .iter()
        .zip(&inliers)
        .filter(|(_, b)| **b)
        .map(|(q, _)| normal.dot(q) - d0)
        .collect();
    let mean = ds.iter().sum::<f64>() / ds.len() as f64;
    let variance_mm2 = ds.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / ds.len() as f64;
    Some(PlaneFit {
        normal,
        centroid_mm: centroid,
        variance_mm2,
        inlier_share: ds.len() as f64 / n as f64,
        inliers,
    })
}

/// A reference frame for leaf angles: the upward normal of the reference plane and north,
/// both in the points' frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceFrame {
    /// Unit upward normal.
    pub up: Vector3<f64>,
    /// Unit north direction, in the reference plane (orthogonal to `up`).
    pub north: Vector3<f64>,
}

impl ReferenceFrame {
    /// A frame from an upward normal and a north direction (projected into the plane).
    /// `None` if north is parallel to up or a vector is zero.
    pub fn new(up: Vector3<f64>, north: Vector3<f64>) -> Option<Self> {
        let up = up.try_normalize(1e-12)?;
        let north = (north - up * up.dot(&north)).try_normalize(1e-9)?;
        Some(Self { up, north })
    }

    /// East = north × up (so that azimuth runs clockwise seen from above).
    pub fn east(&self) -> Vector3<f64> {
        self.north.cross(&self.up)
    }

    /// Zenith angle of a normal (degrees, [0°, 90°]): 0 for a horizontal leaf.
    pub fn zenith_deg(&self, normal: &Vector3<f64>) -> f64 {
        let c = (normal.dot(&self.up) / normal.norm()).abs().min(1.0);
        c.acos().to_degrees()
    }

    /// A normal in (east, north, up) components, unit length and turned to the upper side.
    pub fn to_enu(&self, normal: &Vector3<f64>) -> [f64; 3] {
        let n = normal / normal.norm();
        let n = if n.dot(&self.up) < 0.0 { -n } else { n };
        [n.dot(&self.east()), n.dot(&self.north), n.dot(&self.up)]
    }

    /// Azimuth of a normal (degrees, [0°, 360°), clockwise from north), with the normal
    /// taken on the upper side; `None` for a horizontal leaf (no direction).
    pub fn azimuth_deg(&self, normal: &Vector3<f64>) -> Option<f64> {
        let n = if normal.dot(&self.up) < 0.0 {
            -normal
        } else {
            *normal
        };
        let (x, y) = (n.dot(&self.east()), n.dot(&self.north));
        if x.hypot(y) < 1e-9 * n.norm() {
            return None;
        }
        Some(x.atan2(y).to_degrees().rem_euclid(360.0))
    }
}

/// Dihedral angle between two planes (degrees, [0°, 90°]).
pub fn dihedral_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a.dot(b) / (a.norm() * b.norm()))
        .abs()
        .min(1.0)
        .acos()
        .to_degrees()
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    fn noisy_plane(
        normal: Vector3<f64>,
        n: usize,
        noise: f64,
        outliers: usize,
        seed: u64,
    ) -> Vec<Vector3<f64>> {
        let mut r = SplitMix64(seed);
        let mut u = || (r.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let nrm = normal.normalize();
        let a = nrm
            .cross(&Vector3::x())
            .try_normalize(1e-6)
            .unwrap_or_else(|| nrm.cross(&Vector3::y()).normalize());
        let b = nrm.cross(&a);
        let c = Vector3::new(10.0, -20.0, 600.0);
        let mut pts: Vec<Vector3<f64>> = (0..n)
            .map(|_| c + a * (60.0 * u()) + b * (40.0 * u()) + nrm * (noise * 3.4641 * u()))
            .collect();
        for _ in 0..outliers {
            pts.push(c + Vector3::new(80.0 * u(), 80.0 * u(), 80.0 * u()));
        }
        pts
    }

    #[test]
    fn ransac_recovers_the_plane_through_outliers() {
        for (k, n) in [
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(0.3, -0.5, -0.8),
            Vector3::new(-0.9, 0.1, -0.3),
        ]
        .iter()
        .enumerate()
        {
            // The seed's ±1 SD rule with a few gross outliers (5 %), a fixed threshold with many
            // (23 %): the SD of all distances grows with the outliers, so with many of them the
            // 1-SD band admits some and tilts the PCA refit.
            for (rule, outliers, tol_deg) in [
                (InlierRule::OneSd, 25, 0.5),
                (InlierRule::ThresholdMm(0.5), 150, 0.5),
            ] {
                let pts = noisy_plane(*n, 500, 0.2, outliers, k as u64 + 3);
                let f = fit_plane(
                    &pts,
                    &RansacParams {
                        rule,
                        ..RansacParams::default()
                    },
                )
                .unwrap();
                let angle = dihedral_deg(&f.normal, n);
                assert!(angle < tol_deg, "{rule:?}: normal off by {angle}°");
                // Noise SD 0.2 mm (variance 0.04 mm²); well inside the seed's 1 mm² filter.
                assert!(f.variance_mm2 < 0.2, "variance {}", f.variance_mm2);
                // Towards the camera.
                assert!(f.normal.dot(&f.centroid_mm) < 0.0);
            }
        }
        // Same seed, same result.
        let pts = noisy_plane(Vector3::new(0.2, 0.1, -1.0), 300, 0.3, 100, 9);
        assert_eq!(
            fit_plane(&pts, &RansacParams::default()),
            fit_plane(&pts, &RansacParams::default())
        );
        assert!(fit_plane(&pts[..2], &RansacParams::default()).is_none());
    }

    #[test]
    fn zenith_and_azimuth_follow_the_conventions() {
        // World-like frame: up = +z, north = +y, east = +x.
        let f = ReferenceFrame::new(Vector3::z(), Vector3::y()).unwrap();
        assert!((f.east() - Vector3::x()).norm() < 1e-12);
        assert!(f.zenith_deg(&Vector3::z()).abs() < 1e-9);
        assert!((f.zenith_deg(&-Vector3::z())).abs() < 1e-9); // folded
        let tilt = |zen: f64, az: f64| {
            let (z, a) = (zen.to_radians(), az.to_radians());
            Vector3::new(z.sin() * a.sin(), z.sin() * a.cos(), z.cos())
        };
        for (zen, az) in [(30.0, 0.0), (45.0, 90.0), (60.0, 200.0), (80.0, 315.0)] {
            let nrm = tilt(zen, az);
            assert!((f.zenith_deg(&nrm) - zen).abs() < 1e-9);
            assert!((f.azimuth_deg(&nrm).unwrap() - az).abs() < 1e-9);
            // The lower side of the leaf gives the same angles.
            assert!((f.azimuth_deg(&-nrm).unwrap() - az).abs() < 1e-9);
        }
        assert!(f.azimuth_deg(&Vector3::z()).is_none());
        assert!(ReferenceFrame::new(Vector3::z(), Vector3::z()).is_none());
        assert!((dihedral_deg(&tilt(20.0, 0.0), &tilt(50.0, 0.0)) - 30.0).abs() < 1e-9);
    }
}
