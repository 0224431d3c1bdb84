//! Levenberg–Marquardt for block-structured least squares: a few parameters shared by every
//! residual block (intrinsics, a rig's extrinsics) and a few local to each block (one
//! view's pose). Jacobians by central differences per block, so a problem of V views costs
//! O(V) residual evaluations per iteration, and the normal equations are assembled densely
//! (their size, shared + 6·V, stays in the hundreds for calibration).
//!
//! Marquardt's damping `JᵀJ + λ·diag(JᵀJ)` (Marquardt 1963); the covariance of the
//! parameters at the optimum is `σ²·(JᵀJ)⁻¹` with `σ² = Σr² / (m − n)` (the usual
//! Gauss–Newton estimate, as OpenCV's `calibrateCamera` reports it).

use nalgebra::{DMatrix, DVector};

/// A least-squares problem of residual blocks.
pub(crate) trait Problem {
    /// Number of shared parameters (leading the parameter vector).
    fn n_shared(&self) -> usize;
    /// Number of blocks.
    fn n_blocks(&self) -> usize;
    /// Number of local parameters of every block (following the shared ones, block by block).
    fn n_local(&self) -> usize;
    /// Number of residuals of block `b`.
    fn n_residuals(&self, b: usize) -> usize;
    /// Residuals of block `b`; `false` where they cannot be evaluated (a point behind the
    /// camera), which the solver treats as an infinite cost.
    fn residuals(&self, b: usize, shared: &[f64], local: &[f64], out: &mut [f64]) -> bool;
}

/// The result of [`solve`].
pub(crate) struct Solution {
    /// Parameters at the optimum.
    pub params: Vec<f64>,
    /// Residuals of every block at the optimum.
    pub residuals: Vec<Vec<f64>>,
    /// Iterations taken.
    pub iterations: usize,
    /// Covariance of every parameter (fixed ones 0), `σ²·(JᵀJ)⁻¹`; `None` if singular.
    pub covariance: Option<DMatrix<f64>>,
}

fn cost_of(problem: &impl Problem, params: &[f64], out: &mut [Vec<f64>]) -> f64 {
    let (ns, nl) = (problem.n_shared(), problem.n_local());
    let mut cost = 0.0;
    for (b, r) in out.iter_mut().enumerate() {
        let local = &params[ns + b * nl..ns + (b + 1) * nl];
        if !problem.residuals(b, &params[..ns], local, r) {
            return f64::INFINITY;
        }
        cost += r.iter().map(|v| v * v).sum::<f64>();
    }
    if cost.is_finite() {
        cost
    } else {
        f64::INFINITY
    }
}

fn step_size(p: f64) -> f64 {
    1e-6 * p.abs().max(1.0)
}

/// Normal equations `JᵀJ` and `Jᵀr` at `params`.
fn normal_equations(
    problem: &impl Problem,
    params: &[f64],
    residuals: &[Vec<f64>],
    free: &[bool],
) -> (DMatrix<f64>, DVector<f64>) {
    let (ns, nl, nb) = (problem.n_shared(), problem.n_local(), problem.n_blocks());
    let n = ns + nl * nb;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut g = DVector::<f64>::zeros(n);
    let mut shared = params[..ns].to_vec();
    for (b, r) in residuals.iter().enumerate().take(nb) {
        let m = problem.n_residuals(b);
        let off = ns + b * nl;
        let mut local = params[off..off + nl].to_vec();
        // Columns: the shared parameters, then this block's local ones.
        let cols: Vec<usize> = (0..ns).chain(off..off + nl).collect();
        let mut jac = vec![vec![0.0; m]; cols.len()];
        let (mut plus, mut minus) = (vec![0.0; m], vec![0.0; m]);
        for (c, &k) in cols.iter().enumerate() {
            if !free[k] {
                continue;
            }
            let h = step_size(params[k]);
            let set = |shared: &mut Vec<f64>, local: &mut Vec<f64>, v: f64| {
                if k < ns {
                    shared[k] = v;
                } else {
                    local[k - off] = v;
                }
            };
            set(&mut shared, &mut local, params[k] + h);
            let ok_p = problem.residuals(b, &shared, &local, &mut plus);
            set(&mut shared, &mut local, params[k] - h);
            let ok_m = problem.residuals(b, &shared, &local, &mut minus);
            set(&mut shared, &mut local, params[k]);
            if ok_p && ok_m {
                for i in 0..m {
                    jac[c][i] = (plus[i] - minus[i]) / (2.0 * h);
                }
            }
        }
        for (c1, &k1) in cols.iter().enumerate() {
            g[k1] += jac[c1].iter().zip(r).map(|(j, r)| j * r).sum::<f64>();
            for (c2, &k2) in cols.iter().enumerate().skip(c1) {
                let v: f64 = jac[c1].iter().zip(&jac[c2]).map(|(x, y)| x * y).sum();
                a[(k1, k2)] += v;
                if k1 != k2 {
                    a[(k2, k1)] += v;
                }
            }
        }
    }
    for k in 0..n {
        if !free[k] {
            a.row_mut(k).fill(0.0);
            a.column_mut(k).fill(0.0);
            a[(k, k)] = 1.0;
            g[k] = 0.0;
        }
    }
    (a, g)
}

/// Minimises Σ r² from `params` over the parameters marked `free`.
pub(crate) fn solve(
    problem: &impl Problem,
    mut params: Vec<f64>,
    free: &[bool],
    max_iterations: usize,
) -> Solution {
    let nb = problem.n_blocks();
    let mut residuals: Vec<Vec<f64>> = (0..nb).map(|b| vec![0.0; problem.n_residuals(b)]).collect();
    let mut cost = cost_of(problem, &params, &mut residuals);
    let mut trial_res = residuals.clone();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < max_iterations && cost.is_finite() {
        iterations += 1;
        let (a, g) = normal_equations(problem, &params, &residuals, free);
        let mut improved = false;
        let mut converged = false;
        while lambda < 1e12 {
            let mut damped = a.clone();
            for k in 0..damped.nrows() {
                damped[(k, k)] += lambda * a[(k, k)].max(1e-12);
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = chol.solve(&(-&g));
            let trial: Vec<f64> = params
                .iter()
                .zip(delta.iter())
                .map(|(p, d)| p + d)
                .collect();
            let trial_cost = cost_of(problem, &trial, &mut trial_res);
            if trial_cost < cost {
                let rel = (cost - trial_cost) / cost.max(1e-300);
                let step_small = delta
                    .iter()
                    .zip(&params)
                    .all(|(d, p)| d.abs() <= 1e-10 * p.abs().max(1.0));
                params = trial;
                std::mem::swap(&mut residuals, &mut trial_res);
                cost = trial_cost;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                converged = rel < 1e-12 || step_small;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || converged {
            break;
        }
    }
    let covariance = if cost.is_finite() {
        let (a, _) = normal_equations(problem, &params, &residuals, free);
        let m: usize = residuals.iter().map(Vec::len).sum();
        let n_free = free.iter().filter(|f| **f).count();
        let sigma2 = if m > n_free {
            cost / (m - n_free) as f64
        } else {
            f64::NAN
        };
        a.cholesky().map(|c| {
            let mut cov = c.inverse() * sigma2;
            for (k, f) in free.iter().enumerate() {
                if !f {
                    cov.row_mut(k).fill(0.0);
                    cov.column_mut(k).fill(0.0);
                }
            }
            cov
        })
    } else {
        None
    };
    Solution {
        params,
        residuals,
        iterations,
        covariance,
    }
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]
mod tests {
    use super::*;

    /// y = a·exp(b·x) + c_k per block k: shared (a, b), local c_k.
    struct Exp {
        data: Vec<Vec<(f64, f64)>>,
    }

    impl Problem for Exp {
        fn n_shared(&self) -> usize {
            2
        }
        fn n_blocks(&self) -> usize {
            self.data.len()
        }
        fn n_local(&self) -> usize {
            1
        }
        fn n_residuals(&self, b: usize) -> usize {
            self.data[b].len()
        }
        fn residuals(&self, b: usize, s: &[f64], l: &[f64], out: &mut [f64]) -> bool {
            for (o, (x, y)) in out.iter_mut().zip(&self.data[b]) {
                *o = s[0] * (s[1] * x).exp() + l[0] - y;
            }
            true
        }
    }

    #[test]
    fn recovers_shared_and_local_parameters() {
        let truth = [2.0, -0.7, 0.5, -1.0, 3.0];
        let mut rng = crate::lm::tests::Lcg(7);
        let data: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|k| {
                (0..40)
                    .map(|i| {
                        let x = f64::from(i) * 0.1;
                        (
                            x,
                            truth[0] * (truth[1] * x).exp() + truth[2 + k] + 1e-3 * rng.normal(),
                        )
                    })
                    .collect()
            })
            .collect();
        let p = Exp { data };
        let sol = solve(&p, vec![1.0, 0.0, 0.0, 0.0, 0.0], &[true; 5], 100);
        for (a, b) in sol.params.iter().zip(truth) {
            assert!((a - b).abs() < 5e-3, "{:?}", sol.params);
        }
        let cov = sol.covariance.unwrap();
        assert!(cov[(0, 0)].sqrt() < 5e-3 && cov[(0, 0)] > 0.0);
        // A fixed parameter stays put and has no variance.
        let sol = solve(
            &p,
            vec![2.0, 0.0, 0.0, 0.0, 0.0],
            &[false, true, true, true, true],
            100,
        );
        assert_eq!(sol.params[0], 2.0);
        assert_eq!(sol.covariance.unwrap()[(0, 0)], 0.0);
    }

    pub(crate) struct Lcg(pub u64);
    impl Lcg {
        pub(crate) fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        pub(crate) fn normal(&mut self) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }
}
