//! The distance transform against scipy's `distance_transform_edt` on the PlantCV masks.
//!
//! Needs the peers' virtual environment (`scripts/peers/setup.sh`, which `.ci/run` and
//! `scripts/test.sh` call) or `$PHYLLO_PEER_PYTHON` pointing at a Python with numpy, scipy
//! and OpenCV.

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::{data_file, scratch};
use phyllo_image::filter::distance::distance_transform;
use phyllo_image::io;

fn peer_python() -> PathBuf {
    let p = std::env::var_os("PHYLLO_PEER_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/peers-venv/bin/python")
        });
    assert!(
        p.exists(),
        "peer Python {} is missing: run scripts/peers/setup.sh (or set PHYLLO_PEER_PYTHON)",
        p.display()
    );
    p
}

#[test]
fn matches_scipy_on_plantcv_masks() {
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scripts/peers/edt_reference.py");
    let dir = scratch("edt_scipy");
    for name in ["FLUO_TV_MASK.png", "setaria_small_plant_mask.png"] {
        let mask_path = data_file(&format!("plantcv_testdata_plants/{name}"));
        let out = dir.join(format!("{name}.pfm"));
        let status = Command::new(peer_python())
            .arg(&script)
            .arg(&mask_path)
            .arg(&out)
            .status()
            .expect("run the scipy reference");
        assert!(status.success(), "scipy reference failed on {name}");
        let reference = io::read_pfm(&out).expect("scipy output");
        let mask = io::read_mask(&mask_path).expect("mask");
        let ours = distance_transform(&mask);
        assert_eq!(ours.size(), reference.size());
        let worst = ours
            .as_slice()
            .iter()
            .zip(reference.as_slice())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        let max_d = reference.as_slice().iter().copied().fold(0.0f32, f32::max);
        assert!(
            max_d >= 3.0,
            "{name}: the mask should not be all thin lines (max distance {max_d})"
        );
        assert_eq!(
            worst, 0.0,
            "{name}: largest difference from scipy {worst} px"
        );
    }
}
