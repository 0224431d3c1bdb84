//! The text and point-cloud parsers of `phyllo-camera`, `phyllo-synth`, `phyllo-geometry`
//! and the facade: rig files, scene files, PLY, every CSV table, ROI lists and settings.

use std::path::Path;

use phyllo::camera::rigfile::{self, Rig};
use phyllo::formats::{self, Table};
use phyllo::workflow::Settings;

fn name(ext: &str) -> String {
    format!("{}.{ext}", crate::INPUT)
}

/// The same rig, to 1e-12 (rotations are stored as quaternions and written as matrices).
fn same_rig(a: &Rig, b: &Rig) -> bool {
    match (a, b) {
        (Rig::Mono(x), Rig::Mono(y)) => x == y,
        (Rig::Stereo(x), Rig::Stereo(y)) => {
            let (p, q) = (&x.right_from_left, &y.right_from_left);
            let t = (p.translation.vector - q.translation.vector).norm();
            x.left == y.left
                && x.right == y.right
                && p.rotation.angle_to(&q.rotation) <= 1e-12
                && t <= 1e-12 * (1.0 + p.translation.vector.norm())
        }
        _ => false,
    }
}

/// A rig read from some file: written as phyllo TOML, it reads back as the same rig.
fn rig_round_trip(rig: &Rig) {
    let n = name("toml");
    let path = Path::new(&n);
    let text = rigfile::to_toml(rig, path).unwrap_or_else(|e| panic!("a rig does not write: {e}"));
    let back = rigfile::parse_toml(&text, path)
        .unwrap_or_else(|e| panic!("a written rig does not read back: {e}\n{text}"));
    assert!(
        same_rig(rig, &back),
        "the TOML round trip changed the rig:\n{rig:?}\n{back:?}"
    );
}

/// phyllo's TOML rig files.
pub fn rig_toml(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    match rigfile::parse_toml(text, Path::new(&name("toml"))) {
        Ok(rig) => rig_round_trip(&rig),
        Err(e) => crate::assert_names_input(&e.to_string()),
    }
}

/// OpenCV FileStorage rigs, YAML and XML (the image size given, as the CLI's `--size`).
pub fn rig_opencv(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    match rigfile::parse_opencv(text, Path::new(&name("yml")), Some((640, 480))) {
        Ok(rig) => rig_round_trip(&rig),
        Err(e) => crate::assert_names_input(&e.to_string()),
    }
}

/// Middlebury `calib.txt`.
pub fn rig_middlebury(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    match phyllo::camera::middlebury::parse(text, Path::new(&name("txt"))) {
        Ok(calib) => rig_round_trip(&Rig::Stereo(calib.rig)),
        Err(e) => crate::assert_names_input(&e.to_string()),
    }
}

/// Scene files of `phyllo synth`.
pub fn scene(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    match phyllo::synth::scenefile::parse(text, Path::new(&name("toml"))) {
        Ok((shot, _seed)) => assert!(
            shot.scene.objects.len() <= usize::from(u16::MAX),
            "a scene of {} objects",
            shot.scene.objects.len()
        ),
        Err(e) => crate::assert_names_input(&e.to_string()),
    }
}

/// PLY point clouds: a cloud read is written (binary) and read again; after that first
/// normalisation, writing is a fixed point.
pub fn ply(data: &[u8]) {
    use phyllo::geometry::ply;
    let n = name("ply");
    let path = Path::new(&n);
    let cloud = match ply::parse(data, path) {
        Ok(c) => c,
        Err(e) => return crate::assert_names_input(&e.to_string()),
    };
    let first =
        ply::to_bytes(&cloud).unwrap_or_else(|e| panic!("a cloud read does not write: {e}"));
    let back =
        ply::parse(&first, path).unwrap_or_else(|e| panic!("a written cloud does not read: {e}"));
    assert_eq!(back.points_mm.len(), cloud.points_mm.len(), "points lost");
    let second = ply::to_bytes(&back).unwrap_or_else(|e| panic!("{e}"));
    assert!(first == second, "PLY writing is not a fixed point");
}

/// A table format: bytes → table → records; records → bytes → records → bytes is a fixed
/// point, and every record read is written.
fn table_round_trip<T>(
    data: &[u8],
    what: &str,
    from: impl Fn(Table) -> phyllo::Result<T>,
    to: impl Fn(&T) -> phyllo::Result<Vec<u8>>,
    len: impl Fn(&T) -> usize,
) {
    let n = name("csv");
    let path = Path::new(&n);
    let first = match Table::parse(data, path).and_then(&from) {
        Ok(v) => v,
        Err(e) => return crate::assert_names_input(&e.to_string()),
    };
    let bytes = to(&first).unwrap_or_else(|e| panic!("{what} read does not write: {e}"));
    let back = Table::parse(&bytes, path)
        .and_then(&from)
        .unwrap_or_else(|e| {
            panic!(
                "{what} written does not read back: {e}\n{}",
                String::from_utf8_lossy(&bytes)
            )
        });
    assert_eq!(len(&back), len(&first), "{what}: rows lost in a round trip");
    let again = to(&back).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        again == bytes,
        "{what}: writing is not a fixed point:\n{}\n{}",
        String::from_utf8_lossy(&bytes),
        String::from_utf8_lossy(&again)
    );
}

/// Plate layouts.
pub fn csv_layout(data: &[u8]) {
    table_round_trip(
        data,
        "a layout",
        |t| formats::layout::from_table(&t),
        formats::layout::to_csv,
        |l| l.len(),
    );
}

/// Captures tables.
pub fn csv_captures(data: &[u8]) {
    table_round_trip(
        data,
        "a captures table",
        formats::captures::from_table,
        |c| formats::captures::to_csv(c),
        Vec::len,
    );
}

/// `patches.csv`.
pub fn csv_patches(data: &[u8]) {
    table_round_trip(
        data,
        "a patches table",
        formats::patches::from_table,
        |c| formats::patches::to_csv(c),
        Vec::len,
    );
}

/// `left,group` tables.
pub fn csv_groups(data: &[u8]) {
    table_round_trip(
        data,
        "a groups table",
        formats::keyed::groups_from_table,
        formats::keyed::groups_to_csv,
        |m| m.len(),
    );
}

/// `left,hours` tables.
pub fn csv_times(data: &[u8]) {
    table_round_trip(
        data,
        "a times table",
        formats::keyed::times_from_table,
        formats::keyed::times_to_csv,
        |m| m.len(),
    );
}

/// `observations.csv`, `growth.csv`, `series.csv` and `orientations.csv` (each tries the
/// same bytes).
pub fn csv_tables(data: &[u8]) {
    table_round_trip(
        data,
        "an orientations table",
        formats::orientations::from_table,
        |c| formats::orientations::to_csv(c),
        Vec::len,
    );
    table_round_trip(
        data,
        "an observations table",
        formats::observations::from_table,
        |c| formats::observations::to_csv(c),
        Vec::len,
    );
    table_round_trip(
        data,
        "a growth table",
        formats::growth::from_table,
        |c| formats::growth::to_csv(c),
        Vec::len,
    );
    table_round_trip(
        data,
        "a series table",
        formats::series::from_table,
        |rows| {
            let resampled = rows.iter().any(|r| r.resampled.is_some());
            formats::series::to_csv(rows, resampled)
        },
        Vec::len,
    );
}

/// The light model's tables: fluorescence curves, capture times, PPFD (no writers: each
/// read must succeed or name the input).
pub fn csv_light(data: &[u8]) {
    use phyllo::light::tables;
    let n = name("csv");
    let path = Path::new(&n);
    let Ok(t) = Table::parse(data, path).map_err(|e| crate::assert_names_input(&e.to_string()))
    else {
        return;
    };
    if let Err(e) = tables::curves_from_table(t.clone()) {
        crate::assert_names_input(&e.to_string());
    }
    if let Err(e) = tables::times_from_table(t.clone()) {
        crate::assert_names_input(&e.to_string());
    }
    if let Err(e) = tables::ppfd_from_table(t) {
        crate::assert_names_input(&e.to_string());
    }
}

/// ROI lists: what is read is written as JSON and reads back as the same polygons.
pub fn roi_json(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    let n = name("json");
    let path = Path::new(&n);
    let regions = match formats::rois::parse(text, path) {
        Ok(r) => r,
        Err(e) => return crate::assert_names_input(&e.to_string()),
    };
    let json = serde_json::to_string(&regions).unwrap_or_else(|e| panic!("{e}"));
    let back = formats::rois::parse(&json, path)
        .unwrap_or_else(|e| panic!("written ROIs do not read back: {e}\n{json}"));
    assert_eq!(back.len(), regions.len(), "regions lost");
    for (a, b) in regions.iter().zip(&back) {
        assert_eq!(a.id, b.id);
        assert_eq!(a.polygon.len(), b.polygon.len());
        for (p, q) in a.polygon.iter().zip(&b.polygon) {
            for (x, y) in p.iter().zip(q) {
                assert!(
                    (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                    "a vertex changed: {x} → {y}"
                );
            }
        }
    }
}

/// A settings type: the text parses and validates, or the error names the file; what parses
/// is written as TOML and reads back as the same configuration.
fn settings<S: Settings>(text: &str) {
    let n = name("toml");
    let path = Path::new(&n);
    let config = match S::from_toml(text, path) {
        Ok(c) => c,
        Err(e) => return crate::assert_names_input(&format!("{e}")),
    };
    let written = toml::to_string(&config)
        .unwrap_or_else(|e| panic!("a valid {} does not write as TOML: {e}", S::WHAT));
    let back = S::from_toml(&written, path)
        .unwrap_or_else(|e| panic!("a written {} does not read back: {e}\n{written}", S::WHAT));
    assert_eq!(
        back.to_json(),
        config.to_json(),
        "the TOML round trip changed a {}",
        S::WHAT
    );
}

/// Leaf-angle settings.
pub fn settings_leaf(data: &[u8]) {
    if let Some(text) = crate::utf8(data) {
        settings::<phyllo::leaf_angles::LeafAngleConfig>(text);
    }
}

/// Leaf-disc settings.
pub fn settings_discs(data: &[u8]) {
    if let Some(text) = crate::utf8(data) {
        settings::<phyllo::discs::DiscConfig>(text);
    }
}

/// Every other workflow's settings, each on the same text.
pub fn settings_other(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    settings::<phyllo::calibration::CalibrationConfig>(text);
    settings::<phyllo::rectification::RectifyConfig>(text);
    settings::<phyllo::stereo::StereoConfig>(text);
    settings::<phyllo::analyze::AnalyzeConfig>(text);
    settings::<phyllo::flow_depth::FlowDepthConfig>(text);
    settings::<phyllo::mosaic::MosaicConfig>(text);
    settings::<phyllo::synthetic::SynthConfig>(text);
    settings::<phyllo::demo::DemoConfig>(text);
    settings::<phyllo::light::fit::LightFitConfig>(text);
    settings::<phyllo::light::canopy::LightCanopyConfig>(text);
}
