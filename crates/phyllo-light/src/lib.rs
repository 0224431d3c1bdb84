//! `phyllo-light`: the canopy light model of the dissertation's §5.3 (Rascher et al.,
//! soybean at SoyFACE), which combines the stereo leaf angles with chlorophyll-fluorescence
//! light-response curves.
//!
//! - [`time`]: times with their UTC offset.
//! - [`sun`]: the sun's topocentric zenith and azimuth (NREL SPA, with refraction).
//! - [`irradiance`]: incidence angle ψ of a patch, incident PPFD (eq. 3), shadows, the
//!   Erbs split of global light into direct and diffuse.
//! - [`fit`]: light-response fits of ETR (eq. 1) and NPQ (the Hill function, eq. 2) by
//!   Levenberg–Marquardt, with standard errors, and the Wald test between groups.
//! - [`canopy`]: effective ETR per patch (eq. 4) and the Monte-Carlo integration of incident
//!   PPFD and ETR over the sunlit canopy, per m² of ground.
//! - [`stats`]: mean ± SE, 95 % intervals and the randomised-complete-block ANOVA of
//!   Table 1.

pub mod canopy;
pub mod error;
pub mod fit;
pub mod irradiance;
pub mod stats;
pub mod sun;
pub mod time;

pub use error::{LightError, Result};
