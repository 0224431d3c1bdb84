//! The light of a measured canopy (the dissertation's §5.3, "Determination of intercepted
//! PPFD, integrated PPFD and ETR of sunlit canopy"): per leaf patch its incidence angle ψ,
//! incident PPFD (eq. 3), effective ETR (eq. 4) and the shadow it casts on a horizontal
//! plane along the beam; then the Monte-Carlo integration: patches drawn at random until
//! their shadows cover a ground area (0.4 m²), PPFD_inci and ETR_eff summed (weighted by
//! each patch's 3D area, so that the sums are fluxes) and normalised to 1 m² of ground,
//! repeated (100 times) per plot and time.
//!
//! Normalised this way, the direct part of the integrated PPFD is exactly the direct PPFD on
//! the horizontal whatever the leaves' angles (the sunlit leaves that shade 1 m² intercept
//! the beam that falls on 1 m²); the diffuse part and ETR_eff, which saturates with light,
//! depend on the angles. Only sunlit patches enter, as in the dissertation ("the remaining
//! leaves were shaded ... we neglected those"): with [`Faces::Upper`] a patch that faces
//! away from the sun is not sunlit. With the sun at or below the horizon no patch casts a
//! shadow; the patches then cover the ground with their horizontal projection and receive
//! diffuse light only.

use phyllo_analysis::groups::{mean, variance};
use phyllo_image::rng::SplitMix64;

use crate::irradiance::{DirectOn, Faces, Ppfd, cos_incidence, incident_ppfd, shadow_area_mm2};
use crate::sun::SunPosition;

/// ETR_max and b of a group (the fitted eq. 1).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EtrCurve {
    /// ETR_max (µmol electrons m⁻² s⁻¹).
    pub etr_max: f64,
    /// b (m² s µmol⁻¹).
    pub b: f64,
}

impl EtrCurve {
    /// ETR_eff at an incident PPFD (eq. 4).
    pub fn at(&self, ppfd: f64) -> f64 {
        self.etr_max * -(-self.b * ppfd).exp_m1()
    }
}

/// One patch under the sun.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LitPatch {
    /// 3D area (mm²).
    pub area_mm2: f64,
    /// cos ψ of the upward normal to the sun.
    pub cos_psi: f64,
    /// ψ (degrees), 0 for a leaf facing the sun.
    pub psi_deg: f64,
    /// Incident PPFD (µmol m⁻² s⁻¹).
    pub ppfd_inci: f64,
    /// Effective ETR (µmol m⁻² s⁻¹); NaN without a curve.
    pub etr_eff: f64,
    /// Shadow on a horizontal plane along the beam (mm²); 0 with the sun down or the patch
    /// not sunlit.
    pub shadow_mm2: f64,
    /// Ground it covers in the integration (mm²): its shadow, or with the sun down its
    /// horizontal projection.
    pub cover_mm2: f64,
    /// Whether it takes part in the integration (sunlit, or the sun down).
    pub sunlit: bool,
}

/// The light on a patch of `area_mm2` with upward unit normal `normal_enu`.
pub fn light_patch(
    area_mm2: f64,
    normal_enu: &[f64; 3],
    sun: &SunPosition,
    ppfd: &Ppfd,
    curve: Option<&EtrCurve>,
    faces: Faces,
    direct_on: DirectOn,
) -> LitPatch {
    let toward = sun.toward_sun_enu();
    let cos_psi = cos_incidence(normal_enu, &toward);
    let ppfd_inci = incident_ppfd(cos_psi, ppfd, sun.zenith_deg, faces, direct_on);
    let shadow = shadow_area_mm2(area_mm2, cos_psi, sun.zenith_deg, faces);
    let (cover, sunlit) = if sun.is_up() {
        (shadow, shadow > 0.0)
    } else {
        (area_mm2 * normal_enu[2].abs(), true)
    };
    LitPatch {
        area_mm2,
        cos_psi,
        psi_deg: cos_psi.clamp(-1.0, 1.0).acos().to_degrees(),
        ppfd_inci,
        etr_eff: curve.map_or(f64::NAN, |c| c.at(ppfd_inci)),
        shadow_mm2: shadow,
        cover_mm2: cover,
        sunlit,
    }
}

/// Settings of the integration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrationParams {
    /// Ground area the drawn patches' shadows must cover (m²). Default 0.4 (the
    /// dissertation's).
    pub ground_m2: f64,
    /// Repetitions of the draw. Default 100 (the dissertation's).
    pub repeats: usize,
    /// Seed of the draws. Default 1.
    pub seed: u64,
}

impl Default for IntegrationParams {
    fn default() -> Self {
        Self {
            ground_m2: 0.4,
            repeats: 100,
            seed: 1,
        }
    }
}

/// What the integration of one set of patches (a plot at a time) gave; values per m² of
/// ground.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Integrated {
    /// Patches given.
    pub patches: usize,
    /// Of them sunlit (taking part).
    pub sunlit: usize,
    /// Mean over the repetitions of the integrated PPFD_inci (µmol m⁻² ground s⁻¹).
    pub ppfd_mean: f64,
    /// Its standard deviation over the repetitions.
    pub ppfd_sd: f64,
    /// Mean of the integrated ETR_eff (µmol electrons m⁻² ground s⁻¹); NaN without a curve.
    pub etr_mean: f64,
    /// Its standard deviation.
    pub etr_sd: f64,
    /// The same integration over every sunlit patch at once (no sampling).
    pub ppfd_all: f64,
    /// ETR over every sunlit patch at once.
    pub etr_all: f64,
    /// Mean patches per draw.
    pub patches_per_draw: f64,
    /// Mean ground covered per draw (m²).
    pub cover_per_draw_m2: f64,
    /// Ground covered by all sunlit patches (m²).
    pub cover_all_m2: f64,
    /// Whether the sunlit patches cover the ground area; if not, every draw takes all of
    /// them and the spread is 0.
    pub reached: bool,
}

fn sums(patches: &[&LitPatch]) -> (f64, f64, f64) {
    patches.iter().fold((0.0, 0.0, 0.0), |(p, e, c), l| {
        (
            p + l.area_mm2 * l.ppfd_inci,
            e + l.area_mm2 * l.etr_eff,
            c + l.cover_mm2,
        )
    })
}

/// The Monte-Carlo integration: per repetition the sunlit patches in a random order, taken
/// until their cover reaches `ground_m2` (the patch that crosses it included), and the
/// area-weighted sums of PPFD_inci and ETR_eff divided by the cover taken (per m² of
/// ground). `stream` separates the draws of different plots and times.
pub fn integrate(patches: &[LitPatch], params: &IntegrationParams, stream: u64) -> Integrated {
    let lit: Vec<&LitPatch> = patches
        .iter()
        .filter(|p| p.sunlit && p.cover_mm2 > 0.0 && p.area_mm2.is_finite() && p.area_mm2 > 0.0)
        .collect();
    let (p_all, e_all, c_all) = sums(&lit);
    let budget_mm2 = params.ground_m2 * 1e6;
    let reached = c_all >= budget_mm2;
    let mut rng = SplitMix64(params.seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let (mut ppfd, mut etr, mut counts, mut covers) = (vec![], vec![], vec![], vec![]);
    let mut order: Vec<usize> = (0..lit.len()).collect();
    for _ in 0..params.repeats.max(1) {
        for i in (1..order.len()).rev() {
            let j = rng.below(i + 1);
            order.swap(i, j);
        }
        let (mut sp, mut se, mut sc, mut n) = (0.0, 0.0, 0.0, 0usize);
        for &i in &order {
            if sc >= budget_mm2 {
                break;
            }
            let l = lit[i];
            sp += l.area_mm2 * l.ppfd_inci;
            se += l.area_mm2 * l.etr_eff;
            sc += l.cover_mm2;
            n += 1;
        }
        if sc > 0.0 {
            ppfd.push(sp / sc);
            etr.push(se / sc);
            counts.push(n as f64);
            covers.push(sc / 1e6);
        }
    }
    let stats = |v: &[f64]| {
        let sd = if v.len() > 1 { variance(v).sqrt() } else { 0.0 };
        (mean(v), sd)
    };
    let (ppfd_mean, ppfd_sd) = stats(&ppfd);
    let (etr_mean, etr_sd) = stats(&etr);
    Integrated {
        patches: patches.len(),
        sunlit: lit.len(),
        ppfd_mean,
        ppfd_sd,
        etr_mean,
        etr_sd,
        ppfd_all: p_all / c_all,
        etr_all: e_all / c_all,
        patches_per_draw: stats(&counts).0,
        cover_per_draw_m2: stats(&covers).0,
        cover_all_m2: c_all / 1e6,
        reached,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;
    use crate::irradiance::normal_enu;

    #[test]
    fn direct_light_per_ground_area_is_the_horizontal_flux() {
        let sun = SunPosition {
            zenith_deg: 50.0,
            geometric_zenith_deg: 50.0,
            azimuth_deg: 120.0,
            delta_t_s: 0.0,
        };
        let ppfd = Ppfd {
            direct_horizontal: 900.0,
            diffuse: 0.0,
        };
        let mut rng = SplitMix64(7);
        let patches: Vec<LitPatch> = (0..4000)
            .map(|_| {
                let n = normal_enu(80.0 * rng.uniform(), 360.0 * rng.uniform());
                light_patch(
                    300.0 + 200.0 * rng.uniform(),
                    &n,
                    &sun,
                    &ppfd,
                    None,
                    Faces::Upper,
                    DirectOn::Beam,
                )
            })
            .collect();
        let r = integrate(&patches, &IntegrationParams::default(), 0);
        assert!(r.reached);
        assert!((r.ppfd_all - 900.0).abs() < 1e-9, "{r:?}");
        assert!((r.ppfd_mean - 900.0).abs() < 1e-9, "{r:?}");
        assert!(r.cover_per_draw_m2 >= 0.4);
    }
}
