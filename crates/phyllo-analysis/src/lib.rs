//! `phyllo-analysis`: what leaf angles say, as numbers. So far:
//!
//! - [`angles`]: area-weighted zenith and azimuth histograms, mean tilt angle (MTA), the
//!   FWHM of the zenith distribution, the circular mean azimuth and mean resultant length
//!   (Batschelet 1981), and [`angles::AngleSummary`], all of them for a set of patches.
//! - [`ks`]: the two-sample Kolmogorov–Smirnov test, D and its exact P (lattice paths, as
//!   scipy's `ks_2samp(method="exact")`) or the asymptotic P for large samples.
//! - [`series`]: running means over a time window and the dominant period of an unevenly
//!   sampled series (Lomb–Scargle periodogram).
//! - [`growth`]: relative growth rates, their running means and night periods.
//! - [`groups`]: outlier removal, one-way ANOVA, Levene's test, pairwise t tests with Holm's
//!   correction, coefficients of variation.
//! - [`resample`]: the Monte-Carlo resampling of patches to a fixed leaf area (Biskup 2009, §5.3).
//! - [`special`]: log-gamma, the incomplete beta function, F and t tails.

pub mod angles;
pub mod groups;
pub mod growth;
pub mod ks;
pub mod resample;
pub mod series;
pub mod special;
