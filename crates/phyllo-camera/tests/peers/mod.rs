//! OpenCV run beside phyllo on the same corners (`scripts/peers/`).

use std::process::Command;

use phyllo_camera::board::{Board, BoardCorners};
use phyllo_testutil::{peer_python, peer_script};

/// OpenCV's `fisheye::calibrate` of `views` (`scripts/peers/opencv_fisheye.py`): its JSON
/// answer with `K`, `D` (k1..k4), `rms` (px, over points) and `view_rms`.
pub fn opencv_fisheye(
    board: &Board,
    views: &[BoardCorners],
    size_px: (u32, u32),
) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!(
        "phyllo-cv-fisheye-{}-{}x{}-{}",
        std::process::id(),
        board.cols,
        board.rows,
        views.len()
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (input, output) = (dir.join("in.json"), dir.join("out.json"));
    let spec = serde_json::json!({
        "cols": board.cols, "rows": board.rows, "square_mm": board.square_mm,
        "width": size_px.0, "height": size_px.1,
        "views": views.iter().map(|v| v.image_px.clone()).collect::<Vec<_>>(),
    });
    std::fs::write(&input, spec.to_string()).expect("write the corners");
    let status = Command::new(peer_python())
        .arg(peer_script("opencv_fisheye.py"))
        .arg(&input)
        .arg(&output)
        .status()
        .expect("run OpenCV");
    assert!(status.success(), "opencv_fisheye.py failed");
    let v = serde_json::from_str(&std::fs::read_to_string(&output).expect("OpenCV's answer"))
        .expect("JSON");
    let _ = std::fs::remove_dir_all(&dir);
    v
}
