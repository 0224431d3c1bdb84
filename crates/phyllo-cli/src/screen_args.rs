//! The flags of `phyllo screen …` and `phyllo bench screen`.

use std::path::PathBuf;

use clap::{Args, Subcommand};

/// `phyllo screen …`: the database URL is `sqlite://PATH` (one machine) or
/// `postgres://USER@HOST/DATABASE` (several).
#[derive(Debug, Subcommand)]
pub enum ScreenCommand {
    /// Create (or migrate) the database, write the parameter specification, and record the
    /// data root where images and crops are stored by content.
    Init(ScreenInitArgs),
    /// Campaigns.
    #[command(subcommand)]
    Campaign(CampaignCommand),
    /// Submit a captures table (the format `phyllo discs` reads): each row becomes an
    /// observation and its first job. Rows submitted before are skipped.
    Submit(SubmitArgs),
    /// Run jobs: claims, heartbeats, completes; stops cleanly on SIGTERM/SIGINT.
    Worker(WorkerArgs),
    /// Re-queue jobs whose worker vanished, retire hopeless ones, warn about backlog, silent
    /// nodes and a full data root.
    Watchdog(WatchdogArgs),
    /// Jobs per type and state, nodes, backlog, run times, recent errors.
    Status(StatusArgs),
    /// Write a campaign's observations, growth, statistics and plots (the files of
    /// `phyllo discs`).
    Export(ExportArgs),
    /// Put failed, dead or cancelled jobs back into the queue.
    Retry(JobsArgs),
    /// Cancel jobs that have not finished.
    Cancel(JobsArgs),
    /// Drive the camera and stages of a rig file (or the simulated rig) over its positions,
    /// cycle after cycle, registering each stereo pair; resumes a campaign where it stopped.
    Acquire(AcquireArgs),
    /// Register the image pairs other software writes into a folder (a hot folder).
    Watch(WatchArgs),
    /// Pause acquisition, job processing or both (`core_state`).
    Pause(PauseArgs),
    /// Resume acquisition, job processing or both.
    Resume(PauseArgs),
    /// Serve the web dashboard: campaigns, plate maps, plants, jobs, nodes, runtime
    /// statistics, acquisition; a JSON API under /api/ (OpenAPI at /api/openapi.json).
    /// Binds to 127.0.0.1 unless told otherwise; any other address needs a token
    /// ($PHYLLO_DASHBOARD_OPERATOR_TOKEN, $PHYLLO_DASHBOARD_VIEWER_TOKEN).
    Serve(ServeArgs),
}

/// `phyllo screen serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// Address and port to listen on (port 0: any free port, printed at start).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: String,
    /// The data root (where the images are), when this machine mounts it elsewhere than
    /// the database records.
    #[arg(long)]
    pub data: Option<String>,
}

/// `phyllo screen acquire`.
#[derive(Debug, Args)]
pub struct AcquireArgs {
    /// Database URL: sqlite://PATH or postgres://USER@HOST/DATABASE.
    #[arg(long, required_unless_present = "plan")]
    pub db: Option<String>,
    /// The campaign (created with `phyllo screen campaign create`).
    #[arg(long, required_unless_present = "plan")]
    pub campaign: Option<String>,
    /// The rig file (TOML): devices, stage axes, baseline, positions, cycle time.
    #[arg(long)]
    pub rig: PathBuf,
    /// Where the images go (each campaign in a folder of its own). Default: `acquired/`
    /// in the data root.
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Stop after this many cycles of the campaign.
    #[arg(long)]
    pub cycles: Option<u64>,
    /// Stop when the campaign is this many hours old.
    #[arg(long)]
    pub hours: Option<f64>,
    /// Print the travel time of one cycle in each position order and exit; nothing moves.
    #[arg(long)]
    pub plan: bool,
}

/// `phyllo screen watch`.
#[derive(Debug, Args)]
pub struct WatchArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// The folder.
    pub dir: PathBuf,
    /// File names relative to the folder, with the fields {plate}, {well}, {image} (1/2,
    /// first/second, left/right), {time_h} or {timestamp}, and optionally {capture}; e.g.
    /// "{plate}_{well}_{time_h}h_{image}.png".
    #[arg(long)]
    pub pattern: String,
    /// The campaign's start for {timestamp} (YYYYMMDDTHHMMSS, UTC).
    #[arg(long)]
    pub start: Option<String>,
    /// Seconds between scans. Default 2.
    #[arg(long, default_value_t = 2.0)]
    pub interval_s: f64,
    /// Seconds a file's size and time must stay unchanged. Default 2.
    #[arg(long, default_value_t = 2.0)]
    pub settle_s: f64,
    /// Register what is complete now, then exit.
    #[arg(long)]
    pub once: bool,
}

/// `phyllo screen pause|resume`.
#[derive(Debug, Args)]
pub struct PauseArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// acquisition, processing or all. Default all.
    #[arg(default_value = "all")]
    pub what: String,
}

/// The database a `phyllo screen` command works on.
#[derive(Debug, Args)]
pub struct DbArg {
    /// Database URL: sqlite://PATH or postgres://USER@HOST/DATABASE.
    #[arg(long)]
    pub db: String,
}

/// `phyllo screen init`.
#[derive(Debug, Args)]
pub struct ScreenInitArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// Where images and crops are stored by content, shared by the nodes: a folder (the data
    /// root), or an S3-compatible bucket as s3://BUCKET/PREFIX (endpoint and credentials from
    /// AWS_ENDPOINT_URL, AWS_REGION, AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY; AWS_ALLOW_HTTP=true
    /// for a plain-HTTP endpoint).
    #[arg(long)]
    pub data: String,
    /// Platform settings (TOML: lease_s, max_attempts, max_rescues, backoff_s, backlog_warn,
    /// heartbeat_warn_s, min_free_mb, notify_webhook, notify_smtp, notify_from, notify_to).
    #[arg(long)]
    pub settings: Option<PathBuf>,
}

/// `phyllo screen campaign …`.
#[derive(Debug, Subcommand)]
pub enum CampaignCommand {
    /// Create a campaign from a plate layout, a leaf-disc profile and rules.
    Create(CampaignCreateArgs),
}

/// `phyllo screen campaign create`.
#[derive(Debug, Args)]
pub struct CampaignCreateArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// Its unique name.
    #[arg(long)]
    pub name: String,
    /// Plate layout CSV: plate,well,treatment,genotype,leaf,position.
    #[arg(long)]
    pub layout: PathBuf,
    /// Leaf-disc profile (TOML, as `phyllo discs --config`). Default: the dissertation's.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Workflow rules (TOML). Default: register → segment → reconstruct → cycle statistics
    /// and RGR.
    #[arg(long)]
    pub rules: Option<PathBuf>,
}

/// `phyllo screen submit`.
#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Captures CSV: capture,time_h,plate,well,first,second[,first_reference,second_reference].
    pub captures: PathBuf,
}

/// `phyllo screen worker`.
#[derive(Debug, Args)]
pub struct WorkerArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// This node's name. Default: HOST-PID.
    #[arg(long)]
    pub node: Option<String>,
    /// Jobs run in parallel. Default 1.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Job types to take, comma-separated. Default: all.
    #[arg(long, value_delimiter = ',')]
    pub types: Vec<String>,
    /// Exit once no job of these types waits or runs anywhere.
    #[arg(long)]
    pub exit_when_idle: bool,
    /// The data location as this node sees it (a folder or s3://BUCKET/PREFIX). Default: the
    /// one `init` recorded.
    #[arg(long)]
    pub data: Option<String>,
}

/// `phyllo screen watchdog`.
#[derive(Debug, Args)]
pub struct WatchdogArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// Seconds between rounds. Default 5.
    #[arg(long, default_value_t = 5.0)]
    pub interval_s: f64,
    /// One round, then exit.
    #[arg(long)]
    pub once: bool,
}

/// `phyllo screen status`.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// Only this campaign's jobs.
    #[arg(long)]
    pub campaign: Option<String>,
}

/// `phyllo screen export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// The campaign.
    #[arg(long)]
    pub campaign: String,
    /// Output folder: observations.csv, growth.csv, statistics.json, statistics.md, plots.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// `phyllo screen retry|cancel`.
#[derive(Debug, Args)]
pub struct JobsArgs {
    /// The database.
    #[command(flatten)]
    pub db: DbArg,
    /// Job ids.
    #[arg(required = true)]
    pub jobs: Vec<i64>,
}

/// `phyllo bench screen`.
#[derive(Debug, Args)]
pub struct BenchScreenArgs {
    /// The database (initialised with `phyllo screen init`).
    #[command(flatten)]
    pub db: DbArg,
    /// Artificial job type (Table S3): empty, cpubound, mixed, iobound.
    #[arg(long = "type", default_value = "empty")]
    pub job_type: String,
    /// Jobs per run. Default 200.
    #[arg(long, default_value_t = 200)]
    pub jobs: usize,
    /// Worker processes per run, comma-separated. Default 1,2.
    #[arg(long, value_delimiter = ',', default_values_t = [1, 2])]
    pub workers: Vec<usize>,
    /// cpubound/mixed: SHA-256 rounds over 64 KiB per job. Default 2000.
    #[arg(long, default_value_t = 2000)]
    pub rounds: usize,
    /// mixed/iobound: MiB written per job. Default 10.
    #[arg(long, default_value_t = 10.0)]
    pub mb: f64,
    /// Run each worker as a node of its own: in a Linux network namespace that reaches the
    /// PostgreSQL server over a veth link (needs root and iproute2).
    #[arg(long)]
    pub netns: bool,
}

/// `phyllo bench dashboard`.
#[derive(Debug, Args)]
pub struct BenchDashboardArgs {
    /// The database to create (an existing one of this URL is deleted first).
    #[command(flatten)]
    pub db: DbArg,
    /// Observations of the generated campaign (whole captures of 384 wells). Default 100000.
    #[arg(long, default_value_t = 100_000)]
    pub observations: usize,
    /// Fetches of each page. Default 20.
    #[arg(long, default_value_t = 20)]
    pub repeats: usize,
}
