//! Acquisition end to end: the simulated rig feeds a campaign while workers and the watchdog
//! evaluate it; a killed acquisition resumes without losing or doubling a pair; a hot folder
//! ingests pairs another process writes. The campaign tests print their figures.

#![allow(
    clippy::print_stderr,
    reason = "test code: the figures go to the test's output"
)]

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::screen::{Backend, TestDb, signal, wait_child, wait_for};
use common::{ok, s, scratch, stderr};
use phyllo::formats::{growth, observations};
use phyllo_screen::acquire::rig::Rig;
use phyllo_screen::acquire::sim::{SimWorld, profile_toml};
use phyllo_screen::acquire::{PairMeta, capture_name};

/// Held by a simulated 72 h campaign while it runs.
static ONE_CAMPAIGN: std::sync::Mutex<()> = std::sync::Mutex::new(());

const SIM_RIG: &str = include_str!("../../phyllo-screen/rigs/sim-24.toml");

/// The layout of the simulated plate: columns 1–3 control, 4–6 glyphosate.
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

/// Writes the rig (with `edit` applied), the layout and the rig's profile into `dir`, creates
/// campaign `name`; returns the rig's path.
fn campaign(db: &TestDb, dir: &Path, name: &str, rig_text: &str) -> PathBuf {
    let rig_path = dir.join("rig.toml");
    std::fs::write(&rig_path, rig_text).expect("write the rig");
    let rig = Rig::read(&rig_path).expect("the rig");
    let sim = rig.file.sim.clone().expect("a sim rig");
    std::fs::write(dir.join("layout.csv"), layout()).expect("layout");
    std::fs::write(
        dir.join("profile.toml"),
        profile_toml(&sim, rig.baseline_mm()),
    )
    .expect("profile");
    ok(&db.cmd(&[
        "campaign",
        "create",
        "--name",
        name,
        "--layout",
        &s(&dir.join("layout.csv")),
        "--config",
        &s(&dir.join("profile.toml")),
    ]));
    rig_path
}

/// The treatments of the layout, per (plate, well).
fn treatments() -> BTreeMap<(String, String), String> {
    layout()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            ((f[0].to_string(), f[1].to_string()), f[2].to_string())
        })
        .collect()
}

/// Every pair metadata file under the campaign's image folder, by (capture, plate, well).
fn metas(images: &Path) -> BTreeMap<(String, String, String), (PathBuf, PairMeta)> {
    let mut out = BTreeMap::new();
    let Ok(caps) = std::fs::read_dir(images) else {
        return out;
    };
    for c in caps.flatten() {
        for f in std::fs::read_dir(c.path())
            .expect("capture folder")
            .flatten()
        {
            let p = f.path();
            if p.extension().is_some_and(|e| e == "json") {
                let m: PairMeta = serde_json::from_str(&std::fs::read_to_string(&p).expect("meta"))
                    .expect("meta json");
                out.insert(
                    (m.capture.clone(), m.plate.clone(), m.well.clone()),
                    (c.path(), m),
                );
            }
        }
    }
    out
}

/// A 72 h campaign of one 24-well plate (two treatments, cycle 1.5 h, diel RGR, water sinking
/// 5 mm) acquired by the simulated rig while two workers and the watchdog evaluate it: every
/// observation is accounted for, and the A3D growth rates match the simulated ones.
fn simulated_campaign(backend: Backend, name: &str) {
    // One campaign at a time: each is timed against the 10-minute bar.
    let _one = ONE_CAMPAIGN.lock().unwrap_or_else(|e| e.into_inner());
    let t0 = Instant::now();
    let dir = scratch(name);
    let db = TestDb::fresh(backend, name, &dir, false);
    db.init("lease_s = 20\nmax_attempts = 3\n");
    let rig_path = campaign(&db, &dir, "sim72", SIM_RIG);
    let rig = Rig::read(&rig_path).expect("rig");
    let mut acq = db.spawn(
        "acquire",
        &[
            "--campaign",
            "sim72",
            "--rig",
            &s(&rig_path),
            "--hours",
            "72",
        ],
        "acquire.log",
    );
    let mut workers: Vec<_> = (1..=2)
        .map(|k| {
            db.spawn(
                "worker",
                &["--node", &format!("w{k}")],
                &format!("w{k}.log"),
            )
        })
        .collect();
    let mut dog = db.spawn("watchdog", &["--interval-s", "2"], "watchdog.log");
    let st = wait_child(&mut acq, Duration::from_secs(540), "the acquisition");
    assert!(
        st.success(),
        "acquisition failed: {}",
        std::fs::read_to_string(dir.join("acquire.log")).unwrap_or_default()
    );
    let cycles = 49; // 0 h, 1.5 h, …, 72 h
    let expected = cycles * rig.positions.len() as i64;
    let p = db.open();
    assert_eq!(
        db.count(&p, "SELECT COUNT(*) FROM observation", &[]),
        expected
    );
    wait_for(
        Duration::from_secs(540) - t0.elapsed().min(Duration::from_secs(500)),
        "the workers to finish",
        || {
            db.count(
                &p,
                "SELECT COUNT(*) FROM job WHERE state NOT IN ('done', 'invalid')",
                &[],
            ) == 0
        },
    );
    for w in &workers {
        signal(w, "TERM");
    }
    for w in &mut workers {
        assert!(wait_child(w, Duration::from_secs(60), "a worker").success());
    }
    signal(&dog, "TERM");
    let _ = wait_child(&mut dog, Duration::from_secs(30), "the watchdog");
    // Every observation measured: none failed, none invalid (every well holds a disc).
    assert_eq!(
        db.count(
            &p,
            "SELECT COUNT(*) FROM observation WHERE status = 'measured'",
            &[]
        ),
        expected
    );
    let out = dir.join("export");
    ok(&db.cmd(&["export", "--campaign", "sim72", "-o", &s(&out)]));
    let obs = observations::read(&out.join("observations.csv")).expect("observations.csv");
    assert_eq!(obs.len() as i64, expected);
    // The truth: the simulated areas at the moments the first images were taken.
    let world = SimWorld::new(&rig, &treatments(), 0.0).expect("world");
    let images = db.data.join("acquired").join("sim72");
    let meta = metas(&images);
    assert_eq!(meta.len() as i64, expected, "one metadata file per pair");
    let mut plant_well: BTreeMap<String, (String, String)> = BTreeMap::new();
    let mut series: BTreeMap<String, Vec<(f64, f64, f64)>> = BTreeMap::new(); // (time_h, shot_s, a3d)
    let mut area_err = Vec::new();
    for o in &obs {
        plant_well.insert(o.plant_id.clone(), (o.plate.clone(), o.well.clone()));
        let m = &meta[&(o.capture.clone(), o.plate.clone(), o.well.clone())].1;
        let shot = m.frames[0].time_s;
        let a3d = o.a3d_mm2.expect("A3D");
        let truth = world.area_mm2(&o.plate, &o.well, shot).expect("true area");
        area_err.push(a3d / truth - 1.0);
        series
            .entry(o.plant_id.clone())
            .or_default()
            .push((o.time_h, shot, a3d));
    }
    assert_eq!(plant_well.len(), 24, "one plant per well");
    for v in series.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let g = growth::read(&out.join("growth.csv")).expect("growth.csv");
    assert_eq!(g.len(), 24 * (cycles as usize - 1));
    let mut errs = Vec::new();
    // Sums of (measured, true, count) per (treatment, day) and per (plant, day).
    let mut phase: BTreeMap<(String, bool), (f64, f64, usize)> = BTreeMap::new();
    let mut plant_phase: BTreeMap<(String, bool), (f64, f64, usize)> = BTreeMap::new();
    for row in &g {
        let list = &series[&row.plant_id];
        let k = (1..list.len())
            .find(|&k| (0.5 * (list[k - 1].0 + list[k].0) - row.time_h).abs() < 1e-6)
            .expect("the interval of a growth row");
        let (a, b) = (list[k - 1], list[k]);
        let (plate, well) = &plant_well[&row.plant_id];
        let true_rgr = 100.0
            * (world.area_mm2(plate, well, b.1).expect("area")
                / world.area_mm2(plate, well, a.1).expect("area"))
            .ln()
            / (b.0 - a.0);
        errs.push(row.rgr_a3d_percent_per_h - true_rgr);
        let day = world.is_day_h(row.time_h);
        for (map, key) in [
            (&mut phase, row.treatment.clone()),
            (&mut plant_phase, row.plant_id.clone()),
        ] {
            let slot = map.entry((key, day)).or_insert((0.0, 0.0, 0));
            slot.0 += row.rgr_a3d_percent_per_h;
            slot.1 += true_rgr;
            slot.2 += 1;
        }
    }
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    let worst = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let mean_area = area_err.iter().sum::<f64>() / area_err.len() as f64;
    let worst_area = area_err.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let worst_plant = plant_phase
        .values()
        .map(|(m, t, n)| ((m - t) / *n as f64).abs())
        .fold(0.0f64, f64::max);
    eprintln!(
        "{name}: {expected} observations in {:.0} s; A3D/true − 1: mean {:+.3} %, worst {:.3} %; \
         RGR error per interval: RMS {rms:.3} %/h, worst {worst:.3} %/h; \
         per plant and phase: worst {worst_plant:.3} %/h",
        t0.elapsed().as_secs_f64(),
        100.0 * mean_area,
        100.0 * worst_area
    );
    for ((t, day), (m, tr, n)) in &phase {
        let (m, tr) = (m / *n as f64, tr / *n as f64);
        let when = if *day { "day" } else { "night" };
        eprintln!("  {t} {when}: measured {m:.3} %/h, true {tr:.3} %/h ({n} intervals)");
        assert!(
            (m - tr).abs() < 0.05,
            "{t} {when}: mean RGR {m:.3} vs true {tr:.3} %/h"
        );
    }
    assert!(
        worst_plant < 0.1,
        "a plant's mean RGR in one phase is off by {worst_plant:.3} %/h"
    );
    // 320 × 240 images: each A3D carries about 0.3 % of edge noise.
    assert!(rms < 0.15, "RGR RMS error per interval {rms:.3} %/h");
    assert!(
        t0.elapsed() < Duration::from_secs(600),
        "the campaign took {:?}",
        t0.elapsed()
    );
}

#[test]
fn sqlite_simulated_72h_campaign_matches_the_true_growth() {
    simulated_campaign(Backend::Sqlite, "acq72_sqlite");
}

#[test]
fn postgres_simulated_72h_campaign_matches_the_true_growth() {
    simulated_campaign(Backend::Postgres, "acq72_pg");
}

/// The acquisition is killed (SIGKILL) four times mid-cycle and restarted: no image written is
/// lost (every pair on disk is registered), none is registered twice, and each restart resumes
/// at the right position (each cycle's observations were registered in the rig's order).
#[test]
fn killed_acquisition_resumes_where_it_stopped() {
    let name = "acq_kill";
    let dir = scratch(name);
    let db = TestDb::fresh(Backend::Sqlite, name, &dir, false);
    db.init("");
    // Eight wells, six cycles; small images so that a pair takes a few tens of milliseconds.
    let rig_text = SIM_RIG
        .replace("pitch_mm = 19.3\n", "pitch_mm = 19.3\nwells = [\"A1\", \"A2\", \"A3\", \"A4\", \"B4\", \"B5\", \"C1\", \"D6\"]\n")
;
    let rig_path = campaign(&db, &dir, "kill", &rig_text);
    let rig = Rig::read(&rig_path).expect("rig");
    let n = rig.positions.len() as i64;
    let total = 6 * n;
    let p = db.open();
    let count = || db.count(&p, "SELECT COUNT(*) FROM observation", &[]);
    let args = [
        "--campaign",
        "kill",
        "--rig",
        &s(&rig_path),
        "--cycles",
        "6",
    ];
    for (k, at) in [3i64, 11, 20, 37].into_iter().enumerate() {
        let mut acq = db.spawn("acquire", &args, &format!("acquire{k}.log"));
        wait_for(Duration::from_secs(120), "pairs to be registered", || {
            count() >= at
        });
        signal(&acq, "KILL");
        let _ = acq.wait();
    }
    let out = db.cmd(&[
        "acquire",
        "--campaign",
        "kill",
        "--rig",
        &s(&rig_path),
        "--cycles",
        "6",
    ]);
    ok(&out);
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stats json");
    assert_eq!(count(), total, "{stats}");
    // None twice (the unique key would refuse it), none beyond the six cycles.
    let rows = p
        .block_on(p.db().rows(
            "SELECT capture, plate, well, source_first, source_second FROM observation ORDER BY id",
            &[],
        ))
        .expect("observations");
    let keys: BTreeSet<(String, String, String)> =
        rows.iter().map(|r| (r.s(0), r.s(1), r.s(2))).collect();
    assert_eq!(keys.len() as i64, total);
    for c in 0..6 {
        for q in &rig.positions {
            assert!(keys.contains(&(capture_name(c), q.plate.clone(), q.well.clone())));
        }
    }
    // No image lost: every pair on disk is registered, every registered image exists.
    let images = db.data.join("acquired").join("kill");
    let on_disk = metas(&images);
    assert_eq!(on_disk.len() as i64, total);
    for r in &rows {
        let key = (r.s(0), r.s(1), r.s(2));
        let (folder, m) = &on_disk[&key];
        assert_eq!(PathBuf::from(r.s(3)), folder.join(&m.first));
        assert_eq!(PathBuf::from(r.s(4)), folder.join(&m.second));
        assert!(Path::new(&r.s(3)).is_file() && Path::new(&r.s(4)).is_file());
    }
    let tmp: Vec<_> = walk(&images)
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(tmp.is_empty(), "unfinished files left: {tmp:?}");
    // Resumed at the right position: within each cycle, the registration order is the tour.
    for c in 0..6 {
        let order: Vec<(String, String)> = rows
            .iter()
            .filter(|r| r.s(0) == capture_name(c))
            .map(|r| (r.s(1), r.s(2)))
            .collect();
        let tour: Vec<(String, String)> = rig
            .positions
            .iter()
            .map(|q| (q.plate.clone(), q.well.clone()))
            .collect();
        assert_eq!(order, tour, "cycle {c}");
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path());
            }
        }
    }
    out
}

/// 2,000 pairs written by another process into a hot folder (most copied in one go, some
/// renamed into place, some written slowly with a pause longer than the settling time) while
/// the watcher is killed and restarted: none missed, none registered twice.
#[test]
fn hot_folder_ingests_2000_pairs_exactly_once() {
    let name = "acq_watch";
    let dir = scratch(name);
    let db = TestDb::fresh(Backend::Sqlite, name, &dir, false);
    db.init("");
    std::fs::write(dir.join("layout.csv"), layout()).expect("layout");
    ok(&db.cmd(&[
        "campaign",
        "create",
        "--name",
        "hot",
        "--layout",
        &s(&dir.join("layout.csv")),
    ]));
    let hot = dir.join("hot");
    std::fs::create_dir_all(&hot).expect("hot folder");
    // One small PNG, written under 4,000 names.
    let png = dir.join("one.png");
    let img = phyllo::image::Image::from_fn(64, 48, |x, y| ((x * 7 + y * 13) % 251) as u8);
    phyllo::image::io::write(&png, &phyllo::image::io::DynImage::GrayU8(img)).expect("png");
    let len = std::fs::metadata(&png).expect("png size").len();
    let half = len / 2;
    // The writer: pairs by cycle and well; the second image of every 14th pair written slowly
    // in two halves with a 1.5 s pause, every 3rd file renamed into place, the rest copied.
    let mut script = String::from("set -e\n");
    let wells: Vec<String> = layout()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap_or_default().to_string())
        .collect();
    let mut k = 0;
    let mut pairs = Vec::new();
    'outer: for c in 0..84 {
        for w in &wells {
            if pairs.len() == 2000 {
                break 'outer;
            }
            let t = c as f64 * 1.5;
            pairs.push((format!("{t}"), w.clone()));
            for img in 1..=2 {
                let dest = hot.join(format!("P1_{w}_{t}h_{img}.png"));
                let d = s(&dest);
                let src = s(&png);
                if img == 2 && k % 14 == 0 {
                    script += &format!(
                        "( head -c {half} {src} > {d}; sleep 1.5; tail -c +{} {src} >> {d} ) &\n",
                        half + 1
                    );
                } else if k % 3 == 0 {
                    script += &format!("cp {src} {d}.part && mv {d}.part {d}\n");
                } else {
                    script += &format!("cp {src} {d}\n");
                }
            }
            k += 1;
            if k % 250 == 0 {
                script += "sleep 0.3\n";
            }
        }
    }
    script += "wait\n";
    let writer_script = dir.join("writer.sh");
    std::fs::write(&writer_script, script).expect("script");
    let mut writer = Command::new("bash")
        .arg(&writer_script)
        .spawn()
        .expect("the writer");
    let p = db.open();
    let count = || db.count(&p, "SELECT COUNT(*) FROM observation", &[]);
    let watch = |log: &str| {
        db.spawn(
            "watch",
            &[
                "--campaign",
                "hot",
                &s(&hot),
                "--pattern",
                "{plate}_{well}_{time_h}h_{image}.png",
                "--interval-s",
                "0.3",
                "--settle-s",
                "0.5",
            ],
            log,
        )
    };
    let mut w1 = watch("watch1.log");
    wait_for(
        Duration::from_secs(120),
        "a first part to be registered",
        || count() >= 500,
    );
    signal(&w1, "KILL");
    let _ = w1.wait();
    let mut w2 = watch("watch2.log");
    assert!(wait_child(&mut writer, Duration::from_secs(180), "the writer").success());
    wait_for(
        Duration::from_secs(120),
        "every pair to be registered",
        || count() >= 2000,
    );
    // Give it a few more scans: nothing more may come.
    std::thread::sleep(Duration::from_secs(2));
    signal(&w2, "TERM");
    assert!(wait_child(&mut w2, Duration::from_secs(30), "the watcher").success());
    assert_eq!(count(), 2000);
    let rows = p
        .block_on(p.db().rows(
            "SELECT capture, time_h, plate, well, source_first, source_second FROM observation",
            &[],
        ))
        .expect("observations");
    let mut seen = BTreeSet::new();
    for r in &rows {
        let (cap, w) = (r.s(0), r.s(3));
        assert!((r.f(1) - cap.parse::<f64>().expect("time")).abs() < 1e-9);
        assert_eq!(
            PathBuf::from(r.s(4)),
            hot.join(format!("P1_{w}_{cap}h_1.png"))
        );
        assert_eq!(
            PathBuf::from(r.s(5)),
            hot.join(format!("P1_{w}_{cap}h_2.png"))
        );
        // Every registered file is whole (a half-written one was never taken).
        assert_eq!(std::fs::metadata(r.s(5)).expect("file").len(), len);
        assert!(seen.insert((cap, w)), "registered twice");
    }
    for pr in &pairs {
        assert!(seen.contains(pr), "missed {pr:?}");
    }
    // A last pass registers nothing new.
    let again = db.cmd(&[
        "watch",
        "--campaign",
        "hot",
        &s(&hot),
        "--pattern",
        "{plate}_{well}_{time_h}h_{image}.png",
        "--once",
        "--interval-s",
        "0.1",
        "--settle-s",
        "0",
    ]);
    ok(&again);
    let st: serde_json::Value = serde_json::from_slice(&again.stdout).expect("json");
    assert_eq!(st["registered"], 0, "{st}");
    assert_eq!(count(), 2000);
}

/// A misconfigured rig is a clear error (exit 1) before anything moves.
#[test]
fn bad_rig_files_are_clear_errors() {
    let dir = scratch("acq_bad_rig");
    for (what, text, needle) in [
        (
            "unknown device",
            SIM_RIG.replace("[camera]\ndriver = \"sim\"", "[camera]\ndriver = \"canon\""),
            "unknown driver 'canon'",
        ),
        (
            "outside limits",
            SIM_RIG.replace("a1_mm = [20, 20]", "a1_mm = [-5, 20]"),
            "outside the stage limits",
        ),
        (
            "no baseline",
            SIM_RIG.replace("[baseline]\nmm = 20\n", ""),
            "baseline: missing",
        ),
        (
            "not built",
            SIM_RIG.replace(
                "[camera]\ndriver = \"sim\"",
                "[camera]\ndriver = \"aravis\"",
            ),
            "aravis",
        ),
    ] {
        let path = dir.join(format!("{}.toml", what.replace(' ', "_")));
        std::fs::write(&path, text).expect("rig");
        let out = common::phyllo(&["screen", "acquire", "--plan", "--rig", &s(&path)]);
        assert_eq!(out.status.code(), Some(1), "{what}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains(&s(&path)) && e.contains(needle), "{what}: {e}");
    }
    // The example 4-plate rig plans: the optimal order beats raster order.
    let plan = common::phyllo(&[
        "--json",
        "screen",
        "acquire",
        "--plan",
        "--rig",
        "../phyllo-screen/rigs/growscreen-4x24.toml",
    ]);
    ok(&plan);
    let v: serde_json::Value = serde_json::from_slice(&plan.stdout).expect("plan json");
    let t = |o: &str| {
        v["orders"]
            .as_array()
            .and_then(|a| a.iter().find(|r| r["order"] == o))
            .and_then(|r| r["cycle_positioning_s"].as_f64())
            .expect("order")
    };
    assert_eq!(v["positions"], 96);
    assert!(
        t("optimal") < t("raster") && t("optimal") <= t("dijkstra"),
        "{v}"
    );
}

/// A cycle time shorter than one pass over the positions: each cycle starts late, when the
/// one before has ended, and says so; no two cycles overlap. With processing paused, a worker
/// claims nothing until it is resumed; with acquisition paused, nothing is acquired.
#[test]
fn overrunning_cycles_start_late_and_pauses_hold() {
    let name = "acq_overrun";
    let dir = scratch(name);
    let db = TestDb::fresh(Backend::Sqlite, name, &dir, false);
    db.init("");
    // Four wells take about 18 s of stage time per cycle; the cycle time is 10 s.
    let rig_text = SIM_RIG
        .replace("cycle_h = 1.5", "cycle_h = 0.002778")
        .replace(
            "pitch_mm = 19.3\n",
            "pitch_mm = 19.3\nwells = [\"A1\", \"A2\", \"B1\", \"B2\"]\n",
        );
    let rig_path = campaign(&db, &dir, "late", &rig_text);
    let p = db.open();
    ok(&db.cmd(&["pause", "processing"]));
    let mut worker = db.spawn("worker", &["--exit-when-idle"], "worker.log");
    let out = db.cmd(&[
        "acquire",
        "--campaign",
        "late",
        "--rig",
        &s(&rig_path),
        "--cycles",
        "3",
    ]);
    ok(&out);
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stats");
    assert_eq!(stats["pairs"], 12, "{stats}");
    assert_eq!(stats["late_cycles"], 2, "{stats}");
    let warned = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE source = 'acquisition' AND message LIKE '%starts%late%'",
        &[],
    );
    assert_eq!(warned, 2);
    // Each cycle starts after the one before ended: its time is past the last image before it.
    let images = db.data.join("acquired").join("late");
    let meta = metas(&images);
    for k in 1..3 {
        let start_h = meta
            .iter()
            .filter(|(key, _)| key.0 == capture_name(k))
            .map(|(_, (_, m))| m.time_h)
            .fold(f64::NAN, f64::min);
        let last_before = meta
            .iter()
            .filter(|(key, _)| key.0 == capture_name(k - 1))
            .map(|(_, (_, m))| m.frames[1].time_s / 3600.0)
            .fold(0.0, f64::max);
        assert!(
            start_h >= last_before,
            "cycle {k} starts at {start_h} h, before {last_before} h"
        );
    }
    // Processing paused: the worker has claimed nothing.
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(
        db.count(&p, "SELECT COUNT(*) FROM job WHERE state <> 'new'", &[]),
        0
    );
    assert!(
        worker.try_wait().expect("worker").is_none(),
        "the paused worker exited"
    );
    ok(&db.cmd(&["resume", "processing"]));
    assert!(wait_child(&mut worker, Duration::from_secs(120), "the resumed worker").success());
    assert_eq!(
        db.count(
            &p,
            "SELECT COUNT(*) FROM observation WHERE status = 'measured'",
            &[]
        ),
        12
    );
    // Acquisition paused: a new run acquires nothing while it is paused.
    ok(&db.cmd(&["pause", "acquisition"]));
    let mut acq = db.spawn(
        "acquire",
        &[
            "--campaign",
            "late",
            "--rig",
            &s(&rig_path),
            "--cycles",
            "4",
        ],
        "acquire-paused.log",
    );
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(db.count(&p, "SELECT COUNT(*) FROM observation", &[]), 12);
    ok(&db.cmd(&["resume", "acquisition"]));
    assert!(
        wait_child(
            &mut acq,
            Duration::from_secs(120),
            "the resumed acquisition"
        )
        .success()
    );
    assert_eq!(db.count(&p, "SELECT COUNT(*) FROM observation", &[]), 16);
}
