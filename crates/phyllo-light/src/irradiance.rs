//! Light on a leaf: its incidence angle ψ to the sun, the incident PPFD of the
//! dissertation's eq. 3, the shadow it casts, and the split of global light into direct and
//! diffuse (Erbs et al. 1982).
//!
//! **Direct light on the horizontal or normal to the beam.** The dissertation's eq. 3,
//! PPFD_inci = cos ψ · PPFD_dir + PPFD_diff, takes PPFD_dir "on a horizontal surface". The
//! flux on a surface at incidence ψ is cos ψ times the flux through a surface *normal to the
//! beam*, which is the horizontal value divided by cos θ_z (θ_z the sun's zenith angle). phyllo
//! converts: given horizontal direct PPFD it uses PPFD_dir,n = PPFD_dir,h / cos θ_z, so a
//! horizontal leaf receives exactly PPFD_dir,h. [`DirectOn::LiteralEq3`] keeps the
//! dissertation's formula as printed (cos ψ times the horizontal value), which understates
//! the direct light by the factor cos θ_z.
//!
//! **Which face.** A stereo plane has no front and back: phyllo folds every normal upward
//! (zenith 0–90°, DESIGN.md §3), and the face seen from above is taken as the upper side.
//! [`Faces::Upper`] (the default) lets only that face receive direct light: a patch whose
//! upward normal points away from the sun (cos ψ < 0, a steep leaf with the sun behind it)
//! gets diffuse light only, and casts no shadow in the integration, as if shaded by the
//! leaves in front of it. [`Faces::Both`] lets either face receive the beam (|cos ψ|), as a
//! thin leaf lit from below does.

use crate::error::{LightError, Result};

/// Which face of a leaf patch receives direct light.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Faces {
    /// The upper face only (the face seen by a camera above the canopy).
    #[default]
    Upper,
    /// Either face.
    Both,
}

/// How a direct PPFD on the horizontal is applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DirectOn {
    /// Converted to the flux normal to the beam (divided by cos θ_z), then times cos ψ.
    #[default]
    Beam,
    /// The dissertation's eq. 3 as printed: cos ψ times the horizontal value.
    LiteralEq3,
}

/// The upward unit normal (east, north, up) of a patch of zenith φ and azimuth α (degrees,
/// clockwise from north); the azimuth is that of the normal's horizontal part.
pub fn normal_enu(zenith_deg: f64, azimuth_deg: f64) -> [f64; 3] {
    let (z, a) = (zenith_deg.to_radians(), azimuth_deg.to_radians());
    [z.sin() * a.sin(), z.sin() * a.cos(), z.cos()]
}

/// cos ψ: the cosine of the angle between a unit normal and the unit vector toward the sun
/// (1 for a leaf facing the sun, negative for one facing away).
pub fn cos_incidence(normal: &[f64; 3], toward_sun: &[f64; 3]) -> f64 {
    normal[0] * toward_sun[0] + normal[1] * toward_sun[1] + normal[2] * toward_sun[2]
}

/// The cosine that receives the beam for `faces`: max(cos ψ, 0) for the upper face, |cos ψ|
/// for both.
pub fn lit_cosine(cos_psi: f64, faces: Faces) -> f64 {
    match faces {
        Faces::Upper => cos_psi.max(0.0),
        Faces::Both => cos_psi.abs(),
    }
}

/// Direct and diffuse PPFD at one time (µmol m⁻² s⁻¹).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Ppfd {
    /// Direct PPFD on a horizontal surface.
    pub direct_horizontal: f64,
    /// Diffuse PPFD on a horizontal surface.
    pub diffuse: f64,
}

impl Ppfd {
    /// From the direct flux normal to the beam and the sun's zenith angle.
    pub fn from_normal(direct_normal: f64, diffuse: f64, sun_zenith_deg: f64) -> Self {
        Self {
            direct_horizontal: direct_normal * sun_zenith_deg.to_radians().cos().max(0.0),
            diffuse,
        }
    }

    /// The direct flux through a surface normal to the beam; 0 with the sun at or below the
    /// horizon, and bounded near it by taking cos θ_z at least 0.01 (θ_z ≤ 89.4°).
    pub fn direct_normal(&self, sun_zenith_deg: f64) -> f64 {
        let c = sun_zenith_deg.to_radians().cos();
        if c <= 0.0 {
            0.0
        } else {
            self.direct_horizontal / c.max(0.01)
        }
    }
}

/// PPFD_inci of a patch (the dissertation's eq. 3, with the conversion of [`DirectOn`]).
pub fn incident_ppfd(
    cos_psi: f64,
    ppfd: &Ppfd,
    sun_zenith_deg: f64,
    faces: Faces,
    direct_on: DirectOn,
) -> f64 {
    let lit = lit_cosine(cos_psi, faces);
    let direct = match direct_on {
        DirectOn::Beam => ppfd.direct_normal(sun_zenith_deg),
        DirectOn::LiteralEq3 if sun_zenith_deg < 90.0 => ppfd.direct_horizontal,
        DirectOn::LiteralEq3 => 0.0,
    };
    lit * direct + ppfd.diffuse
}

/// The area of the shadow a planar patch of `area_mm2` casts on a horizontal plane along the
/// beam (mm²): A · lit cos ψ / cos θ_z, with cos θ_z at least 0.01. With the sun at or below
/// the horizon there is no shadow; [`crate::canopy`] then uses the horizontal projection.
pub fn shadow_area_mm2(area_mm2: f64, cos_psi: f64, sun_zenith_deg: f64, faces: Faces) -> f64 {
    let c = sun_zenith_deg.to_radians().cos();
    if c <= 0.0 {
        return 0.0;
    }
    area_mm2 * lit_cosine(cos_psi, faces) / c.max(0.01)
}

/// The extraterrestrial irradiance on a surface normal to the sun's rays (W m⁻²) on a day
/// of the year, by Spencer's (1971) Fourier series for the Earth–Sun distance in the day
/// angle 2π (day − 1) / 365, with a solar constant of 1366.1 W m⁻² (Gueymard 2004; pvlib's
/// defaults).
pub fn extraterrestrial_w_m2(day_of_year: u32) -> f64 {
    let b = 2.0 * std::f64::consts::PI * (f64::from(day_of_year) - 1.0) / 365.0;
    1366.1
        * (1.00011
            + 0.034221 * b.cos()
            + 0.00128 * b.sin()
            + 0.000719 * (2.0 * b).cos()
            + 0.000077 * (2.0 * b).sin())
}

/// Global horizontal irradiance split into direct and diffuse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErbsSplit {
    /// Clearness index k_t = GHI / (E₀ cos θ_z).
    pub kt: f64,
    /// Diffuse horizontal (same unit as the global).
    pub diffuse_horizontal: f64,
    /// Direct normal to the beam (same unit).
    pub direct_normal: f64,
}

/// The Erbs, Klein & Duffie (1982) diffuse fraction of global irradiance: k_d = 1 − 0.09 k_t
/// (k_t ≤ 0.22), 0.9511 − 0.1604 k_t + 4.388 k_t² − 16.638 k_t³ + 12.336 k_t⁴ (≤ 0.80), 0.165
/// above. k_t uses cos θ_z at least 0.065 and is clipped to [0, 1]; beyond θ_z = 87° (or
/// where the split would give a negative direct part) all light is diffuse (pvlib's `erbs`
/// conventions, so that both agree).
pub fn erbs(ghi_w_m2: f64, sun_zenith_deg: f64, day_of_year: u32) -> ErbsSplit {
    let cos_z = sun_zenith_deg.to_radians().cos();
    let e0 = extraterrestrial_w_m2(day_of_year);
    let kt = (ghi_w_m2 / (e0 * cos_z.max(0.065))).clamp(0.0, 1.0);
    let kd = if kt <= 0.22 {
        1.0 - 0.09 * kt
    } else if kt <= 0.8 {
        0.9511 - 0.1604 * kt + 4.388 * kt.powi(2) - 16.638 * kt.powi(3) + 12.336 * kt.powi(4)
    } else {
        0.165
    };
    let diffuse = kd * ghi_w_m2;
    let direct = (ghi_w_m2 - diffuse) / cos_z;
    if sun_zenith_deg > 87.0 || ghi_w_m2 < 0.0 || direct.is_nan() || direct < 0.0 {
        return ErbsSplit {
            kt,
            diffuse_horizontal: ghi_w_m2,
            direct_normal: 0.0,
        };
    }
    ErbsSplit {
        kt,
        diffuse_horizontal: diffuse,
        direct_normal: direct,
    }
}

/// PPFD per W m⁻² of global shortwave irradiance in daylight (µmol J⁻¹): the PAR share of
/// global radiation, about 0.46 (McCree 1972; Meek et al. 1984), times 4.57 µmol J⁻¹ for
/// sunlight's PAR (McCree 1972; Thimijan & Heins 1983).
pub const PPFD_PER_W_M2: f64 = 0.46 * 4.57;

/// Direct and diffuse PPFD from a global PPFD by [`erbs`] (the PPFD converted to global
/// shortwave W m⁻² with `ppfd_per_w_m2` for the clearness index; the diffuse fraction is
/// applied to the PPFD itself).
pub fn split_global_ppfd(
    global_ppfd: f64,
    sun_zenith_deg: f64,
    day_of_year: u32,
    ppfd_per_w_m2: f64,
) -> Result<Ppfd> {
    if !(global_ppfd.is_finite() && global_ppfd >= 0.0) {
        return Err(LightError::invalid(
            "global PPFD",
            format!("{global_ppfd} is not a non-negative number"),
        ));
    }
    if !(ppfd_per_w_m2.is_finite() && ppfd_per_w_m2 > 0.0) {
        return Err(LightError::invalid("ppfd_per_w_m2", "must be positive"));
    }
    let s = erbs(global_ppfd / ppfd_per_w_m2, sun_zenith_deg, day_of_year);
    let scale = ppfd_per_w_m2;
    let direct_normal = s.direct_normal * scale;
    Ok(Ppfd::from_normal(
        direct_normal,
        s.diffuse_horizontal * scale,
        sun_zenith_deg,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_horizontal_leaf_receives_the_horizontal_fluxes() {
        let p = Ppfd {
            direct_horizontal: 1200.0,
            diffuse: 300.0,
        };
        let sun = [0.0, -0.5f64.sqrt(), 0.5f64.sqrt()]; // 45° zenith, from the south.
        let up = normal_enu(0.0, 0.0);
        let c = cos_incidence(&up, &sun);
        let z = 45.0;
        assert!((incident_ppfd(c, &p, z, Faces::Upper, DirectOn::Beam) - 1500.0).abs() < 1e-9);
        // The literal eq. 3 gives cos θ_z of the direct part.
        let lit = incident_ppfd(c, &p, z, Faces::Upper, DirectOn::LiteralEq3);
        assert!((lit - (1200.0 * 0.5f64.sqrt() + 300.0)).abs() < 1e-9);
        // A leaf facing the sun gets the beam: 1200/cos 45°.
        let facing = normal_enu(45.0, 180.0);
        let c = cos_incidence(&facing, &sun);
        assert!((c - 1.0).abs() < 1e-12);
        assert!(
            (incident_ppfd(c, &p, z, Faces::Upper, DirectOn::Beam)
                - (1200.0 * 2f64.sqrt() + 300.0))
                .abs()
                < 1e-9
        );
        // Facing away at 80°: no beam on its upper face, the beam on its lower face.
        let away = normal_enu(80.0, 0.0);
        let c = cos_incidence(&away, &sun);
        assert!(c < 0.0);
        assert_eq!(incident_ppfd(c, &p, z, Faces::Upper, DirectOn::Beam), 300.0);
        assert!(incident_ppfd(c, &p, z, Faces::Both, DirectOn::Beam) > 300.0);
        assert_eq!(shadow_area_mm2(100.0, c, z, Faces::Upper), 0.0);
        // A horizontal leaf's shadow is its own area whatever the sun.
        assert!(
            (shadow_area_mm2(100.0, cos_incidence(&up, &sun), z, Faces::Upper) - 100.0).abs()
                < 1e-9
        );
    }
}
