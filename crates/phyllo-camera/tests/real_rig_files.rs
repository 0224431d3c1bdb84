//! Rig files from the real data sets: OpenCV's calibration output and Middlebury calib.txt.

use std::path::PathBuf;

use phyllo_camera::middlebury;
use phyllo_camera::rigfile::{self, Rig};

fn data(rel: &str) -> PathBuf {
    let dir = std::env::var_os("PHYLLO_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"));
    let p = dir.join(rel);
    assert!(p.is_file(), "test fixture {} is missing", p.display());
    p
}

#[test]
fn opencv_calibration_sample_output() {
    let Rig::Mono(cam) = rigfile::read(
        &data("opencv_stereo_chessboard_9x6/left_intrinsics.yml"),
        None,
    )
    .expect("left_intrinsics.yml") else {
        panic!("a single camera")
    };
    assert_eq!((cam.width_px, cam.height_px), (640, 480));
    assert!((cam.intrinsics.fx_px - 535.915_733_961_632).abs() < 1e-9);
    assert!((cam.intrinsics.cx_px - 342.283_154_733_083_7).abs() < 1e-9);
    assert!((cam.distortion.k3 - 0.238_391_530_808_784_9).abs() < 1e-12);
    // stereo_calib's intrinsics.yml holds M1 D1 M2 D2 but no size and no R, T.
    let p = data("opencv_stereo_chessboard_9x6/intrinsics.yml");
    let e = rigfile::read(&p, None).expect_err("no size");
    assert!(
        e.to_string().contains("image size") || e.to_string().contains("image_width"),
        "{e}"
    );
    let e = rigfile::read(&p, Some((640, 480))).expect_err("no extrinsics");
    assert!(e.to_string().contains("extrinsics.yml"), "{e}");
}

#[test]
fn opencv_yaml_and_xml_round_trip_through_phyllo() {
    let dir = std::env::temp_dir().join(format!("phyllo-opencv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let m = middlebury::read(&data("middlebury2014_Q_Jadeplant/calib.txt")).expect("calib.txt");
    let yml = dir.join("rig.yml");
    rigfile::write_opencv_yaml(&yml, &Rig::Stereo(m.rig)).expect("write");
    let Rig::Stereo(back) = rigfile::read(&yml, None).expect("read back") else {
        panic!("stereo")
    };
    assert_eq!(back.left, m.rig.left);
    assert_eq!(back.right, m.rig.right);
    assert!((back.baseline_mm() - 380.135).abs() < 1e-9);
    // A NaN in a matrix is refused, naming the matrix and the parameter.
    let text = std::fs::read_to_string(&yml).expect("read");
    let at = text.find("M1: !!opencv-matrix").expect("M1");
    let data = at + text[at..].find("data: [ ").expect("data") + "data: [ ".len();
    let end = data + text[data..].find(',').expect("comma");
    std::fs::write(&yml, format!("{}.nan{}", &text[..data], &text[end..])).expect("write");
    let e = rigfile::read(&yml, None).expect_err("NaN fx");
    assert!(
        e.to_string().contains("M1")
            && e.to_string().contains("fx_px")
            && e.to_string().contains("rig.yml"),
        "{e}"
    );
    // The same matrices as OpenCV's XML.
    let xml = dir.join("rig.xml");
    let f = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let i = &m.rig.left.intrinsics;
    std::fs::write(
        &xml,
        format!(
            "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>659</image_width>\n<image_height>497</image_height>\n\
             <camera_matrix type_id=\"opencv-matrix\">\n  <rows>3</rows>\n  <cols>3</cols>\n  <dt>d</dt>\n  <data>\n    {}</data></camera_matrix>\n\
             <distortion_coefficients type_id=\"opencv-matrix\">\n  <rows>5</rows>\n  <cols>1</cols>\n  <dt>d</dt>\n  <data>\n    {}</data></distortion_coefficients>\n</opencv_storage>\n",
            f(&[i.fx_px, 0.0, i.cx_px, 0.0, i.fy_px, i.cy_px, 0.0, 0.0, 1.0]),
            f(&[-0.1, 0.01, 0.0, 0.0, 0.0])
        ),
    )
    .expect("write xml");
    let Rig::Mono(cam) = rigfile::read(&xml, None).expect("xml") else {
        panic!("mono")
    };
    assert_eq!(
        (
            cam.width_px,
            cam.height_px,
            cam.intrinsics,
            cam.distortion.k1
        ),
        (659, 497, *i, -0.1)
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn middlebury_jadeplant_calibration() {
    let m = middlebury::read(&data("middlebury2014_Q_Jadeplant/calib.txt")).expect("calib.txt");
    assert_eq!(
        (m.rig.left.width_px, m.rig.left.height_px, m.ndisp),
        (659, 497, Some(160))
    );
    assert!((m.rig.left.intrinsics.fx_px - 1823.297).abs() < 1e-9);
    assert!((m.doffs_px - (427.697 - 226.653)).abs() < 1e-3);
    assert!((m.rig.baseline_mm() - 380.135).abs() < 1e-9);
    // Z = f·b/(d + doffs): d = 100 px puts the jade plant about 2.3 m away.
    assert!((m.depth_mm(100.0) - 1823.297 * 380.135 / 301.044).abs() < 1e-6);
}
