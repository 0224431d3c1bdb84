//! The sun's position: topocentric zenith and azimuth by the NREL Solar Position Algorithm
//! (Reda & Andreas 2004, NREL/TP-560-34302), with the atmospheric refraction of its §3.14,
//! as the `solar-positioning` crate implements it. That implementation is checked here
//! against pvlib's `nrel_numpy` for 1,000 random sites and times from 1950 to 2050
//! (`tests/sun_pvlib.rs`).
//!
//! Azimuth runs clockwise from north (east = 90°), as the leaf azimuths do (DESIGN.md §3).

use solar_positioning::time::JulianDate;
use solar_positioning::{Location, RefractionCorrection, SolarPositions};

use crate::error::{LightError, Result};
use crate::time::ZonedTime;

/// Where the canopy stands.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Site {
    /// Latitude (degrees, north positive), within ±90°.
    pub latitude_deg: f64,
    /// Longitude (degrees, east positive), within ±180°.
    pub longitude_deg: f64,
    /// Elevation above sea level (m).
    pub elevation_m: f64,
    /// Mean air pressure (hPa), for the refraction; NaN (or left out of a settings file):
    /// the standard atmosphere at the elevation.
    #[serde(default = "unset")]
    pub pressure_hpa: f64,
    /// Mean air temperature (°C), for the refraction; NaN (or left out): 12 °C.
    #[serde(default = "unset")]
    pub temperature_c: f64,
}

fn unset() -> f64 {
    f64::NAN
}

/// The pressure of the standard atmosphere at an elevation (hPa; ICAO, as pvlib's
/// `alt2pres`).
pub fn standard_pressure_hpa(elevation_m: f64) -> f64 {
    1013.25 * (1.0 - 2.255_77e-5 * elevation_m).powf(5.255_88)
}

impl Site {
    /// A site with the standard atmosphere's pressure at its elevation and 12 °C (pvlib's
    /// default), checked.
    pub fn new(latitude_deg: f64, longitude_deg: f64, elevation_m: f64) -> Result<Self> {
        let s = Self {
            latitude_deg,
            longitude_deg,
            elevation_m,
            pressure_hpa: standard_pressure_hpa(elevation_m),
            temperature_c: 12.0,
        };
        s.validate()?;
        Ok(s)
    }

    /// The site with an unset pressure or temperature filled in.
    pub fn resolved(&self) -> Self {
        Self {
            pressure_hpa: if self.pressure_hpa.is_nan() {
                standard_pressure_hpa(self.elevation_m)
            } else {
                self.pressure_hpa
            },
            temperature_c: if self.temperature_c.is_nan() {
                12.0
            } else {
                self.temperature_c
            },
            ..*self
        }
    }

    /// Checks the ranges: latitude within ±90°, longitude within ±180°, elevation −500 to
    /// 9,000 m, pressure 1 to 2,000 hPa, temperature −90 to 60 °C (unset ones as
    /// [`Site::resolved`] fills them in).
    pub fn validate(&self) -> Result<()> {
        let site = self.resolved();
        site.validate_resolved()
    }

    fn validate_resolved(&self) -> Result<()> {
        let check = |field: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(LightError::invalid(
                    field,
                    format!("{v} is outside {lo} to {hi} {unit}"),
                ))
            }
        };
        check("site latitude", self.latitude_deg, -90.0, 90.0, "degrees")?;
        check(
            "site longitude",
            self.longitude_deg,
            -180.0,
            180.0,
            "degrees",
        )?;
        check("site elevation", self.elevation_m, -500.0, 9000.0, "m")?;
        check("site pressure", self.pressure_hpa, 1.0, 2000.0, "hPa")?;
        check("site temperature", self.temperature_c, -90.0, 60.0, "°C")
    }
}

/// Where the sun stands, seen from a site.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SunPosition {
    /// Apparent (refracted) topocentric zenith angle (degrees, 0 overhead, 90 at the
    /// horizon, up to 180).
    pub zenith_deg: f64,
    /// The zenith angle without refraction (degrees).
    pub geometric_zenith_deg: f64,
    /// Topocentric azimuth (degrees clockwise from north, [0, 360)).
    pub azimuth_deg: f64,
    /// ΔT = TT − UT used (s).
    pub delta_t_s: f64,
}

impl SunPosition {
    /// The apparent elevation above the horizon (degrees).
    pub fn elevation_deg(&self) -> f64 {
        90.0 - self.zenith_deg
    }

    /// Whether the sun's centre is above the horizon (apparent).
    pub fn is_up(&self) -> bool {
        self.zenith_deg < 90.0
    }

    /// The unit vector toward the sun in the east, north, up frame.
    pub fn toward_sun_enu(&self) -> [f64; 3] {
        let (z, a) = (self.zenith_deg.to_radians(), self.azimuth_deg.to_radians());
        [z.sin() * a.sin(), z.sin() * a.cos(), z.cos()]
    }
}

/// ΔT (s) for a time: the Espenak & Meeus polynomials (with the `solar-positioning` crate's
/// fits after 2015).
pub fn estimated_delta_t_s(time: &ZonedTime) -> Result<f64> {
    solar_positioning::delta_t::estimate(time.decimal_year())
        .map_err(|e| LightError::invalid("delta T", e.to_string()))
}

/// The sun's position at `site` and `time`; `delta_t_s` None estimates ΔT.
pub fn sun_position(site: &Site, time: &ZonedTime, delta_t_s: Option<f64>) -> Result<SunPosition> {
    site.validate()?;
    let site = &site.resolved();
    let delta_t = match delta_t_s {
        Some(d) if d.is_finite() => d,
        Some(d) => return Err(LightError::invalid("delta T", format!("{d} is not finite"))),
        None => estimated_delta_t_s(time)?,
    };
    let jd = JulianDate::new(time.julian_date(), delta_t)
        .map_err(|e| LightError::invalid("time", e.to_string()))?;
    let location = Location {
        latitude: site.latitude_deg,
        longitude: site.longitude_deg,
    };
    let refraction = RefractionCorrection::new(site.pressure_hpa, site.temperature_c)
        .map_err(|e| LightError::invalid("site pressure or temperature", e.to_string()))?;
    let spa = SolarPositions::new();
    let prepared = spa
        .for_time_from_julian(jd)
        .map_err(|e| LightError::invalid("time", e.to_string()))?;
    let apparent = prepared
        .at(location, site.elevation_m, Some(refraction))
        .map_err(|e| LightError::invalid("site", e.to_string()))?;
    let geometric = prepared
        .at(location, site.elevation_m, None)
        .map_err(|e| LightError::invalid("site", e.to_string()))?;
    Ok(SunPosition {
        zenith_deg: apparent.zenith_angle(),
        geometric_zenith_deg: geometric.zenith_angle(),
        azimuth_deg: apparent.azimuth(),
        delta_t_s: delta_t,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn noon_at_urbana_in_july_is_high_in_the_south() {
        // Solar noon at 88.24° W on 1 August 2006 is near 12:59 CDT (mean noon 12:53 plus the
        // equation of time, 6.3 min); the sun stands about
        // 90 − (40.04 − 18.0) = 68° high.
        let site = Site::new(40.04, -88.24, 220.0).unwrap();
        let t = ZonedTime::parse("2006-08-01T12:59:00-05:00").unwrap();
        let s = sun_position(&site, &t, None).unwrap();
        assert!((s.elevation_deg() - 68.0).abs() < 0.8, "{s:?}");
        assert!((s.azimuth_deg - 180.0).abs() < 1.5, "{s:?}");
        let v = s.toward_sun_enu();
        assert!(v[1] < 0.0 && v[2] > 0.9);
        assert!(
            Site::new(91.0, 0.0, 0.0)
                .unwrap_err()
                .to_string()
                .contains("latitude")
        );
    }
}
