//! Leaf-angle distributions (Biskup 2009, §5.1 and §5.3), and [`AngleSummary`]: the one
//! area-weighted summary of a set of leaf patches that every report gives (per stereo pair,
//! per treatment group, per rendered canopy).

/// An area-weighted histogram: bin edges (degrees) and the share of the total weight per bin.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// Bin edges, `bins + 1` of them.
    pub edges_deg: Vec<f64>,
    /// Share of the total weight in each bin (sums to 1 when any weight fell inside).
    pub share: Vec<f64>,
}

/// Area-weighted histogram of `values` (degrees) with `weights` (e.g. A3D in mm²) over
/// `[lo, hi]` in bins of `width` degrees; the last bin includes `hi`. Values outside are
/// ignored; non-finite values and weights are skipped.
pub fn histogram(values: &[f64], weights: &[f64], lo: f64, hi: f64, width: f64) -> Histogram {
    let bins = ((hi - lo) / width).round().max(1.0) as usize;
    let edges_deg: Vec<f64> = (0..=bins).map(|k| lo + k as f64 * width).collect();
    let mut share = vec![0.0; bins];
    for (&v, &w) in values.iter().zip(weights) {
        if !(v.is_finite() && w.is_finite()) || v < lo || v > hi {
            continue;
        }
        let k = (((v - lo) / width) as usize).min(bins - 1);
        share[k] += w;
    }
    let total: f64 = share.iter().sum();
    if total > 0.0 {
        for s in &mut share {
            *s /= total;
        }
    }
    Histogram { edges_deg, share }
}

/// Mean tilt angle: the area-weighted mean zenith (degrees); `None` without weight.
pub fn mean_tilt_deg(zenith_deg: &[f64], weights: &[f64]) -> Option<f64> {
    let (mut s, mut w) = (0.0, 0.0);
    for (&z, &a) in zenith_deg.iter().zip(weights) {
        if z.is_finite() && a.is_finite() && a > 0.0 {
            s += z * a;
            w += a;
        }
    }
    (w > 0.0).then(|| s / w)
}

/// Full width at half maximum of a histogram (degrees): the distance between the points
/// where the share, linearly interpolated between bin centres (with an empty bin beyond each
/// end), first rises to and last falls below half the highest bin. `None` for an empty
/// histogram.
pub fn fwhm_deg(h: &Histogram) -> Option<f64> {
    let peak = h.share.iter().copied().fold(0.0, f64::max);
    if peak <= 0.0 {
        return None;
    }
    let half = peak / 2.0;
    // Bin centres, with an empty virtual bin beyond each end.
    let n = h.share.len();
    let width = |k: usize| h.edges_deg[k + 1] - h.edges_deg[k];
    let centre = |k: isize| {
        if k < 0 {
            h.edges_deg[0] - 0.5 * width(0)
        } else if k as usize >= n {
            h.edges_deg[n] + 0.5 * width(n - 1)
        } else {
            0.5 * (h.edges_deg[k as usize] + h.edges_deg[k as usize + 1])
        }
    };
    let share = |k: isize| {
        if k < 0 || k as usize >= n {
            0.0
        } else {
            h.share[k as usize]
        }
    };
    let first = h.share.iter().position(|&s| s >= half)? as isize;
    let last = (n - 1 - h.share.iter().rev().position(|&s| s >= half)?) as isize;
    let cross = |a: isize, b: isize| {
        let (sa, sb) = (share(a), share(b));
        let t = if (sb - sa).abs() > 0.0 {
            (half - sa) / (sb - sa)
        } else {
            0.0
        };
        centre(a) + t * (centre(b) - centre(a))
    };
    let left = cross(first - 1, first);
    let right = cross(last, last + 1);
    Some(right - left)
}

/// Weighted circular mean (degrees, [0, 360)) and mean resultant length R ∈ [0, 1] of
/// directions in degrees (Batschelet 1981). `None` without weight or when the directions
/// cancel exactly.
pub fn circular_mean_deg(angles_deg: &[f64], weights: &[f64]) -> Option<(f64, f64)> {
    let (mut c, mut s, mut w) = (0.0, 0.0, 0.0);
    for (&a, &wt) in angles_deg.iter().zip(weights) {
        if a.is_finite() && wt.is_finite() && wt > 0.0 {
            let r = a.to_radians();
            c += wt * r.cos();
            s += wt * r.sin();
            w += wt;
        }
    }
    if w <= 0.0 || c.hypot(s) < 1e-12 * w {
        return None;
    }
    Some((s.atan2(c).to_degrees().rem_euclid(360.0), c.hypot(s) / w))
}

/// One leaf patch as [`AngleSummary`] sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchAngle {
    /// Zenith φ (degrees).
    pub zenith_deg: f64,
    /// 3D area (mm²): the patch's weight.
    pub area_mm2: f64,
    /// Azimuth ψ (degrees from north), where defined.
    pub azimuth_deg: Option<f64>,
}

/// The area-weighted summary of a set of leaf patches: mean tilt angle, FWHM and 10° histogram
/// of the zenith, circular mean and mean resultant length of the azimuth.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AngleSummary {
    /// [`mean_tilt_deg`].
    pub mta_deg: Option<f64>,
    /// [`fwhm_deg`] of the 10° zenith histogram.
    pub fwhm_deg: Option<f64>,
    /// Share of the area per 10° zenith bin, 0°–90° (9 bins).
    pub zenith_share_10deg: Vec<f64>,
    /// [`circular_mean_deg`] of the azimuths, weighted by area.
    pub azimuth_circular_mean_deg: Option<f64>,
    /// Its mean resultant length.
    pub azimuth_resultant_length: Option<f64>,
}

impl AngleSummary {
    /// The summary of `patches`.
    pub fn of(patches: &[PatchAngle]) -> Self {
        let (zen, area): (Vec<f64>, Vec<f64>) =
            patches.iter().map(|p| (p.zenith_deg, p.area_mm2)).unzip();
        let h = histogram(&zen, &area, 0.0, 90.0, 10.0);
        let (az, aw): (Vec<f64>, Vec<f64>) = patches
            .iter()
            .filter_map(|p| p.azimuth_deg.map(|v| (v, p.area_mm2)))
            .unzip();
        let circ = circular_mean_deg(&az, &aw);
        Self {
            mta_deg: mean_tilt_deg(&zen, &area),
            fwhm_deg: fwhm_deg(&h),
            zenith_share_10deg: h.share,
            azimuth_circular_mean_deg: circ.map(|c| c.0),
            azimuth_resultant_length: circ.map(|c| c.1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_mta_fwhm_and_circular_mean() {
        let z = [5.0, 15.0, 15.0, 25.0, 90.0, 95.0];
        let a = [1.0, 1.0, 2.0, 1.0, 1.0, 9.0];
        let h = histogram(&z, &a, 0.0, 90.0, 10.0);
        assert_eq!(h.share.len(), 9);
        // 95° is outside; 90° goes into the last bin.
        assert!((h.share[1] - 3.0 / 6.0).abs() < 1e-12 && (h.share[8] - 1.0 / 6.0).abs() < 1e-12);
        let m = mean_tilt_deg(&z[..4], &a[..4]).unwrap_or(f64::NAN);
        assert!((m - (5.0 + 15.0 + 30.0 + 25.0) / 5.0).abs() < 1e-12);
        // A triangle 0.25, 0.5, 0.25 over bins centred at 5, 15, 25: half max 0.25 at 5 and 25.
        let tri = Histogram {
            edges_deg: vec![0.0, 10.0, 20.0, 30.0, 40.0],
            share: vec![0.25, 0.5, 0.25, 0.0],
        };
        assert!((fwhm_deg(&tri).unwrap_or(f64::NAN) - 20.0).abs() < 1e-12);
        let (mean, r) =
            circular_mean_deg(&[350.0, 10.0], &[1.0, 1.0]).unwrap_or((f64::NAN, f64::NAN));
        assert!(mean.abs() < 1e-9 || (mean - 360.0).abs() < 1e-9);
        assert!((r - 10f64.to_radians().cos()).abs() < 1e-12);
        assert!(circular_mean_deg(&[0.0, 180.0], &[1.0, 1.0]).is_none());
        let patches: Vec<PatchAngle> = z
            .iter()
            .zip(&a)
            .map(|(&zenith_deg, &area_mm2)| PatchAngle {
                zenith_deg,
                area_mm2,
                azimuth_deg: (zenith_deg < 20.0).then_some(if zenith_deg < 10.0 {
                    350.0
                } else {
                    10.0
                }),
            })
            .collect();
        let s = AngleSummary::of(&patches);
        assert_eq!(s.zenith_share_10deg, h.share);
        assert_eq!(s.mta_deg, mean_tilt_deg(&z, &a));
        assert_eq!(s.fwhm_deg, fwhm_deg(&h));
        // Azimuths 350° (weight 1) and 10° (weights 1 and 2): the weighted circular mean.
        let want = circular_mean_deg(&[350.0, 10.0, 10.0], &[1.0, 1.0, 2.0]);
        assert_eq!(s.azimuth_circular_mean_deg, want.map(|c| c.0));
        assert_eq!(s.azimuth_resultant_length, want.map(|c| c.1));
    }
}
