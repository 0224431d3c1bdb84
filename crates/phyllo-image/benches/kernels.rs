//! Criterion benchmarks of the image kernels on a 1280×960 crop of Middlebury's Aloe (left
//! view, gray, scaled to [0, 1]) and a mask thresholded from it (gray > 0.5).
//!
//! `scripts/bench/image_kernels.sh` runs these and the same operations in OpenCV and scipy
//! (`scripts/bench/image_peers.py`) and prints phyllo's time as a ratio to each peer.

use criterion::{Criterion, criterion_group, criterion_main};
use phyllo_image::filter::morphology::{self, Element};
use phyllo_image::filter::{Border, boxsum, distance, gaussian, mean, median};
use phyllo_image::{GrayF32, Mask, Rect, io, resample};
use std::hint::black_box;
use std::path::PathBuf;

fn input() -> (GrayF32, Mask) {
    let path = std::env::var_os("PHYLLO_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"))
        .join("middlebury2006_full_Aloe_opencv/aloeL.jpg");
    let gray = io::read_gray_f32(&path).unwrap_or_else(|e| panic!("benchmark input: {e}"));
    let crop = gray
        .view(Rect::new(0, 0, 1280, 960))
        .expect("Aloe is 1282x1110")
        .to_image()
        .map(|v| v / 255.0);
    let mask = crop.map(|v| v > 0.5);
    (crop, mask)
}

fn kernels(c: &mut Criterion) {
    let (img, mask) = input();
    let mask_u8 = mask.map(|v| if v { 255u8 } else { 0 });
    let mut g = c.benchmark_group("image");
    g.sample_size(20);
    g.bench_function("gaussian_sigma2", |b| {
        b.iter(|| gaussian::gaussian_blur(black_box(&img), 2.0, Border::Reflect101))
    });
    g.bench_function("box_mean_17x7", |b| {
        b.iter(|| boxsum::box_mean(black_box(&img), 8, 3))
    });
    g.bench_function("mean_disc_r15", |b| {
        b.iter(|| mean::mean_disc(black_box(&img), 15))
    });
    g.bench_function("distance_transform", |b| {
        b.iter(|| distance::distance_transform(black_box(&mask)))
    });
    g.bench_function("open_mask_disc_r5", |b| {
        b.iter(|| morphology::open_mask(black_box(&mask), Element::Disc { radius_px: 5 }))
    });
    g.bench_function("open_mask_disc_r15", |b| {
        b.iter(|| morphology::open_mask(black_box(&mask), Element::Disc { radius_px: 15 }))
    });
    g.bench_function("erode_u8_rect_11x11", |b| {
        b.iter(|| {
            morphology::erode(
                black_box(&mask_u8),
                Element::Rect {
                    half_width: 5,
                    half_height: 5,
                },
            )
        })
    });
    g.bench_function("erode_f32_disc_r5", |b| {
        b.iter(|| morphology::erode(black_box(&img), Element::Disc { radius_px: 5 }))
    });
    g.bench_function("rotate_minus_0.09deg", |b| {
        b.iter(|| resample::rotate_about_centre(black_box(&img), -0.09, f32::NAN))
    });
    g.sample_size(10);
    g.bench_function("median_disc_r25", |b| {
        b.iter(|| median::median_disc(black_box(&img), 25))
    });
    g.finish();
}

criterion_group!(benches, kernels);
criterion_main!(benches);
