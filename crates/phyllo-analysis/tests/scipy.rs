//! The KS test against scipy.stats.ks_2samp (exact, two-sided) on the same numbers.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::io::Write;
use std::process::{Command, Stdio};

use phyllo_analysis::ks::ks_2samp;
use phyllo_testutil::{peer_python, peer_script};

/// Deterministic samples: normal-ish (sum of uniforms) with a shift, some ties.
fn sample(seed: u64, n: usize, shift: f64, round: bool) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let v = 10.0 * ((0..6).map(|_| u()).sum::<f64>() - 3.0) + 60.0 + shift;
            if round { v.round() } else { v }
        })
        .collect()
}

#[test]
fn ks_matches_scipy() {
    let pairs: Vec<(Vec<f64>, Vec<f64>)> = vec![
        (sample(1, 30, 0.0, false), sample(2, 40, 0.0, false)),
        (sample(3, 50, 0.0, false), sample(4, 50, 8.0, false)),
        (sample(5, 120, 0.0, true), sample(6, 95, 3.0, true)),
        (sample(7, 7, 0.0, false), sample(8, 300, 5.0, false)),
        (sample(9, 400, 0.0, false), sample(10, 350, 1.0, false)),
        // The seed's drought comparison size class: a few dozen leaflets per group.
        (sample(11, 60, 0.0, false), sample(12, 45, 9.5, false)),
    ];
    let json = serde_json::to_string(&pairs).unwrap();
    let mut child = Command::new(peer_python())
        .arg(peer_script("ks_reference.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(json.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let theirs: Vec<(f64, f64)> = serde_json::from_slice(&out.stdout).unwrap();
    for ((a, b), (d, p)) in pairs.iter().zip(theirs) {
        let r = ks_2samp(a, b).unwrap();
        assert!((r.d - d).abs() < 1e-12, "D {} vs scipy {d}", r.d);
        assert!(
            (r.p - p).abs() < 1e-6,
            "P {} vs scipy {p} (n = {}, {})",
            r.p,
            a.len(),
            b.len()
        );
        assert!(r.exact);
    }
}
