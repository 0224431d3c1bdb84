//! Group comparisons for growth screens (the seed's §5.4 statistics): outlier removal around
//! the group median, one-way ANOVA, Levene's test of equal variances (median-centred, the
//! Brown–Forsythe variant that scipy uses by default), pairwise Student t-tests with Holm's
//! correction, and the coefficient of variation. Each matches `scipy.stats` (`f_oneway`,
//! `levene`, `ttest_ind`) to 1e-6 on the committed fixture.

/// Why a test could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GroupError {
    /// Fewer than two groups.
    #[error("{0} group(s) given: a comparison needs at least two")]
    TooFewGroups(usize),
    /// A group is too small.
    #[error("group {index} has {len} value(s): each group needs at least {need}")]
    GroupTooSmall {
        /// The group's index.
        index: usize,
        /// Its size.
        len: usize,
        /// The least size.
        need: usize,
    },
    /// A value is NaN or infinite.
    #[error("group {index} holds a NaN or infinite value")]
    NonFinite {
        /// The group's index.
        index: usize,
    },
}

fn check(groups: &[&[f64]], need: usize) -> Result<(), GroupError> {
    if groups.len() < 2 {
        return Err(GroupError::TooFewGroups(groups.len()));
    }
    for (index, g) in groups.iter().enumerate() {
        if g.len() < need {
            return Err(GroupError::GroupTooSmall {
                index,
                len: g.len(),
                need,
            });
        }
        if g.iter().any(|v| !v.is_finite()) {
            return Err(GroupError::NonFinite { index });
        }
    }
    Ok(())
}

/// Arithmetic mean.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Sample variance (n − 1 in the denominator).
pub fn variance(v: &[f64]) -> f64 {
    let m = mean(v);
    v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() as f64 - 1.0)
}

/// Median (the mean of the two middle values for an even count).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Coefficient of variation (%): sample SD over mean.
pub fn cv_percent(v: &[f64]) -> f64 {
    100.0 * variance(v).sqrt() / mean(v)
}

/// Indices of the values farther than `k_sd` sample SDs from the median (the seed: 2), and of
/// those kept.
pub fn outliers(v: &[f64], k_sd: f64) -> (Vec<usize>, Vec<usize>) {
    if v.len() < 3 {
        return ((0..v.len()).collect(), Vec::new());
    }
    let (m, sd) = (median(v), variance(v).sqrt());
    let (mut kept, mut removed) = (Vec::new(), Vec::new());
    for (i, x) in v.iter().enumerate() {
        if (x - m).abs() > k_sd * sd {
            removed.push(i);
        } else {
            kept.push(i);
        }
    }
    (kept, removed)
}

/// An F test's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FTest {
    /// F statistic.
    pub f: f64,
    /// Degrees of freedom between groups (k − 1).
    pub df_between: f64,
    /// Degrees of freedom within groups (N − k).
    pub df_within: f64,
    /// P(F > f).
    pub p: f64,
}

/// One-way ANOVA over `groups` (as `scipy.stats.f_oneway`).
pub fn anova(groups: &[&[f64]]) -> Result<FTest, GroupError> {
    check(groups, 2)?;
    let n: usize = groups.iter().map(|g| g.len()).sum();
    let k = groups.len();
    let grand = groups.iter().flat_map(|g| g.iter()).sum::<f64>() / n as f64;
    let (mut ssb, mut ssw) = (0.0, 0.0);
    for g in groups {
        let m = mean(g);
        ssb += g.len() as f64 * (m - grand) * (m - grand);
        ssw += g.iter().map(|x| (x - m) * (x - m)).sum::<f64>();
    }
    let (d1, d2) = ((k - 1) as f64, (n - k) as f64);
    let f = (ssb / d1) / (ssw / d2);
    Ok(FTest {
        f,
        df_between: d1,
        df_within: d2,
        p: crate::special::f_sf(f, d1, d2),
    })
}

/// Levene's test of equal variances, centred on the group medians (as
/// `scipy.stats.levene(..., center="median")`, its default).
pub fn levene(groups: &[&[f64]]) -> Result<FTest, GroupError> {
    check(groups, 2)?;
    let z: Vec<Vec<f64>> = groups
        .iter()
        .map(|g| {
            let m = median(g);
            g.iter().map(|x| (x - m).abs()).collect()
        })
        .collect();
    let refs: Vec<&[f64]> = z.iter().map(Vec::as_slice).collect();
    anova(&refs)
}

/// A two-sample t test's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TTest {
    /// t statistic (mean of a minus mean of b over the pooled standard error).
    pub t: f64,
    /// Degrees of freedom.
    pub df: f64,
    /// Two-sided P.
    pub p: f64,
}

/// Student's two-sample t test with pooled variance (as `scipy.stats.ttest_ind`).
pub fn t_test(a: &[f64], b: &[f64]) -> Result<TTest, GroupError> {
    check(&[a, b], 2)?;
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let df = na + nb - 2.0;
    let pooled = ((na - 1.0) * variance(a) + (nb - 1.0) * variance(b)) / df;
    let t = (mean(a) - mean(b)) / (pooled * (1.0 / na + 1.0 / nb)).sqrt();
    Ok(TTest {
        t,
        df,
        p: crate::special::t_two_sided(t, df),
    })
}

/// Holm's step-down correction of `p` values (Holm 1979): adjusted P in the input order.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut out = vec![0.0; m];
    let mut running = 0.0f64;
    for (rank, &i) in order.iter().enumerate() {
        let adj = ((m - rank) as f64 * p[i]).min(1.0);
        running = running.max(adj);
        out[i] = running;
    }
    out
}

/// One pair of a pairwise comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTest {
    /// Index of the first group.
    pub a: usize,
    /// Index of the second group.
    pub b: usize,
    /// The t test.
    pub test: TTest,
    /// Holm-adjusted P over all pairs.
    pub p_holm: f64,
}

/// t tests between every pair of groups, Holm-corrected over the pairs.
pub fn pairwise_t(groups: &[&[f64]]) -> Result<Vec<PairTest>, GroupError> {
    check(groups, 2)?;
    pairwise(groups.len(), |a, b| t_test(groups[a], groups[b]))
}

/// `test` on every pair of `k` groups, Holm-corrected over the pairs.
fn pairwise(
    k: usize,
    mut test: impl FnMut(usize, usize) -> Result<TTest, GroupError>,
) -> Result<Vec<PairTest>, GroupError> {
    let mut pairs = Vec::new();
    for a in 0..k {
        for b in a + 1..k {
            pairs.push((a, b, test(a, b)?));
        }
    }
    let adj = holm(&pairs.iter().map(|p| p.2.p).collect::<Vec<_>>());
    Ok(pairs
        .into_iter()
        .zip(adj)
        .map(|((a, b, test), p_holm)| PairTest { a, b, test, p_holm })
        .collect())
}

/// t tests between every pair of groups with the standard deviation pooled over *all*
/// groups (the default of R's `pairwise.t.test`, `pool.sd = TRUE`): s² = Σ (nᵢ − 1) sᵢ² /
/// (N − k), t = (m_a − m_b) / (s √(1/n_a + 1/n_b)) with N − k degrees of freedom,
/// Holm-corrected over the pairs.
pub fn pairwise_t_pooled(groups: &[&[f64]]) -> Result<Vec<PairTest>, GroupError> {
    check(groups, 2)?;
    let n_total: f64 = groups.iter().map(|g| g.len() as f64).sum();
    let df = n_total - groups.len() as f64;
    let pooled = groups
        .iter()
        .map(|g| (g.len() as f64 - 1.0) * variance(g))
        .sum::<f64>()
        / df;
    pairwise(groups.len(), |a, b| {
        let (na, nb) = (groups[a].len() as f64, groups[b].len() as f64);
        let t = (mean(groups[a]) - mean(groups[b])) / (pooled * (1.0 / na + 1.0 / nb)).sqrt();
        Ok(TTest {
            t,
            df,
            p: crate::special::t_two_sided(t, df),
        })
    })
}
