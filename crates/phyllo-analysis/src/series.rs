//! Time series of leaf angles: running means and dominant periods.

/// Running mean of `values` at times `t` (hours) over a centred window of `window` hours:
/// the mean of the finite values with |t_i − t| ≤ window/2.
pub fn running_mean(t: &[f64], values: &[f64], window: f64) -> Vec<f64> {
    t.iter()
        .map(|&ti| {
            let (mut s, mut k) = (0.0, 0usize);
            for (&tj, &v) in t.iter().zip(values) {
                if (tj - ti).abs() <= window / 2.0 && v.is_finite() {
                    s += v;
                    k += 1;
                }
            }
            if k > 0 { s / k as f64 } else { f64::NAN }
        })
        .collect()
}

/// Lomb–Scargle power (Lomb 1976; Scargle 1982) of a series at angular frequency `omega`
/// (the mean removed; normalised by the variance).
pub fn lomb_scargle(t: &[f64], y: &[f64], omega: f64) -> f64 {
    let n = t.len().min(y.len());
    if n < 3 || omega <= 0.0 {
        return 0.0;
    }
    let mean = y[..n].iter().sum::<f64>() / n as f64;
    let var = y[..n].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    if var <= 0.0 {
        return 0.0;
    }
    let (s2, c2) = t[..n].iter().fold((0.0, 0.0), |(s, c), &ti| {
        (s + (2.0 * omega * ti).sin(), c + (2.0 * omega * ti).cos())
    });
    let tau = s2.atan2(c2) / (2.0 * omega);
    let (mut yc, mut ys, mut cc, mut ss) = (0.0, 0.0, 0.0, 0.0);
    for (&ti, &yi) in t[..n].iter().zip(&y[..n]) {
        let (s, c) = (omega * (ti - tau)).sin_cos();
        yc += (yi - mean) * c;
        ys += (yi - mean) * s;
        cc += c * c;
        ss += s * s;
    }
    let term = |num: f64, den: f64| if den > 0.0 { num * num / den } else { 0.0 };
    (term(yc, cc) + term(ys, ss)) / (2.0 * var)
}

/// The period (same unit as `t`) of the highest Lomb–Scargle peak between `min_period` and
/// `max_period`, searched on a grid of 2000 frequencies and refined by a parabola.
pub fn dominant_period(t: &[f64], y: &[f64], min_period: f64, max_period: f64) -> Option<f64> {
    if t.len() < 4 || !(min_period > 0.0 && max_period > min_period) {
        return None;
    }
    let (f0, f1) = (1.0 / max_period, 1.0 / min_period);
    let steps = 2000;
    let freqs: Vec<f64> = (0..=steps)
        .map(|k| f0 + (f1 - f0) * f64::from(k) / f64::from(steps))
        .collect();
    let power: Vec<f64> = freqs
        .iter()
        .map(|&f| lomb_scargle(t, y, std::f64::consts::TAU * f))
        .collect();
    let (k, _) = power.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let mut f = freqs[k];
    if k > 0 && k < steps as usize {
        let (a, b, c) = (power[k - 1], power[k], power[k + 1]);
        let den = a - 2.0 * b + c;
        if den < 0.0 {
            f += 0.5 * (a - c) / den * (freqs[1] - freqs[0]);
        }
    }
    Some(1.0 / f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_are_recovered_from_uneven_samples() {
        // 4 h oscillation sampled every 15 min with jitter, plus a trend-free noise.
        let t: Vec<f64> = (0..40)
            .map(|k| f64::from(k) * 0.25 + 0.03 * (f64::from(k) * 1.7).sin())
            .collect();
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, &ti)| {
                50.0 + 15.0 * (std::f64::consts::TAU * ti / 4.0).sin()
                    + 0.5 * (k as f64 * 2.3).cos()
            })
            .collect();
        let p = dominant_period(&t, &y, 0.5, 8.0).unwrap_or(f64::NAN);
        assert!((p - 4.0).abs() < 0.1, "period {p}");
        let rm = running_mean(&[0.0, 1.0, 2.0, 3.0], &[1.0, 2.0, 3.0, f64::NAN], 2.0);
        assert_eq!(rm[0], 1.5);
        assert_eq!(rm[1], 2.0);
        assert_eq!(rm[3], 3.0);
    }
}
