//! The worker (the dissertation's `consumer`): registers its node, claims jobs, runs up to N
//! at a time on threads of their own, renews each job's lease by heartbeat while it runs, and
//! completes or fails it — fenced on its attempt number, so that a worker that lost its lease
//! has its late write rejected and says so. It survives a database restart by retrying with
//! backoff, and on SIGTERM or SIGINT stops claiming and finishes the jobs it holds.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use phyllo::progress::Progress;

use crate::db::now_us;
use crate::error::{Result, ScreenError};
use crate::platform::Platform;
use crate::queue::{self, Claimed};
use crate::rules;

/// How a worker runs.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkerOptions {
    /// Its node's name (unique among running workers).
    pub node: String,
    /// Jobs run at once.
    pub jobs: usize,
    /// Job types it takes (all when empty).
    pub types: Vec<String>,
    /// Exit once no job of its types is waiting or running anywhere.
    pub exit_when_idle: bool,
    /// How long to wait between empty claims.
    pub poll: Duration,
}

impl Default for WorkerOptions {
    fn default() -> Self {
        Self {
            node: default_node(),
            jobs: 1,
            types: Vec::new(),
            exit_when_idle: false,
            poll: Duration::from_millis(200),
        }
    }
}

/// `host-pid`.
pub fn default_node() -> String {
    let host = std::fs::read_to_string("/etc/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "node".into());
    format!("{host}-{}", std::process::id())
}

/// What a worker did.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct WorkerStats {
    /// Jobs completed (DONE or INVALID).
    pub completed: u64,
    /// Runs that failed.
    pub failed: u64,
    /// Results discarded because the lease was lost (late writes rejected).
    pub rejected: u64,
}

/// A running job's progress hook: it drives the heartbeat (each call is a sign of life; a
/// job silent for `stall_s` gets its lease no longer renewed) and is cancelled when the lease
/// is lost or the worker is told to stop hard.
struct JobProgress {
    cancel: Arc<AtomicBool>,
    /// When the job last called the hook (µs since the epoch).
    alive_us: Arc<AtomicI64>,
}

impl JobProgress {
    fn alive(&self) {
        self.alive_us.store(now_us(), Ordering::Relaxed);
    }
}

impl Progress for JobProgress {
    fn stage(&self, _name: &str, _total: u64) {
        self.alive();
    }

    fn advance(&self, _steps: u64) {
        self.alive();
    }

    fn cancelled(&self) -> bool {
        self.alive();
        self.cancel.load(Ordering::Relaxed)
    }
}

/// The error chain of an error, one line.
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

struct Counters {
    completed: AtomicU64,
    failed: AtomicU64,
    rejected: AtomicU64,
}

/// A campaign's rules, loaded once per worker (they do not change after creation).
type RuleCache = std::sync::Mutex<HashMap<i64, Arc<rules::RuleSet>>>;

fn campaign_rules(
    p: &Platform,
    cache: &RuleCache,
    campaign: Option<i64>,
) -> Result<Arc<rules::RuleSet>> {
    let Some(c) = campaign else {
        return Ok(Arc::new(rules::RuleSet::default()));
    };
    if let Some(r) = cache.lock().ok().and_then(|m| m.get(&c).cloned()) {
        return Ok(r);
    }
    let r = Arc::new(p.block_on(retry_db(|| rules::load(p.db(), c)))?);
    if let Ok(mut m) = cache.lock() {
        m.insert(c, r.clone());
    }
    Ok(r)
}

fn run_one(p: &Platform, job: Claimed, node: &str, counters: &Counters, cache: &RuleCache) {
    let lease_us = p.settings().lease_us();
    let stall_us = (p.settings().stall_s * 1e6) as i64;
    let cancel = Arc::new(AtomicBool::new(false));
    let lost = Arc::new(AtomicBool::new(false));
    let alive_us = Arc::new(AtomicI64::new(now_us()));
    // Dropping the sender ends the heartbeat at once.
    let (done, beat) = mpsc::channel::<()>();
    std::thread::scope(|s| {
        // Heartbeat: every third of the lease, until the job is done, as long as the job
        // keeps calling its progress hook.
        let heartbeat = |beat: mpsc::Receiver<()>| {
            let step = Duration::from_micros((lease_us / 3).max(1000) as u64);
            let mut silent_logged = false;
            while let Err(mpsc::RecvTimeoutError::Timeout) = beat.recv_timeout(step) {
                let silent_us = now_us() - alive_us.load(Ordering::Relaxed);
                if silent_us > stall_us {
                    if !silent_logged {
                        silent_logged = true;
                        let _ = p.log(
                            "warn",
                            node,
                            Some(job.id),
                            &format!(
                                "job {} ({}) attempt {}: no progress for {:.1} s (stall_s {}): \
                                 taken as hung, its lease is no longer renewed",
                                job.id,
                                job.job_type,
                                job.attempt,
                                silent_us as f64 * 1e-6,
                                p.settings().stall_s
                            ),
                        );
                    }
                    continue;
                }
                match p.block_on(queue::heartbeat(p.db(), job.id, job.attempt, lease_us)) {
                    Ok(true) => {}
                    Ok(false) => {
                        lost.store(true, Ordering::Relaxed);
                        cancel.store(true, Ordering::Relaxed);
                        break;
                    }
                    Err(e) => tracing::warn!(job = job.id, "heartbeat failed: {}", chain(&e)),
                }
            }
        };
        s.spawn(move || heartbeat(beat));
        let progress = JobProgress {
            cancel: cancel.clone(),
            alive_us: alive_us.clone(),
        };
        let outcome = crate::jobs::run(p, &job, &progress);
        drop(done);
        let reject = |why: &str| {
            counters.rejected.fetch_add(1, Ordering::Relaxed);
            let _ = p.log(
                "warn",
                node,
                Some(job.id),
                &format!(
                    "job {} ({}) attempt {}: {why}; its result is discarded",
                    job.id, job.job_type, job.attempt
                ),
            );
        };
        if lost.load(Ordering::Relaxed) {
            reject("lease lost while running");
            return;
        }
        match outcome {
            Ok(o) => {
                let rules = campaign_rules(p, cache, job.campaign_id);
                let res = rules
                    .and_then(|r| p.block_on(retry_db(|| queue::complete(p.db(), &job, &o, &r))));
                match res {
                    Ok(true) => {
                        counters.completed.fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(false) => reject("late write rejected (the lease was lost)"),
                    Err(e) => {
                        tracing::error!(job = job.id, "cannot complete: {}", chain(&e));
                    }
                }
            }
            Err(e) if e.is_transient() => {
                // The database went away under the job: not the job's fault, so it goes back
                // to the queue without a failure counted.
                tracing::warn!(
                    job = job.id,
                    "database unreachable while running, job released: {}",
                    chain(&e)
                );
                if let Err(e2) = p.block_on(retry_db(|| queue::release(p.db(), &job))) {
                    tracing::error!(job = job.id, "cannot release: {}", chain(&e2));
                }
            }
            Err(e) => {
                let msg = chain(&e);
                counters.failed.fetch_add(1, Ordering::Relaxed);
                let policy = p.settings().retry();
                match p.block_on(retry_db(|| queue::fail(p.db(), &job, &msg, &policy))) {
                    Ok(true) => {
                        let _ = p.log(
                            "error",
                            node,
                            Some(job.id),
                            &format!(
                                "job {} ({}) attempt {} failed: {msg}",
                                job.id, job.job_type, job.attempt
                            ),
                        );
                        if let Some(obs) = job.observation_id {
                            let _ = p.block_on(mark_failed(p, obs, job.id));
                        }
                    }
                    Ok(false) => reject("late failure rejected (the lease was lost)"),
                    Err(e2) => {
                        tracing::error!(job = job.id, "cannot record the failure: {}", chain(&e2))
                    }
                }
            }
        }
    });
}

/// An observation whose job went dead can no longer finish: it is marked failed, so that its
/// capture cycle's statistics are not held up.
async fn mark_failed(p: &Platform, observation: i64, job: i64) -> Result<()> {
    p.db()
        .exec(
            "UPDATE observation SET status = 'failed' WHERE id = $1 AND EXISTS \
             (SELECT 1 FROM job WHERE id = $2 AND state = 'dead')",
            &[observation.into(), job.into()],
        )
        .await?;
    Ok(())
}

/// Retries a database call while the database is unreachable (a restart), with backoff up to
/// about a minute in all.
async fn retry_db<T, F, Fut>(mut f: F) -> Result<T>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T>>,
{
    let mut wait = Duration::from_millis(100);
    let mut left = 12;
    loop {
        match f().await {
            Err(e) if e.is_transient() && left > 0 => {
                tracing::warn!("database unreachable, retrying in {wait:?}: {}", chain(&e));
                tokio::time::sleep(wait).await;
                wait = (wait * 2).min(Duration::from_secs(10));
                left -= 1;
            }
            other => return other,
        }
    }
}

async fn register_node(p: &Platform, node: &str) -> Result<()> {
    let now = now_us();
    let mut tx = p.db().begin().await?;
    tx.exec("DELETE FROM nodes WHERE name = $1", &[node.into()])
        .await?;
    tx.exec(
        "INSERT INTO nodes (name, host, pid, state, started_us, heartbeat_us, jobs_done) \
         VALUES ($1, $2, $3, 'running', $4, $4, 0)",
        &[
            node.into(),
            default_node().into(),
            i64::from(std::process::id()).into(),
            now.into(),
        ],
    )
    .await?;
    tx.commit().await
}

async fn pending(p: &Platform, types: &[String]) -> Result<i64> {
    let filter = queue::type_filter("job_type", types);
    let rows = p
        .db()
        .rows(
            &format!("SELECT COUNT(*) FROM job WHERE state IN ('new', 'error', 'running'){filter}"),
            &[],
        )
        .await?;
    Ok(rows.first().map_or(0, |r| r.i(0)))
}

/// Runs a worker until `stop` is set (or, with `exit_when_idle`, until nothing is left).
pub fn run(p: Arc<Platform>, opts: &WorkerOptions, stop: &AtomicBool) -> Result<WorkerStats> {
    if opts.jobs == 0 {
        return Err(ScreenError::invalid(
            "jobs",
            "a worker runs at least one job at a time",
        ));
    }
    for t in &opts.types {
        if !rules::JOB_TYPES.contains(&t.as_str()) {
            return Err(ScreenError::invalid(
                format!("job type '{t}'"),
                format!("unknown (known: {})", rules::JOB_TYPES.join(", ")),
            ));
        }
    }
    p.block_on(retry_db(|| register_node(&p, &opts.node)))?;
    let counters = Arc::new(Counters {
        completed: AtomicU64::new(0),
        failed: AtomicU64::new(0),
        rejected: AtomicU64::new(0),
    });
    let cache: Arc<RuleCache> = Arc::default();
    // Each job's thread reports its end here, which wakes the loop to claim the next.
    let (ended_tx, ended) = mpsc::channel::<i64>();
    let mut running: Vec<(i64, JoinHandle<()>)> = Vec::new();
    let mut last_beat = Instant::now();
    let mut backoff = Duration::from_millis(100);
    let mut last_state = Instant::now()
        .checked_sub(Duration::from_secs(2))
        .unwrap_or_else(Instant::now);
    let mut processing_paused = false;
    while !stop.load(Ordering::Relaxed) {
        while let Ok(id) = ended.try_recv() {
            if let Some(k) = running.iter().position(|r| r.0 == id) {
                let _ = running.swap_remove(k).1.join();
            }
        }
        // `core_state` processing = paused: finish what is held, claim nothing new.
        if last_state.elapsed() > Duration::from_secs(1) {
            last_state = Instant::now();
            if let Ok(v) = p.core("processing") {
                processing_paused = v.as_deref() == Some("paused");
            }
        }
        let free = if processing_paused {
            0
        } else {
            opts.jobs.saturating_sub(running.len())
        };
        let mut claimed = Vec::new();
        if free > 0 {
            match p.block_on(queue::claim(
                p.db(),
                &opts.node,
                &opts.types,
                free as i64,
                p.settings().lease_us(),
            )) {
                Ok(c) => {
                    claimed = c;
                    backoff = Duration::from_millis(100);
                }
                Err(e) if e.is_transient() => {
                    tracing::warn!("cannot claim, retrying in {backoff:?}: {}", chain(&e));
                    std::thread::sleep(backoff);
                    backoff = (backoff * 2).min(Duration::from_secs(10));
                    continue;
                }
                Err(e) => return Err(e),
            }
        }
        let idle = running.is_empty() && claimed.is_empty();
        for job in claimed {
            let (p2, c2, cache2, tx2) =
                (p.clone(), counters.clone(), cache.clone(), ended_tx.clone());
            let node = opts.node.clone();
            let id = job.id;
            running.push((
                id,
                std::thread::spawn(move || {
                    run_one(&p2, job, &node, &c2, &cache2);
                    let _ = tx2.send(id);
                }),
            ));
        }
        if last_beat.elapsed() > Duration::from_secs(2) {
            last_beat = Instant::now();
            let current = running.first().map(|r| r.0);
            let _ = p.block_on(p.db().exec(
                "UPDATE nodes SET heartbeat_us = $1, jobs_done = $2, current_job = $3 WHERE name = $4",
                &[
                    now_us().into(),
                    (counters.completed.load(Ordering::Relaxed) as i64).into(),
                    current.into(),
                    opts.node.as_str().into(),
                ],
            ));
        }
        if idle
            && !processing_paused
            && opts.exit_when_idle
            && p.block_on(retry_db(|| pending(&p, &opts.types)))? == 0
        {
            break;
        }
        // Full, or nothing more to claim now: wait for a job to end (which frees a slot and
        // may have created follow-up jobs) or for the poll interval.
        if let Ok(id) = ended.recv_timeout(opts.poll)
            && let Some(k) = running.iter().position(|r| r.0 == id)
        {
            let _ = running.swap_remove(k).1.join();
        }
    }
    for (_, h) in running {
        let _ = h.join();
    }
    let _ = p.block_on(p.db().exec(
        "UPDATE nodes SET state = 'stopped', heartbeat_us = $1, current_job = NULL, jobs_done = $2 WHERE name = $3",
        &[
            now_us().into(),
            (counters.completed.load(Ordering::Relaxed) as i64).into(),
            opts.node.as_str().into(),
        ],
    ));
    Ok(WorkerStats {
        completed: counters.completed.load(Ordering::Relaxed),
        failed: counters.failed.load(Ordering::Relaxed),
        rejected: counters.rejected.load(Ordering::Relaxed),
    })
}

/// A flag set by SIGTERM or SIGINT (a clean shutdown).
pub fn stop_on_signal(p: &Platform) -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f2 = flag.clone();
    p.spawn(async move {
        use tokio::signal::unix::{SignalKind, signal};
        let (Ok(mut term), Ok(mut int)) = (
            signal(SignalKind::terminate()),
            signal(SignalKind::interrupt()),
        ) else {
            return;
        };
        tokio::select! {
            _ = term.recv() => {}
            _ = int.recv() => {}
        }
        f2.store(true, Ordering::Relaxed);
    });
    flag
}
