//! Rendering speed: the `canopy` preset's stereo pair (2 × 1024×768 px, 108 leaflets on
//! soil, shadows) at 16 samples per pixel, the issue's "1 MP stereo pair of a 50-leaf canopy
//! well under 10 s on 2 cores" set-up made harder.

use criterion::{Criterion, criterion_group, criterion_main};
use phyllo_synth::presets::canopy;
use phyllo_synth::render::{RenderSettings, render};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let shot = canopy(1, 45.0, 15.0).expect("preset");
    let settings = RenderSettings {
        samples_per_axis: 4,
        ..RenderSettings::default()
    };
    let mut g = c.benchmark_group("synth");
    g.sample_size(10);
    g.bench_function("canopy_stereo_pair_16spp", |b| {
        b.iter(|| {
            for (_, view) in &shot.views {
                black_box(render(&shot.scene, view, &settings));
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
