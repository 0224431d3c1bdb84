//! The broken-file corpus (`tests/broken/KIND/`, written by `scripts/make-broken.py`, plus a
//! 1 GiB line made here): the CLI on each file must stop with exit code 1 (not 101, not a
//! signal), an error that names the file, and a peak resident memory under 256 MiB (GNU
//! time's maximum resident set size).

#![allow(clippy::unwrap_used, reason = "test code")]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{s, scratch};

/// The bound on peak memory per file.
const MAX_RSS_KIB: u64 = 256 * 1024;

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/broken")
}

fn fuzz_seed(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(rel)
}

/// Valid companions of the broken files (images, a rig, tables), in `dir`.
struct Good {
    png: String,
    rig: String,
    patches: String,
    layout: String,
    captures: String,
    out: String,
}

fn companions(dir: &Path) -> Good {
    let png = dir.join("ok.png");
    std::fs::copy(fuzz_seed("image_png/00-gray-u8"), &png).unwrap();
    let rig = dir.join("ok.toml");
    std::fs::copy(fuzz_seed("rig_toml/stereo"), &rig).unwrap();
    let patches = dir.join("patches.csv");
    std::fs::copy(fuzz_seed("csv_patches/demo"), &patches).unwrap();
    let layout = dir.join("layout.csv");
    std::fs::copy(fuzz_seed("csv_layout/plate"), &layout).unwrap();
    let captures = dir.join("captures.csv");
    std::fs::write(
        &captures,
        "capture,time_h,plate,well,first,second\nc0,0,P1,A1,ok.png,ok.png\n",
    )
    .unwrap();
    Good {
        png: s(&png),
        rig: s(&rig),
        patches: s(&patches),
        layout: s(&layout),
        captures: s(&captures),
        out: s(&dir.join("out")),
    }
}

/// The command that reads a file of this kind first.
fn args(kind: &str, file: &str, g: &Good) -> Vec<String> {
    let v = |a: &[&str]| a.iter().map(|x| (*x).to_string()).collect::<Vec<_>>();
    match kind {
        "image" => v(&["info", file]),
        "rig" => v(&["rectify", "--rig", file, &g.png, &g.png, "-o", &g.out]),
        "scene" => v(&["synth", file, "-o", &g.out]),
        "patches" => v(&["analyze", file, "-o", &g.out]),
        "groups" => v(&["analyze", &g.patches, "--groups", file, "-o", &g.out]),
        "times" => v(&["analyze", &g.patches, "--times", file, "-o", &g.out]),
        "layout" => v(&["discs", &g.captures, "--layout", file, "-o", &g.out]),
        "captures" => v(&["discs", file, "--layout", &g.layout, "-o", &g.out]),
        "disc-settings" => v(&[
            "discs",
            &g.captures,
            "--layout",
            &g.layout,
            "--config",
            file,
            "-o",
            &g.out,
        ]),
        "leaf-settings" => v(&[
            "leaf-angles",
            "--rig",
            &g.rig,
            "--config",
            file,
            &g.png,
            &g.png,
            "-o",
            &g.out,
        ]),
        "roi" => v(&[
            "leaf-angles",
            "--rig",
            &g.rig,
            "--reference-normal",
            "0,0,-1",
            "--north",
            "0,-1,0",
            "--rois",
            file,
            &g.png,
            &g.png,
            "-o",
            &g.out,
        ]),
        other => panic!("no command for the broken-file kind '{other}'"),
    }
}

/// Runs the CLI under GNU time: (exit code, stderr, peak RSS in KiB).
fn run_measured(args: &[String], dir: &Path) -> (Option<i32>, String, u64) {
    let time_file = dir.join("time.txt");
    let out = Command::new("/usr/bin/time")
        .arg("-f")
        .arg("%M")
        .arg("-o")
        .arg(&time_file)
        .arg(env!("CARGO_BIN_EXE_phyllo"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run /usr/bin/time (Debian's package time)");
    let rss = std::fs::read_to_string(&time_file)
        .unwrap()
        .lines()
        .filter_map(|l| l.trim().parse::<u64>().ok())
        .next_back()
        .unwrap_or(u64::MAX);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        rss,
    )
}

fn check(kind: &str, file: &Path, g: &Good, dir: &Path, failures: &mut Vec<String>) -> u64 {
    let name = file.file_name().unwrap().to_string_lossy().into_owned();
    let (code, err, rss) = run_measured(&args(kind, &s(file), g), dir);
    let mut why = Vec::new();
    if code != Some(1) {
        why.push(format!("exit code {code:?}, not 1"));
    }
    if !err.contains(&name) {
        why.push("the error does not name the file".to_string());
    }
    if err.contains("panicked") {
        why.push("a panic".to_string());
    }
    if rss > MAX_RSS_KIB {
        why.push(format!("peak memory {} MiB", rss / 1024));
    }
    if !why.is_empty() {
        failures.push(format!(
            "{kind}/{name}: {} — {}",
            why.join(", "),
            err.trim()
        ));
    }
    rss
}

#[test]
fn every_broken_file_is_refused_with_a_clear_error_in_bounded_memory() {
    let dir = scratch("broken_files");
    let g = companions(&dir);
    let mut failures = Vec::new();
    let (mut files, mut peak) = (0, 0);
    let mut kinds: Vec<PathBuf> = std::fs::read_dir(corpus())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    kinds.sort();
    for kind_dir in kinds {
        let kind = kind_dir.file_name().unwrap().to_string_lossy().into_owned();
        let mut list: Vec<PathBuf> = std::fs::read_dir(&kind_dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        list.sort();
        for file in list {
            files += 1;
            peak = peak.max(check(&kind, &file, &g, &dir, &mut failures));
        }
    }
    // A table with a 1 GiB line (sparse: it costs no disk).
    let huge = dir.join("one-gib-line.csv");
    {
        let f = std::fs::File::create(&huge).unwrap();
        std::io::Write::write_all(&mut &f, b"left,right,id\nleft.png,").unwrap();
        f.set_len(1 << 30).unwrap();
    }
    files += 1;
    peak = peak.max(check("patches", &huge, &g, &dir, &mut failures));
    std::fs::remove_file(&huge).unwrap();
    assert!(files >= 70, "only {files} broken files");
    assert!(
        failures.is_empty(),
        "{} of {files} broken files were not refused cleanly (peak {} MiB):\n{}",
        failures.len(),
        peak / 1024,
        failures.join("\n")
    );
    assert!(peak > 0, "no memory reading from /usr/bin/time");
}
