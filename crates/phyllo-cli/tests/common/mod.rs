//! Helpers shared by the command-line tests: run the `phyllo` binary, scratch folders, the
//! data folder, paths as arguments.

#![allow(dead_code, reason = "each test file uses its own subset")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `phyllo` with `args`.
pub fn phyllo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(args)
        .output()
        .expect("run phyllo")
}

/// An empty folder of this name under the target's temporary folder.
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// A path as a command-line argument.
pub fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Asserts that the run succeeded, showing its stderr otherwise.
pub fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The run's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A file of the test data folder, as an argument (the test fails if it is missing).
pub fn data(rel: &str) -> String {
    phyllo_testutil::data(rel).display().to_string()
}

pub mod screen;
pub mod web;
pub mod wells;
