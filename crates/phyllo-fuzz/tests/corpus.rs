//! Every fuzz target on its committed corpus (`fuzz/corpus/TARGET/`), on every crash the
//! fuzzers found (`fuzz/regressions/TARGET/`), and on a bounded, seeded mutation of the
//! corpus. A failing input is saved to `target/fuzz-failures/` for `scripts/fuzz.sh` to
//! replay.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use phyllo_fuzz::mutate::{Rng, mutate};
use phyllo_fuzz::{TARGETS, Target};

/// Mutated inputs per target (deterministic: the seed is the target's index).
const MUTATIONS: usize = 20_000;
/// The longest mutated input.
const MAX_LEN: usize = 1 << 16;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<(String, Vec<u8>)> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .filter_map(|e| {
            let bytes = std::fs::read(e.path()).ok()?;
            Some((e.file_name().to_string_lossy().into_owned(), bytes))
        })
        .collect();
    out.sort();
    out
}

/// Runs one input; on a panic saves it and returns a description.
fn run(target: &Target, label: &str, input: &[u8]) -> Option<String> {
    let result = catch_unwind(AssertUnwindSafe(|| (target.run)(input)));
    let Err(panic) = result else { return None };
    let message = panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_string()))
        .unwrap_or_default();
    let dir = root().join("target/fuzz-failures");
    let saved = std::fs::create_dir_all(&dir)
        .and_then(|()| {
            let p = dir.join(format!("{}-{label}", target.name));
            std::fs::write(&p, input).map(|()| p)
        })
        .map_or_else(|e| format!("(not saved: {e})"), |p| p.display().to_string());
    Some(format!(
        "{} on {label}: {message} [input: {saved}]",
        target.name
    ))
}

#[test]
fn every_target_has_a_corpus_and_a_libfuzzer_entry() {
    for t in TARGETS {
        let corpus = root().join("fuzz/corpus").join(t.name);
        assert!(
            !files(&corpus).is_empty(),
            "{}: no seed corpus in {}",
            t.name,
            corpus.display()
        );
        let entry = root()
            .join("fuzz/fuzz_targets")
            .join(format!("{}.rs", t.name));
        assert!(entry.is_file(), "{}: no {}", t.name, entry.display());
    }
}

#[test]
fn corpora_regressions_and_mutations_pass_every_target() {
    let mut failures = Vec::new();
    let mut runs = 0usize;
    for (k, t) in TARGETS.iter().enumerate() {
        let seeds = files(&root().join("fuzz/corpus").join(t.name));
        for (name, bytes) in seeds
            .iter()
            .chain(&files(&root().join("fuzz/regressions").join(t.name)))
        {
            runs += 1;
            failures.extend(run(t, name, bytes));
        }
        // Mutations of this target's seeds, spliced with each other.
        let mut rng = Rng::new(k as u64 + 1);
        for i in 0..MUTATIONS {
            if seeds.is_empty() {
                break;
            }
            let base = &seeds[rng.below(seeds.len())].1;
            let other = &seeds[rng.below(seeds.len())].1;
            let input = mutate(&mut rng, base, other, MAX_LEN);
            runs += 1;
            failures.extend(run(t, &format!("mutation-{i}"), &input));
            if failures.len() > 20 {
                break;
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {runs} runs failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
