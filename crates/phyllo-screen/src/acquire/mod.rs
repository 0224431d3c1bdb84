//! Acquisition: the process that drives the camera and the stages over a rig's positions,
//! cycle after cycle, and registers every stereo pair as an observation, where the workflow
//! rules take over (Biskup 2009, Appendix S1: the MASTER computer's image acquisition).
//!
//! Per cycle, per position in the rig's order: move, settle, capture the first image (the mean
//! of `frames` frames), move the baseline stage, settle, capture the second, write both (under
//! a temporary name, synced, then renamed), write the pair's metadata file the same way, and
//! register the observation, its `register` job and the acquisition's progress in one
//! transaction. So a killed acquisition loses no image it wrote (a pair on disk but not in the
//! database is registered when it restarts), registers none twice ((campaign, capture, plate,
//! well) is unique), and resumes at the first position of its cycle not yet registered.
//!
//! `core_state` holds `acquisition` (`active` or `paused`, checked before each position) and
//! `processing` (workers stop claiming while it is `paused`). A cycle that overruns its time is
//! logged and the next starts late rather than overlapping it.
//!
//! Modules: [`devices`] (the traits), [`rig`] (the rig file), [`order`] (position order),
//! [`sim`] (the simulated rig), [`hotfolder`] (pairs written by other software), [`grbl`]
//! (a G-code stage controller on a serial port), [`timelapse`] (the two-camera leaf-angle rig
//! on a schedule), [`demo`] (`phyllo demo screen`).

pub mod demo;
pub mod devices;
pub mod drivers;
pub mod grbl;
pub mod hotfolder;
pub mod order;
pub mod rig;
pub mod sim;
pub mod timelapse;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use phyllo::image::io::{self, DynImage};
use serde::{Deserialize, Serialize};

use self::devices::{Camera, Clock, Frame, Stage, StagePosition};
use self::rig::{Position, Rig};
use crate::campaign::{self, CampaignRow, NewObservation};
use crate::db::{Db, Tx};
use crate::error::{Result, ScreenError};
use crate::platform::Platform;

/// Where an acquisition stands, kept in `core_state` (`acquisition:<campaign id>`) and updated
/// in the transaction that registers each pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AcquisitionState {
    /// The rig file's hash when the campaign started.
    pub rig_hash: String,
    /// The campaign's start on the acquisition clock (s since the epoch).
    pub start_s: f64,
    /// The current cycle (0-based).
    pub cycle: u64,
    /// When the current cycle started (clock s).
    pub cycle_start_s: f64,
    /// The clock at the last registration (s): a simulated clock resumes from it.
    pub clock_s: f64,
    /// The position last registered, as `plate/well`.
    pub last_position: String,
}

/// The metadata file written beside each pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairMeta {
    /// The campaign.
    pub campaign: String,
    /// The capture (cycle) name.
    pub capture: String,
    /// The cycle.
    pub cycle: u64,
    /// Hours since the campaign's start of the cycle's start.
    pub time_h: f64,
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// The first image's file name (in the same folder).
    pub first: String,
    /// The second image's file name.
    pub second: String,
    /// Stage positions of the two images.
    pub positions: [StagePosition; 2],
    /// The frames' metadata (device, exposure start on the clock, exposure).
    pub frames: [devices::FrameMeta; 2],
    /// The rig file's hash.
    pub rig_hash: String,
}

/// The devices of one acquisition.
pub struct Devices {
    /// The camera.
    pub camera: Box<dyn Camera>,
    /// The stage.
    pub stage: Box<dyn Stage>,
    /// The clock.
    pub clock: Arc<dyn Clock>,
}

/// How long an acquisition runs.
#[derive(Clone, Debug, Default)]
pub struct AcquireOptions {
    /// The folder the images are written to; each campaign gets `<images>/<campaign>/`.
    pub images: PathBuf,
    /// Stop after this many cycles of the campaign (counted from its start).
    pub cycles: Option<u64>,
    /// Stop when a cycle would start this many hours after the campaign's start.
    pub hours: Option<f64>,
}

/// What an acquisition did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AcquireStats {
    /// Pairs captured and registered.
    pub pairs: u64,
    /// Pairs found on disk but not in the database at the start, registered then.
    pub recovered: u64,
    /// Cycles that started late because the one before overran.
    pub late_cycles: u64,
    /// The cycle and position it resumed at, when it resumed a campaign.
    pub resumed_at: Option<(u64, String)>,
    /// The last cycle worked on.
    pub cycle: u64,
}

fn state_key(campaign: i64) -> String {
    format!("acquisition:{campaign}")
}

/// The stored state of a campaign's acquisition.
pub async fn state(db: &Db, campaign: i64) -> Result<Option<AcquisitionState>> {
    let rows = db
        .rows(
            "SELECT value FROM core_state WHERE key = $1",
            &[state_key(campaign).into()],
        )
        .await?;
    rows.first()
        .map(|r| {
            serde_json::from_str(&r.s(0)).map_err(|e| ScreenError::Json {
                what: "acquisition state".into(),
                source: e,
            })
        })
        .transpose()
}

async fn save_state(tx: &mut Tx, campaign: i64, s: &AcquisitionState) -> Result<()> {
    let text = serde_json::to_string(s).map_err(|e| ScreenError::Json {
        what: "acquisition state".into(),
        source: e,
    })?;
    tx.exec(
        "DELETE FROM core_state WHERE key = $1",
        &[state_key(campaign).into()],
    )
    .await?;
    tx.exec(
        "INSERT INTO core_state (key, value) VALUES ($1, $2)",
        &[state_key(campaign).into(), text.into()],
    )
    .await?;
    Ok(())
}

/// The capture name of cycle `k`.
pub fn capture_name(k: u64) -> String {
    format!("c{k:04}")
}

/// Checks that every position of `rig` is a well of the campaign's layout; returns the layout's
/// treatment per (plate, well).
pub fn check_positions(
    rig: &Rig,
    c: &CampaignRow,
) -> Result<std::collections::BTreeMap<(String, String), String>> {
    let wells = phyllo::formats::layout::parse_text(&c.layout_csv, Path::new("layout"))?;
    for p in &rig.positions {
        if !wells.contains_key(&(p.plate.clone(), p.well.clone())) {
            return Err(ScreenError::invalid(
                format!("rig position {} {}", p.plate, p.well),
                format!("is not a well of campaign '{}''s layout", c.name),
            ));
        }
    }
    Ok(wells.into_iter().map(|(k, w)| (k, w.treatment)).collect())
}

/// The campaign's acquisition state, created (and stored) at `now_s` when it has none.
pub fn prepare(p: &Platform, c: &CampaignRow, rig: &Rig, now_s: f64) -> Result<AcquisitionState> {
    p.block_on(async {
        if let Some(s) = state(p.db(), c.id).await? {
            return Ok(s);
        }
        let s = AcquisitionState {
            rig_hash: rig.hash.clone(),
            start_s: now_s,
            cycle: 0,
            cycle_start_s: now_s,
            clock_s: now_s,
            last_position: String::new(),
        };
        let mut tx = p.db().begin().await?;
        save_state(&mut tx, c.id, &s).await?;
        tx.commit().await?;
        Ok(s)
    })
}

/// Whether `core_state` key `key` says `paused`.
pub fn paused(p: &Platform, key: &str) -> Result<bool> {
    Ok(p.core(key)?.as_deref() == Some("paused"))
}

/// Runs `f` until it succeeds or fails for good: an error that retrying may cure (the database
/// restarting, unreachable or busy) is retried with a doubling wait, for up to two minutes, so
/// that an acquisition outlives a database restart. Every statement retried here is safe to
/// repeat: registrations are unique by (campaign, capture, plate, well).
fn retry<T>(what: &str, mut f: impl FnMut() -> Result<T>) -> Result<T> {
    let t0 = std::time::Instant::now();
    let mut wait = std::time::Duration::from_millis(100);
    loop {
        match f() {
            Err(e) if e.is_transient() && t0.elapsed() < std::time::Duration::from_secs(120) => {
                tracing::warn!("{what}: {e}; retrying in {wait:?}");
                std::thread::sleep(wait);
                wait = (wait * 2).min(std::time::Duration::from_secs(10));
            }
            r => return r,
        }
    }
}

fn spool(opts: &AcquireOptions, c: &CampaignRow) -> PathBuf {
    opts.images.join(&c.name)
}

/// Writes `bytes` to `dir/name` under a temporary name, syncs it and renames it into place.
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| ScreenError::io("create", dir, e))?;
    let dest = dir.join(name);
    crate::blob::write_then_rename(&dir.join(format!(".{name}.tmp")), &dest, bytes)?;
    Ok(dest)
}

fn encode(frame: &Frame, name: &Path) -> Result<Vec<u8>> {
    let img: &DynImage = &frame.image;
    Ok(io::encode_png(img, name).map_err(phyllo::Error::from)?)
}

/// Registers the pairs of the spool folder that have their metadata file but no observation
/// (written before a crash); removes the temporary files of unfinished writes. Returns how
/// many it registered.
fn recover(p: &Platform, c: &CampaignRow, dir: &Path) -> Result<u64> {
    if !dir.is_dir() {
        return Ok(0);
    }
    let mut metas = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = std::fs::read_dir(&d).map_err(|e| ScreenError::io("read", &d, e))?;
        for e in entries.flatten() {
            let path = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if path.is_dir() {
                stack.push(path);
            } else if name.starts_with('.') && name.ends_with(".tmp") {
                std::fs::remove_file(&path).map_err(|e| ScreenError::io("remove", &path, e))?;
            } else if name.ends_with(".json") {
                metas.push(path);
            }
        }
    }
    metas.sort();
    let max_attempts = p.settings().max_attempts;
    let known: std::collections::BTreeSet<(String, String, String)> = p
        .block_on(p.db().rows(
            "SELECT capture, plate, well FROM observation WHERE campaign_id = $1",
            &[c.id.into()],
        ))?
        .iter()
        .map(|r| (r.s(0), r.s(1), r.s(2)))
        .collect();
    let mut n = 0;
    for m in metas {
        let text = std::fs::read_to_string(&m).map_err(|e| ScreenError::io("read", &m, e))?;
        let meta: PairMeta = serde_json::from_str(&text).map_err(|e| {
            ScreenError::invalid(
                m.display().to_string(),
                format!("not a pair metadata file: {e}"),
            )
        })?;
        if known.contains(&(meta.capture.clone(), meta.plate.clone(), meta.well.clone())) {
            continue;
        }
        let folder = m.parent().unwrap_or(dir);
        let row = NewObservation {
            capture: meta.capture.clone(),
            time_h: meta.time_h,
            plate: meta.plate.clone(),
            well: meta.well.clone(),
            first: folder.join(&meta.first),
            second: folder.join(&meta.second),
            references: None,
        };
        let added = p.block_on(async {
            let mut tx = p.db().begin().await?;
            let id = campaign::insert_observation(&mut tx, c, &row, max_attempts).await?;
            tx.commit().await?;
            Ok::<_, ScreenError>(id)
        })?;
        if added.is_some() {
            n += 1;
            p.log(
                "warn",
                "acquisition",
                None,
                &format!(
                    "registered {} {} of {} found on disk but not in the database (written before a crash)",
                    meta.plate, meta.well, meta.capture
                ),
            )?;
        }
    }
    Ok(n)
}

/// The positions of cycle `capture` already registered.
async fn registered(db: &Db, c: &CampaignRow, capture: &str) -> Result<Vec<(String, String)>> {
    Ok(db
        .rows(
            "SELECT plate, well FROM observation WHERE campaign_id = $1 AND capture = $2",
            &[c.id.into(), capture.into()],
        )
        .await?
        .iter()
        .map(|r| (r.s(0), r.s(1)))
        .collect())
}

/// Waits on `clock` until `until_s`, in steps of at most half a wall second, so that a stop
/// request gets through (a clock that skips waits jumps at once).
fn wait_until(clock: &dyn Clock, until_s: f64, stop: &AtomicBool) {
    loop {
        let left = until_s - clock.now_s();
        if left <= 0.0 || stop.load(Ordering::Relaxed) {
            return;
        }
        let speed = clock.speed();
        clock.sleep_s(if speed == 0.0 {
            left
        } else {
            left.min(0.5 * speed)
        });
    }
}

/// The clock time (s) at which a campaign with no acquisition state starts: the simulated
/// rig's start time of day on day 0 of its clock, or now.
pub fn start_time_s(rig: &Rig) -> f64 {
    match &rig.file.sim {
        Some(s) if rig.file.camera.driver == "sim" => s.start_clock_h * 3600.0,
        _ => devices::WallClock.now_s(),
    }
}

/// The devices that `rig` names, on the clock of state `st` (a simulated clock resumes at
/// `st.clock_s`). The simulated camera needs the simulated stage, whose position it renders.
pub fn open_devices(rig: &Rig, c: &CampaignRow, st: &AcquisitionState) -> Result<Devices> {
    let treatments = check_positions(rig, c)?;
    let f = &rig.file;
    match (f.camera.driver.as_str(), f.stage.driver.as_str()) {
        ("sim", "sim") => {
            let speed = f.sim.as_ref().map_or(0.0, |s| s.speed);
            let clock: Arc<dyn Clock> = Arc::new(sim::SimClock::new(st.clock_s, speed));
            let world = Arc::new(sim::SimWorld::new(rig, &treatments, st.start_s)?);
            let stage = sim::SimStage::new(rig, clock.clone());
            let camera = sim::SimCamera::new(world, clock.clone(), stage.shared_position());
            Ok(Devices {
                camera: Box::new(camera),
                stage: Box::new(stage),
                clock,
            })
        }
        ("sim", other) => Err(ScreenError::invalid(
            "rig: camera.driver",
            format!(
                "the sim camera renders the sim stage's position; it cannot ride the '{other}' stage"
            ),
        )),
        (_, stage) => {
            let clock: Arc<dyn Clock> = Arc::new(devices::WallClock);
            let camera = drivers::open_camera(&f.camera, clock.clone())?;
            let stage: Box<dyn Stage> = if stage == "grbl" {
                Box::new(grbl::Grbl::open(&f.stage.port, f.stage.baud)?)
            } else {
                // A real camera on the simulated stage: moves take their time, nothing moves.
                Box::new(sim::SimStage::new(rig, clock.clone()))
            };
            Ok(Devices {
                camera,
                stage,
                clock,
            })
        }
    }
}

/// Runs the acquisition of campaign `c` with `rig` and `devices` until the options' end or
/// `stop`. `state` is what [`prepare`] returned; the clock should stand at `state.clock_s` or
/// later.
pub fn run(
    p: &Platform,
    c: &CampaignRow,
    rig: &Rig,
    mut devices: Devices,
    mut st: AcquisitionState,
    opts: &AcquireOptions,
    stop: &AtomicBool,
) -> Result<AcquireStats> {
    check_positions(rig, c)?;
    if st.rig_hash != rig.hash {
        p.log(
            "warn",
            "acquisition",
            None,
            &format!(
                "campaign '{}' started with another rig file (hash {}); carrying on with {}",
                c.name, st.rig_hash, rig.hash
            ),
        )?;
        st.rig_hash = rig.hash.clone();
    }
    let dir = spool(opts, c);
    let mut stats = AcquireStats {
        recovered: recover(p, c, &dir)?,
        ..AcquireStats::default()
    };
    let clock = devices.clock.clone();
    let cycle_s = rig.cycle_s();
    let baseline = rig.baseline_mm();
    let settle = rig.file.settle_s;
    let max_attempts = p.settings().max_attempts;
    // Where to start: the stored cycle, or the next one when it is complete.
    let done = p.block_on(registered(p.db(), c, &capture_name(st.cycle)))?;
    let mut first_cycle = true;
    if done.len() >= rig.positions.len() {
        st.cycle += 1;
        first_cycle = false;
    } else if !done.is_empty() {
        let next = rig
            .positions
            .iter()
            .find(|q| !done.contains(&(q.plate.clone(), q.well.clone())))
            .map(|q| format!("{}/{}", q.plate, q.well))
            .unwrap_or_default();
        stats.resumed_at = Some((st.cycle, next));
    }
    loop {
        let k = st.cycle;
        let scheduled = st.start_s + k as f64 * cycle_s;
        if opts.cycles.is_some_and(|n| k >= n)
            || opts
                .hours
                .is_some_and(|h| scheduled - st.start_s > h * 3600.0 + 1e-6)
            || stop.load(Ordering::Relaxed)
        {
            break;
        }
        stats.cycle = k;
        let capture = capture_name(k);
        let done = retry("read the cycle", || {
            p.block_on(registered(p.db(), c, &capture))
        })?;
        if done.is_empty() || !first_cycle {
            // A new cycle: wait for its time; when the last one overran, start now, late.
            wait_until(&*clock, scheduled, stop);
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let now = clock.now_s();
            if k > 0 && now > scheduled + 1.0 {
                stats.late_cycles += 1;
                p.log(
                    "warn",
                    "acquisition",
                    None,
                    &format!(
                        "campaign '{}': cycle {k} starts {:.0} s late; the cycle before took longer than the cycle time of {:.0} s",
                        c.name,
                        now - scheduled,
                        cycle_s
                    ),
                )?;
            }
            st.cycle_start_s = now.max(scheduled);
            st.clock_s = now;
            retry("start the cycle", || {
                p.block_on(async {
                    let mut tx = p.db().begin().await?;
                    save_state(&mut tx, c.id, &st).await?;
                    tx.commit().await
                })
            })?;
        }
        first_cycle = false;
        let time_h = (st.cycle_start_s - st.start_s) / 3600.0;
        for pos in &rig.positions {
            if done.contains(&(pos.plate.clone(), pos.well.clone())) {
                continue;
            }
            while !stop.load(Ordering::Relaxed)
                && retry("read core_state", || paused(p, "acquisition"))?
            {
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(stats);
            }
            let meta = capture_pair(
                &mut devices,
                pos,
                baseline,
                settle,
                rig,
                &dir,
                &capture,
                k,
                time_h,
                c,
            )?;
            let folder = dir.join(&capture);
            let row = NewObservation {
                capture: capture.clone(),
                time_h,
                plate: pos.plate.clone(),
                well: pos.well.clone(),
                first: folder.join(&meta.first),
                second: folder.join(&meta.second),
                references: None,
            };
            st.clock_s = clock.now_s();
            st.last_position = format!("{}/{}", pos.plate, pos.well);
            retry("register the pair", || {
                p.block_on(async {
                    let mut tx = p.db().begin().await?;
                    campaign::insert_observation(&mut tx, c, &row, max_attempts).await?;
                    save_state(&mut tx, c.id, &st).await?;
                    tx.commit().await
                })
            })?;
            stats.pairs += 1;
        }
        st.cycle += 1;
    }
    Ok(stats)
}

/// Moves to `pos`, captures both images, writes them and their metadata file; returns the
/// metadata.
#[allow(clippy::too_many_arguments)]
fn capture_pair(
    d: &mut Devices,
    pos: &Position,
    baseline: f64,
    settle: f64,
    rig: &Rig,
    dir: &Path,
    capture: &str,
    cycle: u64,
    time_h: f64,
    c: &CampaignRow,
) -> Result<PairMeta> {
    let first_at = StagePosition {
        x_mm: pos.x_mm,
        y_mm: pos.y_mm,
        x2_mm: 0.0,
    };
    let second_at = StagePosition {
        x2_mm: baseline,
        ..first_at
    };
    let exposure = &rig.file.exposure;
    d.stage.move_to(first_at)?;
    d.clock.sleep_s(settle);
    let f1 = d.camera.capture(exposure)?;
    d.stage.move_to(second_at)?;
    d.clock.sleep_s(settle);
    let f2 = d.camera.capture(exposure)?;
    let folder = dir.join(capture);
    let ext = rig.file.format.extension();
    let stem = format!("{}_{}", pos.plate, pos.well);
    let names = [format!("{stem}_1.{ext}"), format!("{stem}_2.{ext}")];
    for (f, n) in [&f1, &f2].into_iter().zip(&names) {
        let bytes = encode(f, &folder.join(n))?;
        write_atomic(&folder, n, &bytes)?;
    }
    let meta = PairMeta {
        campaign: c.name.clone(),
        capture: capture.to_string(),
        cycle,
        time_h,
        plate: pos.plate.clone(),
        well: pos.well.clone(),
        first: names[0].clone(),
        second: names[1].clone(),
        positions: [first_at, second_at],
        frames: [f1.meta, f2.meta],
        rig_hash: rig.hash.clone(),
    };
    let text = serde_json::to_vec_pretty(&meta).map_err(|e| ScreenError::Json {
        what: "pair metadata".into(),
        source: e,
    })?;
    write_atomic(&folder, &format!("{stem}.json"), &text)?;
    Ok(meta)
}
