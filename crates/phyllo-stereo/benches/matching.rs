//! Matching speed on Middlebury's Jadeplant (quarter size, 160 disparities, 17 × 7, C2 with
//! left-right check). Compare with `scripts/peers/stereo_peers.py` via `phyllo bench stereo`.

#![allow(missing_docs, clippy::unwrap_used, reason = "benchmark harness")]

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use phyllo_stereo::matcher::{DisparitySpan, MatchParams, match_pair};

fn data(rel: &str) -> PathBuf {
    std::env::var_os("PHYLLO_DATA_DIR")
        .map_or_else(
            || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"),
            PathBuf::from,
        )
        .join(rel)
}

fn bench(c: &mut Criterion) {
    let l = phyllo_image::io::read_gray_f32(data("middlebury2014_Q_Jadeplant/im0.png")).unwrap();
    let r = phyllo_image::io::read_gray_f32(data("middlebury2014_Q_Jadeplant/im1.png")).unwrap();
    let p = MatchParams {
        disparities: DisparitySpan::new(0, 159),
        ..MatchParams::default()
    };
    c.bench_function("stereo/jadeplant_q_c2_17x7_160", |b| {
        b.iter(|| match_pair(&l, &r, &p).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
