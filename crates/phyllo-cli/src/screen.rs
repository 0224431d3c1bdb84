//! `phyllo screen …` and `phyllo bench screen`: flags into the calls of `phyllo-screen`.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use phyllo_screen::campaign::{self, NewCampaign};
use phyllo_screen::worker::{self, WorkerOptions};
use phyllo_screen::{Platform, PlatformSettings, queue, status, watchdog};
use serde_json::json;

use crate::cli::{BenchScreenArgs, CampaignCommand, ScreenCommand};
use crate::emit;

/// Database connections a short command needs.
const CONNECTIONS: u32 = 2;

/// Runs a `phyllo screen` subcommand.
pub fn dispatch(command: &ScreenCommand, json: bool) -> Result<()> {
    match command {
        ScreenCommand::Init(a) => {
            let settings = match &a.settings {
                Some(path) => {
                    let text = std::fs::read_to_string(path)
                        .with_context(|| format!("cannot read {}", path.display()))?;
                    Some(PlatformSettings::parse(&text, &path.display().to_string())?)
                }
                None => None,
            };
            let p = Platform::init(&a.db.db, &a.data, settings.as_ref())?;
            let version = p.block_on(phyllo_screen::schema::version(p.db()))?;
            emit(
                &json!({ "db": a.db.db, "data": a.data, "schema_version": version }),
                json,
                || {
                    format!(
                        "initialised {} (schema version {}), data root {}",
                        a.db.db,
                        version.unwrap_or(0),
                        a.data
                    )
                },
            )
        }
        ScreenCommand::Campaign(CampaignCommand::Create(a)) => {
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            let id = campaign::create(
                &p,
                &NewCampaign {
                    name: a.name.clone(),
                    layout: a.layout.clone(),
                    config: a.config.clone(),
                    rules: a.rules.clone(),
                },
            )?;
            emit(&json!({ "campaign": a.name, "id": id }), json, || {
                format!("created campaign '{}' (id {id})", a.name)
            })
        }
        ScreenCommand::Submit(a) => {
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            let s = campaign::submit(&p, &a.campaign, &a.captures)?;
            emit(
                &json!({ "campaign": a.campaign, "observations": s.observations, "duplicates": s.duplicates }),
                json,
                || {
                    format!(
                        "submitted {} observations to '{}' ({} rows submitted before, skipped)",
                        s.observations, a.campaign, s.duplicates
                    )
                },
            )
        }
        ScreenCommand::Worker(a) => {
            let connections = u32::try_from(a.jobs).unwrap_or(u32::MAX).saturating_add(2);
            let p = Arc::new(Platform::open(&a.db.db, a.data.as_deref(), connections)?);
            let stop = worker::stop_on_signal(&p);
            let opts = WorkerOptions {
                node: a.node.clone().unwrap_or_else(worker::default_node),
                jobs: a.jobs.max(1),
                types: a.types.clone(),
                exit_when_idle: a.exit_when_idle,
                ..WorkerOptions::default()
            };
            let stats = worker::run(p, &opts, &stop)?;
            emit(&serde_json::to_value(&stats)?, json, || {
                format!(
                    "worker {}: {} jobs completed, {} failed, {} late results discarded",
                    opts.node, stats.completed, stats.failed, stats.rejected
                )
            })
        }
        ScreenCommand::Watchdog(a) => {
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            if a.once {
                let t = watchdog::tick(&p)?;
                return emit(&serde_json::to_value(&t)?, json, || {
                    format!(
                        "re-queued {}, dead {}, statistics jobs {}, {} warnings",
                        t.rescued.len(),
                        t.dead.len(),
                        t.statistics_jobs,
                        t.warnings.len()
                    )
                });
            }
            if !(a.interval_s.is_finite() && a.interval_s > 0.0) {
                anyhow::bail!(
                    "--interval-s must be a positive number of seconds, not {}",
                    a.interval_s
                );
            }
            let stop = worker::stop_on_signal(&p);
            watchdog::run(&p, Duration::from_secs_f64(a.interval_s), &stop)?;
            Ok(())
        }
        ScreenCommand::Status(a) => {
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            let s = status::status(&p, a.campaign.as_deref())?;
            emit(&serde_json::to_value(&s)?, json, || s.text())
        }
        ScreenCommand::Export(a) => {
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            let written = campaign::export(&p, &a.campaign, &a.output)?;
            emit(
                &json!({ "campaign": a.campaign, "written": written }),
                json,
                || {
                    format!(
                        "wrote {} files of '{}' to {}",
                        written.len(),
                        a.campaign,
                        a.output.display()
                    )
                },
            )
        }
        ScreenCommand::Retry(a) | ScreenCommand::Cancel(a) => {
            let retry = matches!(command, ScreenCommand::Retry(_));
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            let mut changed = Vec::new();
            let mut unchanged = Vec::new();
            for &id in &a.jobs {
                let ok = if retry {
                    p.block_on(queue::retry(p.db(), id))?
                } else {
                    p.block_on(queue::cancel(p.db(), id))?
                };
                if ok {
                    changed.push(id)
                } else {
                    unchanged.push(id)
                }
            }
            let verb = if retry { "re-queued" } else { "cancelled" };
            emit(
                &json!({ verb: changed, "unchanged": unchanged }),
                json,
                || {
                    let mut s = format!("{verb} {} jobs", changed.len());
                    if !unchanged.is_empty() {
                        let what = if retry {
                            "not failed, dead or cancelled"
                        } else {
                            "already finished"
                        };
                        s.push_str(&format!("; {} {what}: {unchanged:?}", unchanged.len()));
                    }
                    s
                },
            )
        }
    }
}

/// `phyllo bench screen`: worker processes of this binary.
pub fn bench(a: &BenchScreenArgs) -> Result<()> {
    let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
    let exe = std::env::current_exe().context("cannot find the phyllo binary to start workers")?;
    let input = json!({ "rounds": a.rounds, "mb": a.mb });
    for line in
        phyllo_screen::bench::run(&p, &exe, &a.job_type, a.jobs, &a.workers, &input, a.netns)?
    {
        emit(&serde_json::to_value(&line)?, true, String::new)?;
    }
    Ok(())
}
