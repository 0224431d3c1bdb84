//! The job table and its state machine: submission with de-duplication keys, atomic claims
//! with a lease and an attempt number, heartbeats, completion and failure fenced on that
//! attempt number, retries with exponential backoff, rescue of expired leases.
//!
//! ```text
//!            claim (attempt + 1, lease)          complete (same attempt)
//!   new ──────────────────────────────► running ───────────────────────► done | invalid
//!    ▲  error (after backoff) ◄── fail ──┘  │ lease expired (watchdog)
//!    │                                      └──────────► new (rescues + 1)
//!    └── retry (operator)     dead ◄── fail / rescue past the limits       cancelled
//! ```
//!
//! Every transition is one conditional statement. Heartbeat, completion and failure require
//! `state = 'running' AND attempt = mine`: zero rows changed means the worker lost its lease
//! (it was paused, partitioned or too slow and the job was rescued and claimed again), and its
//! write is rejected. A completion's result rows, its side effects and the follow-up jobs of
//! the rules are written in the same transaction as the state change.

use serde_json::Value;

use crate::db::{Backend, Db, Row, Tx, Val, now_us};
use crate::error::{Result, ScreenError};
use crate::rules::RuleSet;

/// Job states.
pub mod state {
    /// Waiting to be claimed.
    pub const NEW: &str = "new";
    /// Claimed by a worker that holds its lease.
    pub const RUNNING: &str = "running";
    /// Finished; its results are stored.
    pub const DONE: &str = "done";
    /// Finished, but its input holds nothing to measure (no disc): no downstream jobs.
    pub const INVALID: &str = "invalid";
    /// Failed; waits for its retry (`run_after_us`).
    pub const ERROR: &str = "error";
    /// Failed more often than allowed; needs an operator's retry.
    pub const DEAD: &str = "dead";
    /// Cancelled by an operator.
    pub const CANCELLED: &str = "cancelled";
    /// Every state, for validation.
    pub const ALL: [&str; 7] = [NEW, RUNNING, DONE, INVALID, ERROR, DEAD, CANCELLED];
}

/// A job to submit.
#[derive(Clone, Debug, PartialEq)]
pub struct NewJob {
    /// Its campaign (none for benchmark jobs).
    pub campaign_id: Option<i64>,
    /// The observation it works on, where it has one.
    pub observation_id: Option<i64>,
    /// Its type.
    pub job_type: String,
    /// Higher runs first.
    pub priority: i64,
    /// A second submission with the same key is ignored.
    pub dedupe_key: Option<String>,
    /// Its input (JSON).
    pub input: Value,
    /// The hash of the configuration it runs with.
    pub config_hash: Option<String>,
    /// Failed runs before it is dead.
    pub max_attempts: i64,
}

/// A claimed job.
#[derive(Clone, Debug, PartialEq)]
pub struct Claimed {
    /// Its id.
    pub id: i64,
    /// Its type.
    pub job_type: String,
    /// The attempt number this claim holds (the fencing token).
    pub attempt: i64,
    /// Its campaign.
    pub campaign_id: Option<i64>,
    /// Its observation.
    pub observation_id: Option<i64>,
    /// Its input.
    pub input: Value,
    /// Its configuration hash.
    pub config_hash: Option<String>,
}

/// One statement a job's completion applies (inside the completion's transaction).
#[derive(Clone, Debug, PartialEq)]
pub struct Write {
    /// The statement (`$1`-style parameters).
    pub sql: String,
    /// Its parameters.
    pub args: Vec<Val>,
}

impl Write {
    /// A statement.
    pub fn new(sql: &str, args: Vec<Val>) -> Self {
        Self {
            sql: sql.to_string(),
            args,
        }
    }
}

/// A result row: its subject (`observation:12`, `cycle:CAMPAIGN:TIME_H`,
/// `plant:CAMPAIGN:PLANT_KEY:TIME_H`, `job:ID`) and body.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultRow {
    /// What it is about; unique with the job type and configuration hash.
    pub subject: String,
    /// The result (JSON).
    pub body: Value,
}

/// What a finished job leaves behind.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outcome {
    /// True when its input held nothing to measure (state INVALID, no downstream jobs).
    pub invalid: bool,
    /// Its results.
    pub results: Vec<ResultRow>,
    /// Its other writes (observations, plants, blobs).
    pub writes: Vec<Write>,
}

/// How the queue retries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RetryPolicy {
    /// First retry delay (µs); doubled per failure, at most an hour.
    pub backoff_us: i64,
    /// Lost leases before a job is dead.
    pub max_rescues: i64,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        Self {
            backoff_us: 2_000_000,
            max_rescues: 100,
        }
    }
}

/// Inserts a job unless one with its de-duplication key exists; its id if inserted.
pub async fn insert(tx: &mut Tx, job: &NewJob) -> Result<Option<i64>> {
    let now = now_us();
    let rows = tx
        .rows(
            "INSERT INTO job (campaign_id, observation_id, job_type, state, priority, attempt, failures, rescues, \
             max_attempts, run_after_us, dedupe_key, config_hash, input, created_us) \
             VALUES ($1, $2, $3, 'new', $4, 0, 0, 0, $5, $6, $7, $8, $9, $6) \
             ON CONFLICT (dedupe_key) DO NOTHING RETURNING id",
            &[
                job.campaign_id.into(),
                job.observation_id.into(),
                job.job_type.as_str().into(),
                job.priority.into(),
                job.max_attempts.into(),
                now.into(),
                job.dedupe_key.clone().into(),
                job.config_hash.clone().into(),
                job.input.to_string().into(),
            ],
        )
        .await?;
    Ok(rows.first().map(|r| r.i(0)))
}

/// The condition a claimable job meets, besides its state and time: a job waits for the
/// observations its result depends on, so that the result is the same whatever order the
/// workers finish in.
/// - `segment` waits for the earlier captures of its well to be segmented (plant ids follow
///   discs from capture to capture);
/// - `rgr` (a plant's growth up to a capture) waits for every capture of its well up to that
///   time to be finished;
/// - `statistics` (of a capture cycle) waits for every observation of its campaign up to the
///   cycle's time to be finished (the cycle's RGR uses the earlier ones).
fn sequenced(backend: Backend) -> String {
    let input_time = match backend {
        Backend::Postgres => "CAST(j.input::json->>'time_h' AS DOUBLE PRECISION)",
        Backend::Sqlite => "json_extract(j.input, '$.time_h')",
    };
    // One condition per type, each an index lookup (the observation by its key, then its
    // well's captures by `observation_well`).
    format!(
        "(j.job_type <> 'segment' OR NOT EXISTS (SELECT 1 FROM observation o, observation p \
         WHERE o.id = j.observation_id AND p.campaign_id = o.campaign_id AND p.plate = o.plate \
         AND p.well = o.well AND p.time_h <= o.time_h AND (p.time_h < o.time_h OR p.id < o.id) \
         AND p.status IN ('new', 'registered'))) \
         AND (j.job_type <> 'rgr' OR NOT EXISTS (SELECT 1 FROM observation o, observation p \
         WHERE o.id = j.observation_id AND p.campaign_id = o.campaign_id AND p.plate = o.plate \
         AND p.well = o.well AND p.time_h <= o.time_h AND p.status NOT IN ('measured', 'invalid', 'failed'))) \
         AND (j.job_type <> 'statistics' OR NOT EXISTS (SELECT 1 FROM observation p \
         WHERE p.campaign_id = j.campaign_id AND p.time_h <= {input_time} \
         AND p.status NOT IN ('measured', 'invalid', 'failed')))"
    )
}

fn claimed(r: &Row) -> Result<Claimed> {
    Ok(Claimed {
        id: r.i(0),
        job_type: r.s(1),
        attempt: r.i(2),
        campaign_id: r.oi(3),
        observation_id: r.oi(4),
        input: serde_json::from_str(&r.s(5)).map_err(|e| ScreenError::Json {
            what: format!("input of job {}", r.i(0)),
            source: e,
        })?,
        config_hash: r.os(6),
    })
}

/// ` AND COLUMN IN ('a', 'b')` for the job types a worker takes (`types` empty: all, no
/// condition). Job type names are plain identifiers; quotes in them are dropped.
pub(crate) fn type_filter(column: &str, types: &[String]) -> String {
    if types.is_empty() {
        return String::new();
    }
    let list: Vec<String> = types
        .iter()
        .map(|t| format!("'{}'", t.replace('\'', "")))
        .collect();
    format!(" AND {column} IN ({})", list.join(", "))
}

/// Claims up to `n` jobs of `types` (all types when empty) for `owner`, holding each for
/// `lease_us`: one statement. Campaigns that are not active are skipped.
pub async fn claim(
    db: &Db,
    owner: &str,
    types: &[String],
    n: i64,
    lease_us: i64,
) -> Result<Vec<Claimed>> {
    let now = now_us();
    let type_filter = type_filter("j.job_type", types);
    let pick = format!(
        "SELECT j.id FROM job j WHERE j.state IN ('new', 'error') AND j.run_after_us <= $2 {type_filter} \
         AND (j.campaign_id IS NULL OR EXISTS (SELECT 1 FROM campaign c WHERE c.id = j.campaign_id AND c.state = 'active')) \
         AND {} ORDER BY j.priority DESC, j.id LIMIT $4",
        sequenced(db.backend())
    );
    let sql = match db.backend() {
        Backend::Postgres => format!(
            "WITH picked AS ({pick} FOR UPDATE OF j SKIP LOCKED) \
             UPDATE job SET state = 'running', owner = $1, attempt = attempt + 1, lease_until_us = $2 + $3, \
             started_us = $2, error = NULL FROM picked WHERE job.id = picked.id \
             RETURNING job.id, job.job_type, job.attempt, job.campaign_id, job.observation_id, job.input, job.config_hash"
        ),
        Backend::Sqlite => format!(
            "UPDATE job SET state = 'running', owner = $1, attempt = attempt + 1, lease_until_us = $2 + $3, \
             started_us = $2, error = NULL WHERE id IN ({pick}) \
             RETURNING id, job_type, attempt, campaign_id, observation_id, input, config_hash"
        ),
    };
    let args = [owner.into(), now.into(), lease_us.into(), n.into()];
    let rows = match db.backend() {
        // One statement is atomic on its own: no round trips for BEGIN and COMMIT.
        Backend::Postgres => db.rows(&sql, &args).await?,
        Backend::Sqlite => {
            let mut tx = db.begin().await?;
            let rows = tx.rows(&sql, &args).await?;
            tx.commit().await?;
            rows
        }
    };
    let mut out = rows.iter().map(claimed).collect::<Result<Vec<_>>>()?;
    out.sort_by_key(|c| c.id);
    Ok(out)
}

/// Renews a lease; false when the lease was lost.
pub async fn heartbeat(db: &Db, id: i64, attempt: i64, lease_us: i64) -> Result<bool> {
    let n = db
        .exec(
            "UPDATE job SET lease_until_us = $1 WHERE id = $2 AND state = 'running' AND attempt = $3",
            &[(now_us() + lease_us).into(), id.into(), attempt.into()],
        )
        .await?;
    Ok(n == 1)
}

/// Completes a job: state DONE (or INVALID), its writes and results, and the follow-up jobs
/// that the campaign's rules derive, all in one transaction. False (and nothing written) when
/// the lease was lost.
pub async fn complete(db: &Db, job: &Claimed, outcome: &Outcome, rules: &RuleSet) -> Result<bool> {
    let mut tx = db.begin().await?;
    if let (Backend::Postgres, Some(c)) = (db.backend(), job.campaign_id) {
        // Completions of one campaign take its row lock in turn, so that a rule that looks at
        // the campaign ("is every pair of the cycle done?") sees every other completion.
        tx.rows(
            "SELECT id FROM campaign WHERE id = $1 FOR UPDATE",
            &[c.into()],
        )
        .await?;
    }
    let final_state = if outcome.invalid {
        state::INVALID
    } else {
        state::DONE
    };
    let n = tx
        .exec(
            "UPDATE job SET state = $1, finished_us = $2, owner = NULL, lease_until_us = NULL \
             WHERE id = $3 AND state = 'running' AND attempt = $4",
            &[
                final_state.into(),
                now_us().into(),
                job.id.into(),
                job.attempt.into(),
            ],
        )
        .await?;
    if n != 1 {
        return Ok(false);
    }
    for w in &outcome.writes {
        tx.exec(&w.sql, &w.args).await?;
    }
    let hash = job.config_hash.clone().unwrap_or_default();
    for r in &outcome.results {
        tx.exec(
            "INSERT INTO result (job_id, campaign_id, subject, job_type, config_hash, body, created_us) \
             VALUES ($1, $2, $3, $4, $5, $6, $7) ON CONFLICT (subject, job_type, config_hash) DO NOTHING",
            &[
                job.id.into(),
                job.campaign_id.into(),
                r.subject.as_str().into(),
                job.job_type.as_str().into(),
                hash.as_str().into(),
                r.body.to_string().into(),
                now_us().into(),
            ],
        )
        .await?;
    }
    let jobs = crate::rules::fire(&mut tx, job, final_state, rules).await?;
    for j in &jobs {
        insert(&mut tx, j).await?;
    }
    tx.commit().await?;
    Ok(true)
}

/// Records a failed run: ERROR with its retry time, or DEAD once `max_attempts` runs failed.
/// False when the lease was lost (the failure of a run that no longer counts).
pub async fn fail(db: &Db, job: &Claimed, error: &str, policy: &RetryPolicy) -> Result<bool> {
    let now = now_us();
    let rows = db
        .rows(
            "SELECT failures, max_attempts FROM job WHERE id = $1 AND state = 'running' AND attempt = $2",
            &[job.id.into(), job.attempt.into()],
        )
        .await?;
    let Some(r) = rows.first() else {
        return Ok(false);
    };
    let failures = r.i(0) + 1;
    let dead = failures >= r.i(1);
    let delay = policy
        .backoff_us
        .saturating_mul(1i64 << (failures - 1).clamp(0, 20))
        .min(3_600_000_000);
    let n = db
        .exec(
            "UPDATE job SET state = $1, failures = $2, error = $3, run_after_us = $4, owner = NULL, \
             lease_until_us = NULL, finished_us = $5 WHERE id = $6 AND state = 'running' AND attempt = $7",
            &[
                (if dead { state::DEAD } else { state::ERROR }).into(),
                failures.into(),
                error.into(),
                (now + delay).into(),
                now.into(),
                job.id.into(),
                job.attempt.into(),
            ],
        )
        .await?;
    Ok(n == 1)
}

/// Puts a claimed job back (a worker shutting down before it ran): NEW, its attempt spent.
pub async fn release(db: &Db, job: &Claimed) -> Result<bool> {
    let n = db
        .exec(
            "UPDATE job SET state = 'new', owner = NULL, lease_until_us = NULL \
             WHERE id = $1 AND state = 'running' AND attempt = $2",
            &[job.id.into(), job.attempt.into()],
        )
        .await?;
    Ok(n == 1)
}

/// Jobs whose lease expired: back to NEW (their worker is gone), or DEAD past the rescue
/// limit. Returns (re-queued, dead) job ids.
pub async fn rescue(db: &Db, policy: &RetryPolicy) -> Result<(Vec<i64>, Vec<i64>)> {
    let now = now_us();
    let mut tx = db.begin().await?;
    let dead = tx
        .rows(
            "UPDATE job SET state = 'dead', rescues = rescues + 1, owner = NULL, lease_until_us = NULL, \
             error = 'lease lost too often (worker killed or stuck)', finished_us = $1 \
             WHERE state = 'running' AND lease_until_us < $1 AND rescues + 1 >= $2 RETURNING id",
            &[now.into(), policy.max_rescues.into()],
        )
        .await?;
    let back = tx
        .rows(
            "UPDATE job SET state = 'new', rescues = rescues + 1, owner = NULL, lease_until_us = NULL, \
             run_after_us = $1 WHERE state = 'running' AND lease_until_us < $1 RETURNING id",
            &[now.into()],
        )
        .await?;
    tx.commit().await?;
    Ok((
        back.iter().map(|r| r.i(0)).collect(),
        dead.iter().map(|r| r.i(0)).collect(),
    ))
}

/// An operator's retry: a job in ERROR, DEAD or CANCELLED back to NEW now. False for a job in
/// another state.
pub async fn retry(db: &Db, id: i64) -> Result<bool> {
    let n = db
        .exec(
            "UPDATE job SET state = 'new', failures = 0, rescues = 0, run_after_us = $1, error = NULL \
             WHERE id = $2 AND state IN ('error', 'dead', 'cancelled')",
            &[now_us().into(), id.into()],
        )
        .await?;
    Ok(n == 1)
}

/// An operator's cancel: a job not yet finished becomes CANCELLED (a running one's worker then
/// has its completion rejected). False for a finished job.
pub async fn cancel(db: &Db, id: i64) -> Result<bool> {
    let n = db
        .exec(
            "UPDATE job SET state = 'cancelled', owner = NULL, lease_until_us = NULL, finished_us = $1 \
             WHERE id = $2 AND state IN ('new', 'running', 'error')",
            &[now_us().into(), id.into()],
        )
        .await?;
    Ok(n == 1)
}
