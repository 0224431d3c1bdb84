//! The statistics of the dissertation's Table 1: mean ± standard error per treatment, 95 %
//! confidence intervals over plots, and the one-way analysis of variance of a randomised
//! complete block design with treatment as a fixed effect and block as a random factor.
//!
//! With one value per plot (treatment × block), the treatment is tested against the
//! treatment × block interaction: F = MS_treatment / MS_error with (t − 1, (t − 1)(b − 1))
//! degrees of freedom, the same F as the additive model y ~ treatment + block (the random
//! block only changes what the block term means, not the treatment's test). Several values
//! per plot (subsamples, such as the Monte-Carlo repetitions or several image pairs) are
//! averaged to the plot first: plots, not subsamples, are the replicates.

use std::collections::BTreeMap;

use phyllo_analysis::groups;
use phyllo_analysis::special::{f_sf, t_two_sided_inv};

use crate::error::{LightError, Result};

/// Mean, standard error and confidence interval of values.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MeanSe {
    /// Values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation (n − 1).
    pub sd: f64,
    /// Standard error sd / √n.
    pub se: f64,
    /// Lower bound of the 95 % interval mean ± t(0.975, n − 1) · se.
    pub ci95_low: f64,
    /// Upper bound.
    pub ci95_high: f64,
}

/// Mean ± SE and the 95 % t interval; SD, SE and interval NaN for one value.
pub fn mean_se(values: &[f64]) -> MeanSe {
    let n = values.len();
    let mean = groups::mean(values);
    let sd = if n > 1 {
        groups::variance(values).sqrt()
    } else {
        f64::NAN
    };
    let se = sd / (n as f64).sqrt();
    let t = if n > 1 {
        t_two_sided_inv(0.05, (n - 1) as f64)
    } else {
        f64::NAN
    };
    MeanSe {
        n,
        mean,
        sd,
        se,
        ci95_low: mean - t * se,
        ci95_high: mean + t * se,
    }
}

/// The treatment's test in a randomised complete block design.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BlockAnova {
    /// Treatments.
    pub treatments: usize,
    /// Blocks.
    pub blocks: usize,
    /// F of the treatment.
    pub f: f64,
    /// Its P.
    pub p: f64,
    /// Degrees of freedom of the treatment.
    pub df_treatment: f64,
    /// Degrees of freedom of the error (treatment × block).
    pub df_error: f64,
    /// Mean square of the blocks (its F against the error is not a test of interest).
    pub ms_block: f64,
    /// Mean square of the error.
    pub ms_error: f64,
}

/// The block ANOVA of (treatment, block, value) rows; values of one plot are averaged.
/// Every treatment must occur in every block (a complete design), with at least two of
/// each.
pub fn block_anova(rows: &[(String, String, f64)]) -> Result<BlockAnova> {
    let mut cells: BTreeMap<(&str, &str), (f64, usize)> = BTreeMap::new();
    for (t, b, v) in rows {
        if !v.is_finite() {
            return Err(LightError::invalid(
                "block ANOVA",
                format!("treatment {t}, block {b}: value {v} is not finite"),
            ));
        }
        let c = cells.entry((t.as_str(), b.as_str())).or_insert((0.0, 0));
        c.0 += v;
        c.1 += 1;
    }
    let treatments: Vec<&str> = {
        let mut v: Vec<&str> = cells.keys().map(|k| k.0).collect();
        v.dedup();
        v
    };
    let mut blocks: Vec<&str> = cells.keys().map(|k| k.1).collect();
    blocks.sort_unstable();
    blocks.dedup();
    let (t, b) = (treatments.len(), blocks.len());
    if t < 2 || b < 2 {
        return Err(LightError::invalid(
            "block ANOVA",
            format!("needs at least two treatments and two blocks; have {t} and {b}"),
        ));
    }
    let mut y = vec![0.0; t * b];
    for (i, tr) in treatments.iter().enumerate() {
        for (j, bl) in blocks.iter().enumerate() {
            let Some(&(sum, n)) = cells.get(&(*tr, *bl)) else {
                return Err(LightError::invalid(
                    "block ANOVA",
                    format!("treatment {tr} has no plot in block {bl}: the design is not complete"),
                ));
            };
            y[i * b + j] = sum / n as f64;
        }
    }
    let grand = y.iter().sum::<f64>() / (t * b) as f64;
    let tmean: Vec<f64> = (0..t)
        .map(|i| (0..b).map(|j| y[i * b + j]).sum::<f64>() / b as f64)
        .collect();
    let bmean: Vec<f64> = (0..b)
        .map(|j| (0..t).map(|i| y[i * b + j]).sum::<f64>() / t as f64)
        .collect();
    let ss_t = b as f64 * tmean.iter().map(|m| (m - grand).powi(2)).sum::<f64>();
    let ss_b = t as f64 * bmean.iter().map(|m| (m - grand).powi(2)).sum::<f64>();
    let ss_e: f64 = (0..t)
        .flat_map(|i| (0..b).map(move |j| (i, j)))
        .map(|(i, j)| (y[i * b + j] - tmean[i] - bmean[j] + grand).powi(2))
        .sum();
    let (df_t, df_b) = ((t - 1) as f64, (b - 1) as f64);
    let df_e = df_t * df_b;
    let ms_e = ss_e / df_e;
    let f = (ss_t / df_t) / ms_e;
    Ok(BlockAnova {
        treatments: t,
        blocks: b,
        f,
        p: f_sf(f, df_t, df_e),
        df_treatment: df_t,
        df_error: df_e,
        ms_block: ss_b / df_b,
        ms_error: ms_e,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn table_1_degrees_of_freedom() {
        // Two treatments in three blocks: F(1, 2), so Table 1's ETR_max F = 6.96 has P 0.1186.
        assert!((f_sf(6.96, 1.0, 2.0) - 0.1186).abs() < 5e-4);
        let rows: Vec<(String, String, f64)> = [
            ("a", "1", 240.0),
            ("a", "2", 262.0),
            ("a", "3", 241.0),
            ("e", "1", 270.0),
            ("e", "2", 300.0),
            ("e", "3", 266.0),
        ]
        .iter()
        .map(|(t, b, v)| ((*t).to_string(), (*b).to_string(), *v))
        .collect();
        let a = block_anova(&rows).unwrap();
        assert_eq!((a.df_treatment, a.df_error), (1.0, 2.0));
        let mut missing = rows.clone();
        missing.pop();
        assert!(
            block_anova(&missing)
                .unwrap_err()
                .to_string()
                .contains("not complete")
        );
        let m = mean_se(&[1.0, 2.0, 3.0]);
        assert!((m.se - 1.0 / 3f64.sqrt()).abs() < 1e-12);
    }
}
