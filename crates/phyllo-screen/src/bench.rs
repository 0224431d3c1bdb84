//! The dissertation's scalability experiment (Appendix S1, Table S3 and Fig. S5) as a
//! benchmark: N artificial jobs of one type drained by 1, 2, … worker processes; jobs per
//! second, the per-job overhead and the speed-up over one worker.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use serde::Serialize;

use crate::db::Backend;
use crate::error::{Result, ScreenError};
use crate::netns::Nodes;
use crate::platform::Platform;
use crate::queue::{self, NewJob};

/// One run: `jobs` jobs of `job_type` with `workers` worker processes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchLine {
    /// "phyllo".
    pub tool: &'static str,
    /// "screen".
    pub bench: &'static str,
    /// sqlite or postgres.
    pub backend: String,
    /// empty, cpubound, mixed or iobound.
    pub job_type: String,
    /// Jobs.
    pub jobs: usize,
    /// Worker processes.
    pub workers: usize,
    /// From starting the worker processes until the last has exited (s): includes their
    /// start, connection and exit.
    pub wall_s: f64,
    /// From the first claim to the last completion, as the job table records them (s).
    pub drain_s: f64,
    /// Jobs per second over the drain.
    pub jobs_per_s: f64,
    /// Worker-seconds per job over the drain (ms): for `empty`, the platform's overhead per
    /// job (claim, completion, bookkeeping).
    pub ms_per_job: f64,
    /// Jobs per second relative to one worker.
    pub speedup: f64,
    /// Whether each worker ran as a node of its own, in a network namespace that reaches the
    /// database over a veth link ([`crate::netns`]).
    pub netns: bool,
}

/// The artificial job types.
pub const TYPES: [&str; 4] = ["empty", "cpubound", "mixed", "iobound"];

/// Runs the benchmark with the worker processes of `exe` (the `phyllo` binary), one line per
/// entry of `workers`. Earlier benchmark jobs of the type are deleted first. With `netns`, each
/// worker runs in a network namespace of its own (PostgreSQL only; needs root).
pub fn run(
    p: &Platform,
    exe: &Path,
    job_type: &str,
    jobs: usize,
    workers: &[usize],
    input: &serde_json::Value,
    netns: bool,
) -> Result<Vec<BenchLine>> {
    if !TYPES.contains(&job_type) {
        return Err(ScreenError::invalid(
            format!("benchmark type '{job_type}'"),
            format!("one of {}", TYPES.join(", ")),
        ));
    }
    let backend = format!("{:?}", p.db().backend()).to_lowercase();
    if netns && p.db().backend() != Backend::Postgres {
        return Err(ScreenError::invalid(
            "benchmark nodes in network namespaces",
            "need a PostgreSQL database (nodes reach it over the network; SQLite is one machine's)",
        ));
    }
    let mut lines: Vec<BenchLine> = Vec::new();
    for &w in workers {
        if w == 0 {
            return Err(ScreenError::invalid("workers", "at least 1"));
        }
        p.block_on(async {
            p.db()
                .exec(
                    "DELETE FROM result WHERE job_id IN (SELECT id FROM job WHERE campaign_id IS NULL AND job_type = $1)",
                    &[job_type.into()],
                )
                .await?;
            p.db()
                .exec("DELETE FROM job WHERE campaign_id IS NULL AND job_type = $1", &[job_type.into()])
                .await?;
            let mut tx = p.db().begin().await?;
            for _ in 0..jobs {
                queue::insert(
                    &mut tx,
                    &NewJob {
                        campaign_id: None,
                        observation_id: None,
                        job_type: job_type.into(),
                        priority: 0,
                        dedupe_key: None,
                        input: input.clone(),
                        config_hash: None,
                        max_attempts: 3,
                    },
                )
                .await?;
            }
            tx.commit().await?;
            p.db().analyze(&["job"]).await
        })?;
        let nodes = if netns {
            Some(Nodes::create(
                w,
                &(std::process::id() % 100_000).to_string(),
                p.url(),
            )?)
        } else {
            None
        };
        let data = p.data().to_string();
        let t0 = Instant::now();
        let mut children: Vec<Child> = (0..w)
            .map(|k| {
                let node = format!("bench-{job_type}-{w}-{k}");
                let mut args = vec!["screen", "worker", "--db"];
                args.push(nodes.as_ref().map_or(p.url(), |n| n.url(k)));
                args.extend([
                    "--data",
                    &data,
                    "--types",
                    job_type,
                    "--exit-when-idle",
                    "--node",
                    &node,
                ]);
                let mut cmd = match &nodes {
                    Some(n) => {
                        let mut c = Command::new("ip");
                        c.args(["netns", "exec", n.namespace(k)]).arg(exe);
                        c
                    }
                    None => Command::new(exe),
                };
                cmd.args(&args)
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| ScreenError::io("run", exe, e))
            })
            .collect::<Result<_>>()?;
        for c in &mut children {
            let status = c.wait().map_err(|e| ScreenError::io("run", exe, e))?;
            if !status.success() {
                return Err(ScreenError::invalid(
                    "a benchmark worker",
                    format!("exited with {status}"),
                ));
            }
        }
        let wall_s = t0.elapsed().as_secs_f64();
        drop(nodes);
        let done = p.block_on(p.db().rows(
            "SELECT COUNT(*) FROM job WHERE campaign_id IS NULL AND job_type = $1 AND state = 'done'",
            &[job_type.into()],
        ))?;
        let n = done.first().map_or(0, |r| r.i(0)) as usize;
        let span = p.block_on(p.db().rows(
            "SELECT MIN(started_us), MAX(finished_us) FROM job WHERE campaign_id IS NULL AND job_type = $1",
            &[job_type.into()],
        ))?;
        let drain_s = span
            .first()
            .and_then(|r| Some((r.oi(1)? - r.oi(0)?) as f64 * 1e-6))
            .unwrap_or(wall_s)
            .max(1e-6);
        if n != jobs {
            return Err(ScreenError::invalid(
                "benchmark",
                format!("{n} of {jobs} jobs done after the workers exited"),
            ));
        }
        let jobs_per_s = jobs as f64 / drain_s;
        let base = lines.first().map_or(jobs_per_s, |l| l.jobs_per_s);
        lines.push(BenchLine {
            tool: "phyllo",
            bench: "screen",
            backend: backend.clone(),
            job_type: job_type.into(),
            jobs,
            workers: w,
            wall_s,
            drain_s,
            jobs_per_s,
            ms_per_job: 1e3 * drain_s * w as f64 / jobs as f64,
            speedup: jobs_per_s / base,
            netns,
        });
    }
    Ok(lines)
}
