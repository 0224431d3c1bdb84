//! Growth rates of leaf discs (the seed's §5.4): relative growth rate
//! `RGR = 100/(t₂ − t₁)·ln(A₂/A₁)` in % per hour, per interval or between given times, a
//! running mean over a time window (the seed's 2.5 h), and night periods from a light
//! schedule.

/// RGR (% per hour) between `(t1_h, a1)` and `(t2_h, a2)`; NaN when an area is not positive
/// or the times coincide.
pub fn rgr_percent_per_h(t1_h: f64, a1: f64, t2_h: f64, a2: f64) -> f64 {
    if !(a1 > 0.0 && a2 > 0.0) || t2_h == t1_h {
        return f64::NAN;
    }
    100.0 / (t2_h - t1_h) * (a2 / a1).ln()
}

/// The observation of a series nearest to `t_h`, within `tolerance_h`: its index.
pub fn nearest_within(t_h: &[f64], target_h: f64, tolerance_h: f64) -> Option<usize> {
    t_h.iter()
        .enumerate()
        .filter(|(_, t)| (**t - target_h).abs() <= tolerance_h)
        .min_by(|a, b| (a.1 - target_h).abs().total_cmp(&(b.1 - target_h).abs()))
        .map(|(i, _)| i)
}

/// RGR of consecutive observations: `(midpoint time, RGR)` per interval; with
/// `running_mean_h`, each RGR is then averaged over the intervals whose midpoints lie within
/// half that window.
pub fn rgr_series(t_h: &[f64], area: &[f64], running_mean_h: Option<f64>) -> Vec<(f64, f64)> {
    let n = t_h.len().min(area.len());
    let raw: Vec<(f64, f64)> = (1..n)
        .map(|i| {
            (
                0.5 * (t_h[i - 1] + t_h[i]),
                rgr_percent_per_h(t_h[i - 1], area[i - 1], t_h[i], area[i]),
            )
        })
        .collect();
    match running_mean_h {
        None => raw,
        Some(w) => {
            let t: Vec<f64> = raw.iter().map(|r| r.0).collect();
            let v: Vec<f64> = raw.iter().map(|r| r.1).collect();
            let m = crate::series::running_mean(&t, &v, w);
            t.into_iter().zip(m).collect()
        }
    }
}

/// A daily light schedule: lights on and off at these clock hours (0–24). With on < off the
/// light period lies within one calendar day; with on > off it spans midnight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSchedule {
    /// Clock hour when the lights go on.
    pub on_h: f64,
    /// Clock hour when they go off.
    pub off_h: f64,
}

impl LightSchedule {
    /// Whether clock time `t_h` (hours since a midnight; any number of days) is at night.
    pub fn is_night(&self, t_h: f64) -> bool {
        let c = t_h.rem_euclid(24.0);
        if self.on_h < self.off_h {
            !(c >= self.on_h && c < self.off_h)
        } else {
            c >= self.off_h && c < self.on_h
        }
    }

    /// The night intervals `[start, end)` (hours) that overlap `[t0_h, t1_h]`, clipped to it.
    pub fn nights(&self, t0_h: f64, t1_h: f64) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        if t1_h.is_nan() || t0_h.is_nan() || t1_h <= t0_h {
            return out;
        }
        let first_day = (t0_h / 24.0).floor() as i64 - 1;
        let last_day = (t1_h / 24.0).ceil() as i64 + 1;
        for day in first_day..=last_day {
            let base = day as f64 * 24.0;
            let (start, end) = if self.on_h < self.off_h {
                (base + self.off_h, base + 24.0 + self.on_h)
            } else {
                (base + self.off_h, base + self.on_h)
            };
            let (s, e) = (start.max(t0_h), end.min(t1_h));
            if e > s {
                out.push((s, e));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgr_of_exponential_growth_is_its_rate() {
        // A = A0·exp(r·t) with r = 2 %/h.
        let t: Vec<f64> = (0..20).map(|i| f64::from(i) * 1.5).collect();
        let a: Vec<f64> = t.iter().map(|t| 100.0 * (0.02 * t).exp()).collect();
        for (_, r) in rgr_series(&t, &a, None) {
            assert!((r - 2.0).abs() < 1e-9, "{r}");
        }
        for (_, r) in rgr_series(&t, &a, Some(2.5)) {
            assert!((r - 2.0).abs() < 1e-9, "{r}");
        }
        assert!(rgr_percent_per_h(0.0, 0.0, 1.0, 1.0).is_nan());
    }

    #[test]
    fn nights_of_a_schedule() {
        let s = LightSchedule {
            on_h: 6.0,
            off_h: 22.0,
        };
        assert!(s.is_night(23.0) && s.is_night(24.0 + 3.0) && !s.is_night(12.0));
        let n = s.nights(0.0, 48.0);
        assert_eq!(n, vec![(0.0, 6.0), (22.0, 30.0), (46.0, 48.0)]);
    }
}
