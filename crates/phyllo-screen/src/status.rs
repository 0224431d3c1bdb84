//! What the platform is doing (`phyllo screen status`): jobs per type and state, the nodes,
//! the backlog, recent errors, and runtime statistics per job type (count, mean and 95th
//! percentile of the run time of finished jobs).

use serde::Serialize;

use crate::campaign::find;
use crate::db::{Db, Val, now_us};
use crate::error::Result;
use crate::platform::Platform;

/// Jobs of one type in one state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JobCount {
    /// Job type.
    pub job_type: String,
    /// State.
    pub state: String,
    /// How many.
    pub count: i64,
}

/// A worker node.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Node {
    /// Its name.
    pub name: String,
    /// running or stopped.
    pub state: String,
    /// Seconds since its last heartbeat.
    pub heartbeat_age_s: f64,
    /// Jobs it completed.
    pub jobs_done: i64,
    /// The job it runs now.
    pub current_job: Option<i64>,
}

/// Run times of one job type.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Runtime {
    /// Job type.
    pub job_type: String,
    /// Finished jobs.
    pub count: usize,
    /// Mean run time (s).
    pub mean_s: f64,
    /// 95th percentile (s), to the millisecond (rounded down).
    pub p95_s: f64,
}

/// A log line.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogLine {
    /// When (µs since the epoch).
    pub time_us: i64,
    /// Level.
    pub level: String,
    /// Which process.
    pub source: String,
    /// Which job.
    pub job: Option<i64>,
    /// What.
    pub message: String,
}

impl LogLine {
    /// A `logging` row read as `time_us, level, source, job_id, message` ([`LOG_COLUMNS`]).
    pub fn from_row(r: &crate::db::Row) -> Self {
        Self {
            time_us: r.i(0),
            level: r.s(1),
            source: r.s(2),
            job: r.oi(3),
            message: r.s(4),
        }
    }
}

/// The `logging` columns [`LogLine::from_row`] reads.
pub const LOG_COLUMNS: &str = "time_us, level, source, job_id, message";

/// The whole status.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Status {
    /// The campaign it is restricted to.
    pub campaign: Option<String>,
    /// Jobs per type and state.
    pub jobs: Vec<JobCount>,
    /// Waiting jobs (new or error) per type.
    pub backlog: Vec<(String, i64)>,
    /// The nodes.
    pub nodes: Vec<Node>,
    /// Run times per job type.
    pub runtime: Vec<Runtime>,
    /// The latest errors and warnings.
    pub recent: Vec<LogLine>,
}

/// The status, of one campaign or of all.
pub fn status(p: &Platform, campaign: Option<&str>) -> Result<Status> {
    p.block_on(collect(p.db(), campaign))
}

/// [`status`] on the database's async interface (the dashboard's).
pub async fn collect(db: &Db, campaign: Option<&str>) -> Result<Status> {
    let id = match campaign {
        Some(name) => Some(find(db, name).await?.id),
        None => None,
    };
    let (jobs, backlog) = job_counts(db, id).await?;
    Ok(Status {
        campaign: campaign.map(str::to_string),
        jobs,
        backlog,
        nodes: nodes(db).await?,
        runtime: runtime(db, id, None).await?,
        recent: recent(db).await?,
    })
}

fn campaign_filter(id: Option<i64>) -> (&'static str, Vec<Val>) {
    match id {
        Some(id) => (" WHERE campaign_id = $1", vec![id.into()]),
        None => ("", Vec::new()),
    }
}

/// Jobs per type and state, and the waiting ones (new or error) per type, of one campaign
/// (by id) or of all.
pub async fn job_counts(
    db: &Db,
    campaign: Option<i64>,
) -> Result<(Vec<JobCount>, Vec<(String, i64)>)> {
    let (filter, args) = campaign_filter(campaign);
    let jobs = db
        .rows(
            &format!("SELECT job_type, state, COUNT(*) FROM job{filter} GROUP BY job_type, state ORDER BY job_type, state"),
            &args,
        )
        .await?
        .iter()
        .map(|r| JobCount {
            job_type: r.s(0),
            state: r.s(1),
            count: r.i(2),
        })
        .collect::<Vec<_>>();
    let mut backlog: Vec<(String, i64)> = Vec::new();
    for j in jobs
        .iter()
        .filter(|j| j.state == "new" || j.state == "error")
    {
        match backlog.iter_mut().find(|b| b.0 == j.job_type) {
            Some(b) => b.1 += j.count,
            None => backlog.push((j.job_type.clone(), j.count)),
        }
    }
    Ok((jobs, backlog))
}

/// The worker nodes.
pub async fn nodes(db: &Db) -> Result<Vec<Node>> {
    let now = now_us();
    Ok(db
        .rows(
            "SELECT name, state, heartbeat_us, jobs_done, current_job FROM nodes ORDER BY name",
            &[],
        )
        .await?
        .iter()
        .map(|r| Node {
            name: r.s(0),
            state: r.s(1),
            heartbeat_age_s: (now - r.i(2)) as f64 / 1e6,
            jobs_done: r.i(3),
            current_job: r.oi(4),
        })
        .collect())
}

/// Run times of the finished jobs per type: count, mean, and the 95th percentile (the
/// smallest time that at least 95 % of the jobs do not exceed) to the millisecond. The
/// database groups the times by type and whole millisecond (one pass, no sort of the jobs);
/// the percentile is read off that histogram here.
///
/// `since_us`: only the jobs finished since then (µs since the epoch; an index range).
pub async fn runtime(
    db: &Db,
    campaign: Option<i64>,
    since_us: Option<i64>,
) -> Result<Vec<Runtime>> {
    let (filter, mut args) = campaign_filter(campaign);
    let mut done_filter = if filter.is_empty() {
        " WHERE state IN ('done', 'invalid') AND started_us IS NOT NULL".to_string()
    } else {
        format!("{filter} AND state IN ('done', 'invalid') AND started_us IS NOT NULL")
    };
    if let Some(t) = since_us {
        args.push(t.into());
        done_filter += &format!(" AND finished_us >= ${}", args.len());
    }
    let bins = db
        .rows(
            &format!(
                "SELECT job_type, (finished_us - started_us) / 1000, COUNT(*), CAST(SUM(finished_us - started_us) AS DOUBLE PRECISION) \
                 FROM job{done_filter} GROUP BY job_type, (finished_us - started_us) / 1000 ORDER BY 1, 2"
            ),
            &args,
        )
        .await?;
    let mut out: Vec<Runtime> = Vec::new();
    let mut k = 0;
    while k < bins.len() {
        let t = bins[k].s(0);
        let start = k;
        while k < bins.len() && bins[k].s(0) == t {
            k += 1;
        }
        let group = &bins[start..k];
        let n: i64 = group.iter().map(|r| r.i(2)).sum();
        let total_us: f64 = group.iter().map(|r| r.f(3)).sum();
        let rank = ((n as f64 * 0.95).ceil() as i64).clamp(1, n.max(1));
        let mut seen = 0;
        let p95_ms = group
            .iter()
            .find(|r| {
                seen += r.i(2);
                seen >= rank
            })
            .map_or(0, |r| r.i(1));
        out.push(Runtime {
            job_type: t,
            count: n as usize,
            mean_s: total_us / 1e6 / n.max(1) as f64,
            p95_s: p95_ms as f64 / 1e3,
        });
    }
    Ok(out)
}

/// The latest ten errors and warnings.
pub async fn recent(db: &Db) -> Result<Vec<LogLine>> {
    Ok(db
        .rows(
            &format!(
                "SELECT {LOG_COLUMNS} FROM logging WHERE level IN ('error', 'warn') ORDER BY id DESC LIMIT 10"
            ),
            &[],
        )
        .await?
        .iter()
        .map(LogLine::from_row)
        .collect())
}

impl Status {
    /// The status as a few lines of text.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        let mut t = String::new();
        let _ = writeln!(t, "jobs:");
        for j in &self.jobs {
            let _ = writeln!(t, "  {:<12} {:<10} {}", j.job_type, j.state, j.count);
        }
        let backlog: Vec<String> = self
            .backlog
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let _ = writeln!(
            t,
            "backlog: {}",
            if backlog.is_empty() {
                "none".into()
            } else {
                backlog.join(", ")
            }
        );
        let _ = writeln!(t, "nodes:");
        for n in &self.nodes {
            let _ = writeln!(
                t,
                "  {} {} heartbeat {:.1} s ago, {} jobs done{}",
                n.name,
                n.state,
                n.heartbeat_age_s,
                n.jobs_done,
                n.current_job
                    .map_or(String::new(), |j| format!(", running job {j}"))
            );
        }
        let _ = writeln!(t, "run times:");
        for r in &self.runtime {
            let _ = writeln!(
                t,
                "  {:<12} {} jobs, mean {:.3} s, 95th percentile {:.3} s",
                r.job_type, r.count, r.mean_s, r.p95_s
            );
        }
        if !self.recent.is_empty() {
            let _ = writeln!(t, "recent warnings and errors:");
            for l in &self.recent {
                let _ = writeln!(t, "  [{}] {}: {}", l.level, l.source, l.message);
            }
        }
        t.trim_end().to_string()
    }
}
