//! `phyllo demo screen`: the whole screening platform on one machine. A simulated 24-well plate
//! (two treatments whose discs grow with known diel rates) is imaged every 1.5 h for 48 h by
//! the simulated rig, on a clock that skips its waits, while two workers and the watchdog
//! evaluate it on SQLite; then the campaign is exported and its growth rates are compared with
//! the simulated ones.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::rig::Rig;
use super::sim::{SimWorld, profile_toml};
use super::{AcquireOptions, PairMeta};
use crate::campaign::{self, NewCampaign};
use crate::error::{Result, ScreenError};
use crate::platform::Platform;
use crate::worker::{self, WorkerOptions};

/// The demo's rig.
pub const RIG: &str = include_str!("../../rigs/sim-24.toml");

/// Mean RGR of one treatment in one light phase, measured and simulated.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseRgr {
    /// Treatment.
    pub treatment: String,
    /// `day` or `night`.
    pub phase: String,
    /// Mean of the exported A3D RGR (%/h).
    pub measured_percent_per_h: f64,
    /// The simulated RGR over the same intervals (%/h).
    pub true_percent_per_h: f64,
    /// Intervals.
    pub intervals: usize,
}

/// What the demo did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoSummary {
    /// Observations acquired and evaluated.
    pub observations: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Per treatment and phase.
    pub rgr: Vec<PhaseRgr>,
    /// RMS of the per-interval RGR error (%/h).
    pub rgr_rms_error_percent_per_h: f64,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn layout() -> String {
    let mut t = String::from("plate,well,treatment,genotype,leaf,position\n");
    for r in ['A', 'B', 'C', 'D'] {
        for c in 1..=6 {
            let treatment = if c <= 3 { "control" } else { "glyphosate" };
            t += &format!("P1,{r}{c},{treatment},Col-0,9,middle\n");
        }
    }
    t
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| ScreenError::io("write", path, e))
}

/// Runs the demo into `out` for `hours` of simulated time on a new SQLite file
/// (`out/screen.db`); `say` gets progress lines.
pub fn run(out: &Path, hours: f64, say: &dyn Fn(&str)) -> Result<DemoSummary> {
    std::fs::create_dir_all(out).map_err(|e| ScreenError::io("create", out, e))?;
    let db_path = out.join("screen.db");
    for ext in ["", "-wal", "-shm"] {
        let f = PathBuf::from(format!("{}{ext}", db_path.display()));
        if f.exists() {
            std::fs::remove_file(&f).map_err(|e| ScreenError::io("remove", &f, e))?;
        }
    }
    run_on(out, &format!("sqlite://{}", db_path.display()), hours, say)
}

/// [`run`] on the database at `url`, which must hold no campaign named `demo` (a new
/// PostgreSQL database, say: the dashboard's tests run on one).
pub fn run_on(out: &Path, url: &str, hours: f64, say: &dyn Fn(&str)) -> Result<DemoSummary> {
    let t0 = Instant::now();
    std::fs::create_dir_all(out).map_err(|e| ScreenError::io("create", out, e))?;
    let data = out.join("data");
    if data.exists() {
        std::fs::remove_dir_all(&data).map_err(|e| ScreenError::io("remove", &data, e))?;
    }
    let url = url.to_string();
    let rig = Rig::parse(RIG, "the demo rig")?;
    let sim = rig.file.sim.clone().unwrap_or_default();
    write(&out.join("rig.toml"), RIG)?;
    write(&out.join("layout.csv"), &layout())?;
    write(
        &out.join("profile.toml"),
        &profile_toml(&sim, rig.baseline_mm()),
    )?;
    let p = Platform::init(&url, &data.display().to_string(), None)?;
    campaign::create(
        &p,
        &NewCampaign {
            name: "demo".into(),
            layout: out.join("layout.csv"),
            config: Some(out.join("profile.toml")),
            rules: None,
        },
    )?;
    let c = p.block_on(campaign::find(p.db(), "demo"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let mut handles = Vec::new();
    for k in 1..=2 {
        let wp = Arc::new(Platform::open(&url, None, 3)?);
        let stop = stop.clone();
        handles.push(std::thread::spawn(move || {
            let opts = WorkerOptions {
                node: format!("demo-worker-{k}"),
                ..WorkerOptions::default()
            };
            worker::run(wp, &opts, &stop).map(|_| ())
        }));
    }
    {
        let dp = Platform::open(&url, None, 2)?;
        let stop = stop.clone();
        handles.push(std::thread::spawn(move || {
            crate::watchdog::run(&dp, Duration::from_secs(2), &stop)
        }));
    }
    say(&format!(
        "acquiring {} wells every {} h for {hours} h (simulated clock), evaluating with two workers",
        rig.positions.len(),
        rig.file.cycle_h
    ));
    let st = super::prepare(&p, &c, &rig, super::start_time_s(&rig))?;
    let devices = super::open_devices(&rig, &c, &st)?;
    let images = data.join("acquired");
    let opts = AcquireOptions {
        images: images.clone(),
        cycles: None,
        hours: Some(hours),
    };
    let acquired = super::run(&p, &c, &rig, devices, st, &opts, &AtomicBool::new(false));
    let pending = || {
        p.block_on(p.db().rows(
            "SELECT COUNT(*) FROM job WHERE state IN ('new', 'error', 'running')",
            &[],
        ))
        .map(|r| r.first().map_or(0, |r| r.i(0)))
    };
    let result = acquired.and_then(|a| {
        say(&format!("acquired {} pairs; evaluating the rest", a.pairs));
        while pending()? > 0 {
            std::thread::sleep(Duration::from_millis(200));
        }
        Ok(a)
    });
    stop.store(true, Ordering::Relaxed);
    for h in handles {
        if let Ok(Err(e)) = h.join() {
            return Err(e);
        }
    }
    let acquired = result?;
    let export = out.join("export");
    let files = campaign::export(&p, "demo", &export)?;
    let (rgr, rms) = compare(&rig, &export, &images.join("demo"))?;
    let summary = DemoSummary {
        observations: acquired.pairs,
        seconds: t0.elapsed().as_secs_f64(),
        rgr,
        rgr_rms_error_percent_per_h: rms,
        files,
    };
    let text = serde_json::to_string_pretty(&summary).map_err(|e| ScreenError::Json {
        what: "demo summary".into(),
        source: e,
    })?;
    write(&out.join("summary.json"), &text)?;
    Ok(summary)
}

/// The exported A3D growth rates against the simulated ones over the same intervals.
fn compare(rig: &Rig, export: &Path, images: &Path) -> Result<(Vec<PhaseRgr>, f64)> {
    let treatments: BTreeMap<(String, String), String> = layout()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            ((f[0].to_string(), f[1].to_string()), f[2].to_string())
        })
        .collect();
    let world = SimWorld::new(rig, &treatments, super::start_time_s(rig))?;
    let obs = phyllo::formats::observations::read(&export.join("observations.csv"))?;
    let growth = phyllo::formats::growth::read(&export.join("growth.csv"))?;
    // Per plant: (time_h, the first image's clock time, plate, well), in time order.
    let mut series: BTreeMap<String, Vec<(f64, f64, String, String)>> = BTreeMap::new();
    for o in obs.iter().filter(|o| o.a3d_mm2.is_some()) {
        let meta = images
            .join(&o.capture)
            .join(format!("{}_{}.json", o.plate, o.well));
        let text = std::fs::read_to_string(&meta).map_err(|e| ScreenError::io("read", &meta, e))?;
        let m: PairMeta = serde_json::from_str(&text).map_err(|e| ScreenError::Json {
            what: meta.display().to_string(),
            source: e,
        })?;
        series.entry(o.plant_id.clone()).or_default().push((
            o.time_h,
            m.frames[0].time_s,
            o.plate.clone(),
            o.well.clone(),
        ));
    }
    for v in series.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let mut phases: BTreeMap<(String, bool), (f64, f64, usize)> = BTreeMap::new();
    let mut sq = 0.0;
    let mut n = 0usize;
    for g in &growth {
        let Some(list) = series.get(&g.plant_id) else {
            continue;
        };
        let Some(k) =
            (1..list.len()).find(|&k| (0.5 * (list[k - 1].0 + list[k].0) - g.time_h).abs() < 1e-6)
        else {
            continue;
        };
        let (a, b) = (&list[k - 1], &list[k]);
        let (Some(aa), Some(ab)) = (
            world.area_mm2(&a.2, &a.3, a.1),
            world.area_mm2(&b.2, &b.3, b.1),
        ) else {
            continue;
        };
        let truth = 100.0 * (ab / aa).ln() / (b.0 - a.0);
        sq += (g.rgr_a3d_percent_per_h - truth).powi(2);
        n += 1;
        let day = world.is_day_h(g.time_h);
        let e = phases
            .entry((g.treatment.clone(), day))
            .or_insert((0.0, 0.0, 0));
        e.0 += g.rgr_a3d_percent_per_h;
        e.1 += truth;
        e.2 += 1;
    }
    let rows = phases
        .into_iter()
        .map(|((treatment, day), (m, t, k))| PhaseRgr {
            treatment,
            phase: if day { "day" } else { "night" }.into(),
            measured_percent_per_h: m / k as f64,
            true_percent_per_h: t / k as f64,
            intervals: k,
        })
        .collect();
    Ok((
        rows,
        if n > 0 {
            (sq / n as f64).sqrt()
        } else {
            f64::NAN
        },
    ))
}
