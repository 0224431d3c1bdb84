//! What the operations pages show: the job queue, the runtime statistics, the acquisition.

use serde::Serialize;

use super::{JOB_COLUMNS, JobBrief, LatestImage, Result, core_value, job_brief, latest_images};
use crate::dashboard::DashError;
use crate::db::{Db, Val, now_us};
use crate::status;

/// A failed job with its log lines.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FailedJob {
    /// The job.
    pub job: JobBrief,
    /// Its campaign's name.
    pub campaign: Option<String>,
    /// Failures so far.
    pub failures: i64,
    /// Its log lines, oldest first.
    pub log: Vec<status::LogLine>,
}

/// The jobs page.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JobsPage {
    /// Jobs per type and state.
    pub counts: Vec<status::JobCount>,
    /// Waiting jobs (new or error) per type.
    pub backlog: Vec<(String, i64)>,
    /// Jobs in the state asked for (default: error and dead), newest first.
    pub jobs: Vec<FailedJob>,
    /// The states listed.
    pub states: Vec<String>,
}

/// The jobs page: counts, and the newest `limit` jobs in `states` with their log lines.
pub async fn jobs(db: &Db, states: &[String], limit: i64) -> Result<JobsPage> {
    for s in states {
        if !crate::queue::state::ALL.contains(&s.as_str()) {
            return Err(DashError::BadRequest(format!(
                "state '{s}' is not a job state: use one of {}",
                crate::queue::state::ALL.join(", ")
            )));
        }
    }
    if !(1..=1000).contains(&limit) {
        return Err(DashError::BadRequest(format!(
            "limit {limit}: must be between 1 and 1000"
        )));
    }
    let (counts, backlog) = status::job_counts(db, None).await?;
    let marks: Vec<String> = (0..states.len()).map(|k| format!("${}", k + 2)).collect();
    let mut args: Vec<Val> = vec![limit.into()];
    args.extend(states.iter().map(|s| Val::from(s.as_str())));
    let rows = db
        .rows(
            &format!(
                "SELECT {JOB_COLUMNS}, j.failures, c.name FROM job j LEFT JOIN campaign c ON c.id = j.campaign_id \
                 WHERE j.state IN ({}) ORDER BY j.id DESC LIMIT $1",
                marks.join(", ")
            ),
            &args,
        )
        .await?;
    let mut out: Vec<FailedJob> = rows
        .iter()
        .map(|r| FailedJob {
            job: job_brief(r, 0),
            failures: r.i(9),
            campaign: r.os(10),
            log: Vec::new(),
        })
        .collect();
    if !out.is_empty() {
        let marks: Vec<String> = (0..out.len()).map(|k| format!("${}", k + 1)).collect();
        let ids: Vec<Val> = out.iter().map(|j| Val::from(j.job.id)).collect();
        let lines = db
            .rows(
                &format!(
                    "SELECT {} FROM logging WHERE job_id IN ({}) ORDER BY id",
                    status::LOG_COLUMNS,
                    marks.join(", ")
                ),
                &ids,
            )
            .await?;
        for l in &lines {
            let id = l.i(3);
            if let Some(j) = out.iter_mut().find(|j| j.job.id == id) {
                j.log.push(status::LogLine::from_row(l));
            }
        }
    }
    Ok(JobsPage {
        counts,
        backlog,
        jobs: out,
        states: states.to_vec(),
    })
}

/// The runtime page.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RuntimePage {
    /// The window of the run times (h before now).
    pub hours: f64,
    /// Run times per job type of the jobs finished in the window.
    pub runtime: Vec<status::Runtime>,
    /// Jobs finished per hour over the last 48 hours: (hour start, µs since the epoch; count).
    pub throughput: Vec<(i64, i64)>,
    /// The watchdog's latest warnings.
    pub warnings: Vec<status::LogLine>,
    /// The server machine's load average over 1, 5 and 15 minutes (Linux), when known.
    pub load_average: Option<[f64; 3]>,
    /// Free space where the blobs are written (bytes), when known.
    pub free_bytes: Option<u64>,
}

/// The server machine's load average (`/proc/loadavg`).
pub fn load_average() -> Option<[f64; 3]> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    let v: Vec<f64> = text
        .split_whitespace()
        .take(3)
        .filter_map(|s| s.parse().ok())
        .collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

/// Run times of the jobs finished in the last `hours` hours, throughput, the watchdog's
/// warnings, load and free space.
pub async fn runtime(db: &Db, hours: f64, free_bytes: Option<u64>) -> Result<RuntimePage> {
    if !(hours.is_finite() && (0.0..=8760.0).contains(&hours) && hours > 0.0) {
        return Err(DashError::BadRequest(format!(
            "hours {hours}: must be more than 0 and at most 8760 (a year)"
        )));
    }
    const HOUR_US: i64 = 3_600_000_000;
    let window = now_us() - (hours * HOUR_US as f64) as i64;
    let since = (now_us() / HOUR_US - 47) * HOUR_US;
    let throughput = db
        .rows(
            "SELECT finished_us / 3600000000, COUNT(*) FROM job WHERE finished_us >= $1 \
             AND state IN ('done', 'invalid') GROUP BY finished_us / 3600000000 ORDER BY 1",
            &[since.into()],
        )
        .await?
        .iter()
        .map(|r| (r.i(0) * HOUR_US, r.i(1)))
        .collect();
    let warnings = db
        .rows(
            &format!(
                "SELECT {} FROM logging WHERE source = 'watchdog' AND level IN ('warn', 'error') \
                 ORDER BY id DESC LIMIT 20",
                status::LOG_COLUMNS
            ),
            &[],
        )
        .await?
        .iter()
        .map(status::LogLine::from_row)
        .collect();
    Ok(RuntimePage {
        runtime: status::runtime(db, None, Some(window)).await?,
        hours,
        throughput,
        warnings,
        load_average: load_average(),
        free_bytes,
    })
}

/// One campaign's acquisition.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CampaignAcquisition {
    /// The campaign.
    pub campaign: String,
    /// The current cycle (0-based).
    pub cycle: u64,
    /// The position last registered (`plate/well`).
    pub last_position: String,
    /// The latest images registered.
    pub last_images: Vec<LatestImage>,
}

/// The acquisition page.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AcquisitionPage {
    /// `acquisition` in `core_state`: active or paused.
    pub acquisition: String,
    /// `processing` in `core_state`: active or paused.
    pub processing: String,
    /// The campaigns with an acquisition.
    pub campaigns: Vec<CampaignAcquisition>,
}

/// Whether acquisition and processing run, and where each campaign's acquisition stands.
pub async fn acquisition(db: &Db) -> Result<AcquisitionPage> {
    let acquisition = core_value(db, "acquisition")
        .await?
        .unwrap_or_else(|| "active".into());
    let processing = core_value(db, "processing")
        .await?
        .unwrap_or_else(|| "active".into());
    let mut campaigns = Vec::new();
    for r in db
        .rows("SELECT id, name FROM campaign ORDER BY id DESC", &[])
        .await?
    {
        let Some(st) = crate::acquire::state(db, r.i(0)).await? else {
            continue;
        };
        let images = latest_images(db, r.i(0), 6).await?;
        campaigns.push(CampaignAcquisition {
            campaign: r.s(1),
            cycle: st.cycle,
            last_position: st.last_position.clone(),
            last_images: images,
        });
    }
    Ok(AcquisitionPage {
        acquisition,
        processing,
        campaigns,
    })
}
