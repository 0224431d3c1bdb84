//! `phyllo screen …` and `phyllo bench screen`: flags into the calls of `phyllo-screen`.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use phyllo_screen::acquire::hotfolder::{self, Pattern, WatchOptions};
use phyllo_screen::acquire::rig::Rig;
use phyllo_screen::acquire::{self, AcquireOptions};
use phyllo_screen::campaign::{self, NewCampaign};
use phyllo_screen::worker::{self, WorkerOptions};
use phyllo_screen::{Platform, PlatformSettings, queue, status, watchdog};
use serde_json::json;

use crate::emit;
use crate::screen_args::{
    AcquireArgs, BenchScreenArgs, CampaignCommand, ScreenCommand, ServeArgs, WatchArgs,
};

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
        ScreenCommand::Serve(a) => serve(a),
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
        ScreenCommand::Acquire(a) => acquire(a, json),
        ScreenCommand::Watch(a) => watch(a, json),
        ScreenCommand::Pause(a) | ScreenCommand::Resume(a) => {
            let value = if matches!(command, ScreenCommand::Pause(_)) {
                "paused"
            } else {
                "active"
            };
            let keys: &[&str] = match a.what.as_str() {
                "acquisition" => &["acquisition"],
                "processing" => &["processing"],
                "all" => &["acquisition", "processing"],
                other => anyhow::bail!(
                    "cannot pause or resume '{other}': say acquisition, processing or all"
                ),
            };
            let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
            for k in keys {
                p.block_on(phyllo_screen::platform::set_core(p.db(), k, value))?;
            }
            emit(&json!({ "keys": keys, "state": value }), json, || {
                format!("{}: {value}", keys.join(", "))
            })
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

/// `phyllo screen acquire`.
/// `phyllo bench dashboard`: generate, then time every page; one JSON line each.
pub fn bench_dashboard(a: &crate::screen_args::BenchDashboardArgs) -> Result<()> {
    use phyllo_screen::dashboard::bench;
    phyllo_screen::platform::remove_database(&a.db.db)?;
    let data = std::env::temp_dir().join(format!("phyllo-bench-dashboard-{}", std::process::id()));
    let p = Platform::init(&a.db.db, &data.display().to_string(), None)?;
    let g = bench::generate(&p, a.observations)?;
    crate::commands::line(&g)?;
    for t in bench::time_pages(&p, a.repeats)? {
        crate::commands::line(&t)?;
    }
    let _ = std::fs::remove_dir_all(&data);
    Ok(())
}

fn serve(a: &ServeArgs) -> Result<()> {
    let bind: std::net::SocketAddr = a.bind.parse().with_context(|| {
        format!(
            "--bind {}: give an address and port such as 127.0.0.1:8080",
            a.bind
        )
    })?;
    let token = |var: &str| std::env::var(var).ok().filter(|t| !t.is_empty());
    let auth = phyllo_screen::dashboard::Auth::new(
        token("PHYLLO_DASHBOARD_VIEWER_TOKEN"),
        token("PHYLLO_DASHBOARD_OPERATOR_TOKEN"),
    )?;
    let opts = phyllo_screen::dashboard::ServeOptions { bind, auth };
    opts.auth.check_bind(&bind)?;
    let p = Platform::open(&a.db.db, a.data.as_deref(), 8)?;
    phyllo_screen::dashboard::serve(
        p,
        &opts,
        &|addr| {
            tracing::info!("dashboard on http://{addr}/");
            #[allow(clippy::print_stdout, reason = "the address the dashboard listens on")]
            {
                println!("listening on http://{addr}/");
            }
        },
        phyllo_screen::dashboard::terminated(),
    )?;
    Ok(())
}

fn acquire(a: &AcquireArgs, json: bool) -> Result<()> {
    let rig = Rig::read(&a.rig)?;
    if a.plan {
        let plan = rig.plan();
        let rows: Vec<_> = plan
            .iter()
            .map(|(o, t, xy)| json!({ "order": o, "cycle_positioning_s": t, "xy_moves_s": xy }))
            .collect();
        return emit(
            &json!({ "positions": rig.positions.len(), "orders": rows }),
            json,
            || {
                let mut s = format!(
                    "{} positions; one cycle's positioning time (all moves, settling and the baseline stage) and its X/Y moves alone:\n",
                    rig.positions.len()
                );
                let best = plan.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
                let best_xy = plan.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
                for (o, t, xy) in &plan {
                    s += &format!(
                        "  {:<11} {:>8.1} s ({:+5.1} %)   X/Y {:>7.1} s ({:+5.1} %)\n",
                        format!("{o:?}").to_lowercase(),
                        t,
                        100.0 * (t / best - 1.0),
                        xy,
                        100.0 * (xy / best_xy - 1.0)
                    );
                }
                s
            },
        );
    }
    let name = a.campaign.clone().unwrap_or_default();
    let p = Platform::open(a.db.as_deref().unwrap_or_default(), None, CONNECTIONS)?;
    let c = p.block_on(campaign::find(p.db(), &name))?;
    acquire::check_positions(&rig, &c)?;
    let images = match &a.images {
        Some(d) => d.clone(),
        None if p.data().starts_with("s3://") => anyhow::bail!(
            "the data location is a bucket: say where the images go with --images DIR (a folder the register workers see)"
        ),
        None => std::path::Path::new(p.data()).join("acquired"),
    };
    let st = acquire::prepare(&p, &c, &rig, acquire::start_time_s(&rig))?;
    let devices = acquire::open_devices(&rig, &c, &st)?;
    let stop = worker::stop_on_signal(&p);
    let opts = AcquireOptions {
        images,
        cycles: a.cycles,
        hours: a.hours,
    };
    let stats = acquire::run(&p, &c, &rig, devices, st, &opts, &stop)?;
    emit(&serde_json::to_value(&stats)?, json, || {
        format!(
            "campaign '{}': {} pairs acquired ({} recovered from disk), {} cycles late, last cycle {}",
            name, stats.pairs, stats.recovered, stats.late_cycles, stats.cycle
        )
    })
}

/// `phyllo screen watch`.
fn watch(a: &WatchArgs, json: bool) -> Result<()> {
    let pattern = Pattern::parse(&a.pattern)?;
    let start_s = match (&a.start, pattern.has_timestamp()) {
        (Some(t), _) => hotfolder::parse_timestamp(t)
            .with_context(|| format!("--start {t}: not a timestamp YYYYMMDDTHHMMSS"))?,
        (None, true) => anyhow::bail!(
            "the pattern has {{timestamp}}: give the campaign's start with --start YYYYMMDDTHHMMSS"
        ),
        (None, false) => 0.0,
    };
    let p = Platform::open(&a.db.db, None, CONNECTIONS)?;
    let c = p.block_on(campaign::find(p.db(), &a.campaign))?;
    let stop = worker::stop_on_signal(&p);
    let opts = WatchOptions {
        dir: a.dir.clone(),
        pattern,
        interval_s: a.interval_s,
        settle_s: a.settle_s,
        start_s,
        once: a.once,
    };
    let stats = hotfolder::watch(&p, &c, &opts, &stop)?;
    emit(&serde_json::to_value(&stats)?, json, || {
        format!(
            "{}: {} pairs registered, {} registered before, {} waiting, {} names not matching",
            a.dir.display(),
            stats.registered,
            stats.known,
            stats.waiting,
            stats.unmatched
        )
    })
}

/// `phyllo demo screen`.
pub fn demo(a: &crate::cli::DemoArgs, json: bool) -> Result<()> {
    let out = a.output.clone().unwrap_or_else(|| "out/demo-screen".into());
    if !(a.hours.is_finite() && a.hours > 0.0) {
        anyhow::bail!(
            "--hours must be a positive number of hours, not {}",
            a.hours
        );
    }
    let quiet = json;
    let s = phyllo_screen::acquire::demo::run(&out, a.hours, &|line| {
        if !quiet {
            tracing::info!("{line}");
            #[allow(clippy::print_stderr, reason = "progress of the demo")]
            {
                eprintln!("{line}");
            }
        }
    })?;
    emit(&serde_json::to_value(&s)?, json, || {
        let mut t = format!(
            "{} observations acquired and evaluated in {:.0} s; A3D growth against the simulation:\n",
            s.observations, s.seconds
        );
        for r in &s.rgr {
            t += &format!(
                "  {:<11} {:<5}  measured {:.3} %/h, true {:.3} %/h ({} intervals)\n",
                r.treatment, r.phase, r.measured_percent_per_h, r.true_percent_per_h, r.intervals
            );
        }
        t += &format!(
            "  per-interval RMS error {:.3} %/h; export in {}",
            s.rgr_rms_error_percent_per_h,
            out.join("export").display()
        );
        t
    })
}
