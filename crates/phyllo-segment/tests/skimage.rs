//! Felzenszwalb segmentation against scikit-image's `felzenszwalb` on the same images and
//! parameters (the seed's σ = 0.5, k = 100, min size = 100): segment counts within 2 %.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::path::PathBuf;
use std::process::Command;

use phyllo_image::io::{self, DynImage};
use phyllo_segment::felzenszwalb::{FhParams, segment_gray, segment_rgb};
use phyllo_testutil::{data, peer_python, peer_script};

fn skimage_count(path: &PathBuf, p: &FhParams) -> usize {
    let o = Command::new(peer_python())
        .arg(peer_script("felzenszwalb_reference.py"))
        .arg(path)
        .args([p.k.to_string(), p.sigma.to_string(), p.min_size.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["count"].as_u64().unwrap() as usize
}

#[test]
fn segment_counts_match_scikit_image() {
    let seed = FhParams::default();
    let cases = [
        ("plantcv_testdata_plants/brassica_multi_rgb_img.jpg", seed),
        ("plantcv_testdata_plants/setaria_small_plant_rgb.png", seed),
        ("middlebury2014_Q_Jadeplant/im0.png", seed),
        (
            "middlebury2014_Q_Jadeplant/im0.png",
            FhParams {
                sigma: 0.8,
                k: 300.0,
                min_size: 50,
            },
        ),
        (
            "middlebury2001_2003_Tsukuba_Teddy_Cones/Tsukuba/imL.png",
            seed,
        ),
    ];
    for (rel, p) in cases {
        let path = data(rel);
        let img = io::read(&path).unwrap();
        let ours = match &img {
            DynImage::RgbU8(c) => segment_rgb(c, &p),
            other => segment_gray(&other.to_gray_f32(), &p),
        };
        // JPEG decoders differ in the last bit; give scikit-image the pixels phyllo decoded.
        let lossless = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("{}.png", rel.replace('/', "_")));
        io::write(&lossless, &img).unwrap();
        let theirs = skimage_count(&lossless, &p);
        let diff = ours.count.abs_diff(theirs) as f64 / theirs as f64;
        assert!(
            diff <= 0.02,
            "{rel} {p:?}: {} segments, scikit-image {theirs}",
            ours.count
        );
        // Every segment is at least min_size pixels.
        let mut sizes = vec![0usize; ours.count];
        for &l in ours.labels.as_slice() {
            sizes[l as usize] += 1;
        }
        assert!(
            sizes.iter().all(|&s| s >= p.min_size),
            "{rel}: a segment below min_size"
        );
    }
}
