//! The canopy light model (Biskup 2009, §5.3; `phyllo light`), on `phyllo-light`:
//!
//! - [`fit`]: `phyllo light fit`, light-response curves of ETR (eq. 1) and NPQ (eq. 2) per
//!   group and plot, Wald tests between groups, the block ANOVA over plots;
//! - [`canopy`]: `phyllo light canopy`, incident PPFD (eq. 3) and effective ETR (eq. 4) of
//!   measured leaf patches integrated over the sunlit canopy per m² of ground;
//! - [`tables`]: the fluorescence, capture-time and light tables;
//! - [`sun`]: the sun's position at a site and time (`phyllo light sun`).
//!
//! docs/light.md explains the model, its inputs and units, and its assumptions.

pub mod canopy;
pub mod fit;
pub mod tables;

pub use phyllo_light::sun::{Site, SunPosition};

use crate::error::Result;

/// The sun's position at `site` and `time` (ISO 8601 with its UTC offset); ΔT estimated
/// unless given.
pub fn sun(site: &Site, time: &str, delta_t_s: Option<f64>) -> Result<SunPosition> {
    let t = phyllo_light::time::ZonedTime::parse(time)?;
    Ok(phyllo_light::sun::sun_position(site, &t, delta_t_s)?)
}
