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
    /// 95th percentile (s).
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
    {
        let (filter, args): (&str, Vec<Val>) = match campaign {
            Some(name) => (
                " WHERE campaign_id = $1",
                vec![find(db, name).await?.id.into()],
            ),
            None => ("", Vec::new()),
        };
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
        let now = now_us();
        let nodes = db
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
            .collect();
        let done_filter = if filter.is_empty() {
            " WHERE state IN ('done', 'invalid') AND started_us IS NOT NULL".to_string()
        } else {
            format!("{filter} AND state IN ('done', 'invalid') AND started_us IS NOT NULL")
        };
        let times = db
            .rows(
                &format!("SELECT job_type, finished_us - started_us FROM job{done_filter} ORDER BY job_type"),
                &args,
            )
            .await?;
        let mut runtime: Vec<Runtime> = Vec::new();
        let mut k = 0;
        while k < times.len() {
            let t = times[k].s(0);
            let mut v: Vec<f64> = Vec::new();
            while k < times.len() && times[k].s(0) == t {
                v.push(times[k].i(1) as f64 / 1e6);
                k += 1;
            }
            v.sort_by(f64::total_cmp);
            let n = v.len();
            runtime.push(Runtime {
                job_type: t,
                count: n,
                mean_s: v.iter().sum::<f64>() / n.max(1) as f64,
                p95_s: v[((n as f64 * 0.95).ceil() as usize).clamp(1, n) - 1],
            });
        }
        let recent = db
            .rows(
                "SELECT time_us, level, source, job_id, message FROM logging WHERE level IN ('error', 'warn') \
                 ORDER BY id DESC LIMIT 10",
                &[],
            )
            .await?
            .iter()
            .map(|r| LogLine {
                time_us: r.i(0),
                level: r.s(1),
                source: r.s(2),
                job: r.oi(3),
                message: r.s(4),
            })
            .collect();
        Ok(Status {
            campaign: campaign.map(str::to_string),
            jobs,
            backlog,
            nodes,
            runtime,
            recent,
        })
    }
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
