//! Light-response curves fitted by Levenberg–Marquardt (Levenberg 1944; Marquardt 1963):
//! the electron transport rate ETR = ETR_max · (1 − e^(−b·PPFD)) (the dissertation's eq. 1)
//! and non-photochemical quenching by the Hill function NPQ = NPQ_min + NPQ_increase ·
//! PPFD^c / (d^c + PPFD^c) (eq. 2), with standard errors from the covariance
//! (JᵀJ)⁻¹ · SSR / (n − k) (as scipy's `curve_fit` without `absolute_sigma`), t-based
//! confidence intervals, R² and residuals; and the Wald test of each parameter between two
//! independently fitted groups (Rascher et al. 2000, 2004).

use phyllo_analysis::special::{chi2_sf, t_two_sided_inv};

use crate::error::{LightError, Result};

/// A light-response model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// ETR = ETR_max · (1 − e^(−b·x)): parameters `etr_max` (µmol m⁻² s⁻¹), `b`
    /// (m² s µmol⁻¹).
    Etr,
    /// NPQ = NPQ_min + NPQ_increase · x^c / (d^c + x^c): parameters `npq_min`,
    /// `npq_increase`, `c` (dimensionless), `d` (µmol m⁻² s⁻¹, the light level of the
    /// inflection point).
    Hill,
}

impl Model {
    /// The parameter names, in order.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            Self::Etr => &["etr_max", "b"],
            Self::Hill => &["npq_min", "npq_increase", "c", "d"],
        }
    }

    /// The model's name as printed.
    pub fn label(self) -> &'static str {
        match self {
            Self::Etr => "ETR (eq. 1)",
            Self::Hill => "NPQ Hill function (eq. 2)",
        }
    }

    /// The model's value at light `x`.
    pub fn value(self, x: f64, p: &[f64]) -> f64 {
        match self {
            Self::Etr => p[0] * -(-p[1] * x).exp_m1(),
            Self::Hill => p[0] + p[1] * hill_share(x, p[2], p[3]),
        }
    }

    /// The gradient of the value with respect to the parameters.
    fn gradient(self, x: f64, p: &[f64], g: &mut [f64]) {
        match self {
            Self::Etr => {
                let e = (-p[1] * x).exp();
                g[0] = 1.0 - e;
                g[1] = p[0] * x * e;
            }
            Self::Hill => {
                let (c, d) = (p[2], p[3]);
                let s = hill_share(x, c, d);
                g[0] = 1.0;
                g[1] = s;
                if x > 0.0 && d > 0.0 {
                    // s = 1 / (1 + u), u = (d/x)^c: ds/dc = −s(1−s) ln(d/x), ds/dd = −s(1−s) c/d.
                    let q = s * (1.0 - s);
                    g[2] = -p[1] * q * (d / x).ln();
                    g[3] = -p[1] * q * c / d;
                } else {
                    g[2] = 0.0;
                    g[3] = 0.0;
                }
            }
        }
    }

    /// A start from the data: for ETR the largest value and 1 / median light; for the Hill
    /// function the smallest value, the range, c = 2 and d = the median light.
    pub fn start(self, x: &[f64], y: &[f64]) -> Vec<f64> {
        let max = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min = y.iter().copied().fold(f64::INFINITY, f64::min);
        let median = phyllo_analysis::groups::median(x);
        match self {
            Self::Etr => vec![max, 1.0 / median],
            Self::Hill => vec![min, max - min, 2.0, median],
        }
    }
}

/// x^c / (d^c + x^c), written as 1 / (1 + (d/x)^c) so that large c and d do not overflow.
fn hill_share(x: f64, c: f64, d: f64) -> f64 {
    if x <= 0.0 {
        return if c > 0.0 { 0.0 } else { f64::NAN };
    }
    1.0 / (1.0 + (d / x).powf(c))
}

/// What a fit gave.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fit {
    /// The model.
    pub model: Model,
    /// The parameter names.
    pub names: Vec<String>,
    /// The estimates.
    pub params: Vec<f64>,
    /// Their standard errors.
    pub se: Vec<f64>,
    /// The covariance matrix (row-major, k × k).
    pub covariance: Vec<f64>,
    /// Lower bounds of the confidence intervals.
    pub ci_low: Vec<f64>,
    /// Upper bounds.
    pub ci_high: Vec<f64>,
    /// The confidence level of the intervals (0.95 by default).
    pub confidence: f64,
    /// R² = 1 − SSR / SST.
    pub r2: f64,
    /// The residual sum of squares.
    pub ssr: f64,
    /// The residual standard error √(SSR / (n − k)).
    pub residual_se: f64,
    /// Points.
    pub n: usize,
    /// The residuals y − f(x), in input order.
    pub residuals: Vec<f64>,
    /// Iterations of Levenberg–Marquardt.
    pub iterations: usize,
}

impl Fit {
    /// The fitted curve at `x`.
    pub fn value(&self, x: f64) -> f64 {
        self.model.value(x, &self.params)
    }
}

/// Settings of the fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Start; None takes [`Model::start`].
    pub start: Option<Vec<f64>>,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// Most iterations.
    pub max_iterations: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            start: None,
            confidence: 0.95,
            max_iterations: 1000,
        }
    }
}

/// Solves the k × k system `a x = b` by Gaussian elimination with partial pivoting; None if
/// singular.
fn solve(a: &[f64], b: &[f64], k: usize) -> Option<Vec<f64>> {
    let mut m: Vec<f64> = a.to_vec();
    let mut x: Vec<f64> = b.to_vec();
    for col in 0..k {
        let piv =
            (col..k).max_by(|&i, &j| m[i * k + col].abs().total_cmp(&m[j * k + col].abs()))?;
        let pivot = m[piv * k + col];
        if pivot == 0.0 || !pivot.is_finite() {
            return None;
        }
        if piv != col {
            for j in 0..k {
                m.swap(col * k + j, piv * k + j);
            }
            x.swap(col, piv);
        }
        for i in col + 1..k {
            let f = m[i * k + col] / m[col * k + col];
            for j in col..k {
                m[i * k + j] -= f * m[col * k + j];
            }
            x[i] -= f * x[col];
        }
    }
    for col in (0..k).rev() {
        let mut s = x[col];
        for j in col + 1..k {
            s -= m[col * k + j] * x[j];
        }
        x[col] = s / m[col * k + col];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

fn sst_of(y: &[f64]) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    y.iter().map(|v| (v - mean).powi(2)).sum()
}

fn ssr_at(model: Model, x: &[f64], y: &[f64], p: &[f64]) -> f64 {
    x.iter()
        .zip(y)
        .map(|(&xi, &yi)| (yi - model.value(xi, p)).powi(2))
        .sum()
}

/// JᵀJ and Jᵀr at `p`.
fn normal_equations(model: Model, x: &[f64], y: &[f64], p: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let k = p.len();
    let (mut a, mut g, mut grad) = (vec![0.0; k * k], vec![0.0; k], vec![0.0; k]);
    for (&xi, &yi) in x.iter().zip(y) {
        model.gradient(xi, p, &mut grad);
        let r = yi - model.value(xi, p);
        for i in 0..k {
            g[i] += grad[i] * r;
            for j in 0..k {
                a[i * k + j] += grad[i] * grad[j];
            }
        }
    }
    (a, g)
}

/// Fits `model` to light `x` and response `y` (µmol m⁻² s⁻¹ and the response's unit).
///
/// Errors: fewer points than parameters + 1 (no standard errors), non-finite data, a start
/// where the model is not finite, no convergence within the iterations, and parameters that
/// the data do not determine (a singular or near-singular JᵀJ at the end: for example a Hill
/// curve that is flat over the measured light range), rather than a wrong answer.
pub fn fit(model: Model, x: &[f64], y: &[f64], options: &FitOptions) -> Result<Fit> {
    let k = model.names().len();
    let n = x.len();
    let err = |reason: String| LightError::Fit {
        model: model.label().to_string(),
        reason,
    };
    if n != y.len() {
        return Err(err(format!("{n} light values but {} responses", y.len())));
    }
    if n <= k {
        return Err(err(format!(
            "{n} points for {k} parameters: at least {} are needed",
            k + 1
        )));
    }
    if let Some(i) = (0..n).find(|&i| !(x[i].is_finite() && y[i].is_finite())) {
        return Err(err(format!(
            "point {} is not finite ({}, {})",
            i + 1,
            x[i],
            y[i]
        )));
    }
    if let Some(i) = (0..n).find(|&i| x[i] < 0.0) {
        return Err(err(format!("point {} has negative light {}", i + 1, x[i])));
    }
    if !(options.confidence > 0.0 && options.confidence < 1.0) {
        return Err(err(format!(
            "confidence {} is not between 0 and 1",
            options.confidence
        )));
    }
    let mut p = options.start.clone().unwrap_or_else(|| model.start(x, y));
    if p.len() != k {
        return Err(err(format!(
            "the start has {} values for {k} parameters",
            p.len()
        )));
    }
    let mut ssr = ssr_at(model, x, y, &p);
    if !ssr.is_finite() || p.iter().any(|v| !v.is_finite()) {
        return Err(err(format!("the model is not finite at the start {p:?}")));
    }
    let sst = sst_of(y);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < options.max_iterations {
        iterations += 1;
        let (a, g) = normal_equations(model, x, y, &p);
        // MINPACK's gtol test: the largest cosine between the residuals and a column of J.
        let cosine = (0..k)
            .map(|i| g[i].abs() / (a[i * k + i].sqrt() * ssr.sqrt()))
            .fold(0.0, f64::max);
        if ssr <= 1e-24 * sst || cosine <= 1e-11 {
            converged = true;
            break;
        }
        let mut accepted = false;
        while lambda < 1e20 {
            let mut damped = a.clone();
            for i in 0..k {
                damped[i * k + i] += lambda * a[i * k + i].max(1e-300);
            }
            let Some(step) = solve(&damped, &g, k) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = p.iter().zip(&step).map(|(a, b)| a + b).collect();
            let s = ssr_at(model, x, y, &trial);
            if s.is_finite() && s <= ssr {
                // A step that no longer changes anything: converged to machine precision.
                let still = ssr - s <= 1e-15 * ssr
                    && step.iter().zip(&p).all(|(d, v)| d.abs() <= 1e-10 * v.abs());
                converged = still;
                p = trial;
                ssr = s;
                lambda = (lambda / 10.0).max(1e-15);
                accepted = true;
                break;
            }
            lambda *= 10.0;
        }
        if converged {
            break;
        }
        if !accepted {
            // No step lowers the SSR: at a minimum to machine precision (or stuck; the
            // gradient test below tells).
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(err(format!(
            "did not converge in {} iterations (last parameters {p:?}); give a better start",
            options.max_iterations
        )));
    }
    // Identifiability: the correlation form of JᵀJ must be well conditioned.
    let (a, g) = normal_equations(model, x, y, &p);
    let diag: Vec<f64> = (0..k).map(|i| a[i * k + i]).collect();
    let max_diag = diag.iter().copied().fold(0.0, f64::max);
    if diag
        .iter()
        .any(|&d| d <= 1e-24 * max_diag || !d.is_finite())
    {
        let flat: Vec<&str> = (0..k)
            .filter(|&i| diag[i] <= 1e-24 * max_diag || !diag[i].is_finite())
            .map(|i| model.names()[i])
            .collect();
        return Err(err(format!(
            "the data do not determine {} (the curve does not change with them over the measured light \
             at {p:?}); give a better start or more light levels",
            flat.join(", ")
        )));
    }
    let scaled: Vec<f64> = (0..k * k)
        .map(|ij| a[ij] / (diag[ij / k] * diag[ij % k]).sqrt())
        .collect();
    let mut inv_scaled = vec![0.0; k * k];
    for j in 0..k {
        let mut e = vec![0.0; k];
        e[j] = 1.0;
        let col = solve(&scaled, &e, k)
            .ok_or_else(|| err("the parameters are not identifiable (singular JᵀJ)".into()))?;
        for i in 0..k {
            inv_scaled[i * k + j] = col[i];
        }
    }
    let max_inv = inv_scaled.iter().map(|v| v.abs()).fold(0.0, f64::max);
    if max_inv > 1e12 {
        return Err(err(format!(
            "the parameters are not identifiable from these data (their correlation matrix is near \
             singular at {p:?})"
        )));
    }
    // A gradient still far from zero means a stop away from the minimum.
    let gnorm = (0..k)
        .map(|i| (g[i] / diag[i].sqrt()).powi(2))
        .sum::<f64>()
        .sqrt();
    let exact = ssr.sqrt() <= 1e-10 * sst_of(y).sqrt();
    if !exact && gnorm > 1e-6 * ssr.sqrt() {
        return Err(err(format!(
            "stopped away from a minimum (scaled gradient {gnorm:.3e}); give a better start"
        )));
    }
    let dof = (n - k) as f64;
    let s2 = ssr / dof;
    let covariance: Vec<f64> = (0..k * k)
        .map(|ij| inv_scaled[ij] / (diag[ij / k] * diag[ij % k]).sqrt() * s2)
        .collect();
    let se: Vec<f64> = (0..k).map(|i| covariance[i * k + i].sqrt()).collect();
    let t = t_two_sided_inv(1.0 - options.confidence, dof);
    let residuals: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(&xi, &yi)| yi - model.value(xi, &p))
        .collect();
    Ok(Fit {
        model,
        names: model.names().iter().map(|s| (*s).to_string()).collect(),
        ci_low: p.iter().zip(&se).map(|(v, s)| v - t * s).collect(),
        ci_high: p.iter().zip(&se).map(|(v, s)| v + t * s).collect(),
        params: p,
        se,
        covariance,
        confidence: options.confidence,
        r2: if sst > 0.0 { 1.0 - ssr / sst } else { f64::NAN },
        ssr,
        residual_se: s2.sqrt(),
        n,
        residuals,
        iterations,
    })
}

/// ETR from the effective quantum yield of PS II: ETR = ΔF/Fm′ · PPFD · α · share, with the
/// leaf absorptance α and the share of absorbed light that reaches PS II (0.5: both
/// photosystems excited equally, as the dissertation assumes).
pub fn etr_from_yield(yield_dfm: f64, ppfd: f64, absorptance: f64, ps2_share: f64) -> f64 {
    yield_dfm * ppfd * absorptance * ps2_share
}

/// The Wald test of one parameter between two independent fits.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Wald {
    /// The parameter.
    pub parameter: String,
    /// Estimate in the first group minus in the second.
    pub difference: f64,
    /// W = difference² / (SE₁² + SE₂²).
    pub statistic: f64,
    /// P(χ²₁ > W).
    pub p: f64,
}

/// Per parameter the Wald test of equality between two fits of the same model: the
/// estimates are independent (different leaves), so the variance of the difference is the
/// sum of the variances, and W follows χ² with 1 degree of freedom under equality.
pub fn wald(a: &Fit, b: &Fit) -> Result<Vec<Wald>> {
    if a.model != b.model {
        return Err(LightError::invalid(
            "wald",
            "the two fits are of different models",
        ));
    }
    Ok((0..a.params.len())
        .map(|i| {
            let d = a.params[i] - b.params[i];
            let w = d * d / (a.se[i].powi(2) + b.se[i].powi(2));
            Wald {
                parameter: a.names[i].clone(),
                difference: d,
                statistic: w,
                p: chi2_sf(w, 1.0),
            }
        })
        .collect())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn recovers_noise_free_curves_and_refuses_too_few_points() {
        let x: Vec<f64> = (1..=20).map(|i| f64::from(i) * 100.0).collect();
        let y: Vec<f64> = x
            .iter()
            .map(|&v| Model::Etr.value(v, &[250.0, 0.002]))
            .collect();
        let f = fit(Model::Etr, &x, &y, &FitOptions::default()).unwrap();
        assert!(
            (f.params[0] - 250.0).abs() < 1e-8 && (f.params[1] - 0.002).abs() < 1e-13,
            "{f:?}"
        );
        let y: Vec<f64> = x
            .iter()
            .map(|&v| Model::Hill.value(v, &[0.8, 2.0, 3.0, 1100.0]))
            .collect();
        let f = fit(Model::Hill, &x, &y, &FitOptions::default()).unwrap();
        assert!((f.params[3] - 1100.0).abs() < 1e-6, "{f:?}");
        let e = fit(Model::Hill, &x[..4], &y[..4], &FitOptions::default()).unwrap_err();
        assert!(e.to_string().contains("4 points for 4 parameters"), "{e}");
    }
}
