//! `phyllo-screen`: the screening platform of GROWSCREEN 3D (Biskup 2009, Appendix S1) — a
//! database that holds campaigns, configurations, plants, observations, jobs and results;
//! workflow rules that turn each finished step into the next jobs; workers on one or several
//! machines that claim and run the jobs; a watchdog that re-queues the jobs of vanished
//! workers and warns about backlog, silent nodes and full disks. Bulk images live in a blob
//! store by content hash. It is the only crate besides the command with a database or an
//! async runtime; every job calls the `phyllo` facade's workflows.
//!
//! Modules:
//! - [`db`]: the two backends (SQLite, PostgreSQL) behind one small interface.
//! - [`schema`]: versioned migrations and the schema check at every start.
//! - [`spec`]: `config_spec`, every parameter's type, unit, default, range and source.
//! - [`platform`]: one connection ([`Platform`]): database, blob store, settings.
//! - [`blob`]: content-addressed bulk data ([`blob::BlobStore`], [`blob::LocalStore`]);
//!   [`s3`]: the S3-compatible store.
//! - [`campaign`]: create campaigns, submit captures, build and export the campaign's tables.
//! - [`queue`]: the job table's state machine: claims, leases, fencing, retries, rescue.
//! - [`rules`]: state-based and code-based workflow rules.
//! - [`jobs`]: the job types.
//! - [`worker`]: the worker process; [`watchdog`]: the watchdog process.
//! - [`dashboard`]: the web dashboard (`phyllo screen serve`): pages, JSON API, events.
//! - [`status`]: what the platform is doing; [`bench`]: the scalability benchmark, whose
//!   workers can run as nodes of their own in network namespaces ([`netns`]).
//! - [`acquire`]: the acquisition process (devices, rig file, position order, simulated rig,
//!   hot-folder ingest, a GRBL stage driver).
//! - `error`: [`ScreenError`].
//!
//! ```no_run
//! use phyllo_screen::{Platform, campaign};
//!
//! let p = Platform::init("sqlite:///data/screen.db", "/data/blobs", None)?;
//! campaign::create(&p, &campaign::NewCampaign {
//!     name: "glyphosate-1".into(),
//!     layout: "plate.csv".into(),
//!     config: Some("discs.toml".into()),
//!     rules: None,
//! })?;
//! campaign::submit(&p, "glyphosate-1", "captures.csv".as_ref())?;
//! # Ok::<(), phyllo_screen::ScreenError>(())
//! ```

pub mod acquire;
pub mod bench;
pub mod blob;
pub mod campaign;
pub mod dashboard;
pub mod db;
mod error;
pub mod jobs;
pub mod netns;
pub mod platform;
pub mod queue;
pub mod rules;
pub mod s3;
pub mod schema;
pub mod spec;
pub mod status;
pub mod watchdog;
pub mod worker;

pub use error::{Result, ScreenError};
pub use platform::{Platform, PlatformSettings};
