//! `phyllo-fuzz`: one fuzz target per parser of phyllo, each a function of the raw bytes
//! that panics when the parser breaks a property it promises. Run by libFuzzer through the
//! `fuzz/` crate (`scripts/fuzz.sh TARGET SECONDS`), and by the workspace's tests on the
//! committed corpora and a bounded, seeded mutation of them ([`mutate`]).
//!
//! What every target checks, beyond "no panic":
//! - **errors name the input**: a rejected input's error message contains the name the
//!   parser was given ([`INPUT`]), so that a user learns which file is wrong;
//! - **round trips**: what was read is written, read again and compared (images pixel for
//!   pixel, rigs to 1e-12, tables and point clouds byte for byte after one normalisation);
//! - **limits**: an image is never larger than the [`MAX_PIXELS`] the reader was given.
//!
//! Memory is bounded from outside: libFuzzer's `-malloc_limit_mb` (see `scripts/fuzz.sh`).

pub mod images;
pub mod mutate;
pub mod text;
pub mod web;

/// The name every target gives its input; errors must contain it.
pub const INPUT: &str = "fuzz-input";

/// The image size limit the targets decode with (4 megapixels: a 48 MiB RGB f32 image).
pub const MAX_PIXELS: u64 = 1 << 22;

/// One fuzz target.
#[derive(Clone, Copy)]
pub struct Target {
    /// Its name (the `fuzz/fuzz_targets/NAME.rs` file and the corpus folder).
    pub name: &'static str,
    /// What it parses.
    pub what: &'static str,
    /// The target: panics when a property is broken.
    pub run: fn(&[u8]),
}

/// Every target.
pub const TARGETS: &[Target] = &[
    t("image_png", "PNG images", images::png),
    t(
        "image_jpeg",
        "JPEG images (with the marker check)",
        images::jpeg,
    ),
    t("image_tiff", "TIFF images", images::tiff),
    t("image_pgm", "PGM images (P2, P5)", images::pgm),
    t("image_pfm", "PFM float maps", images::pfm),
    t("rig_toml", "phyllo TOML rig files", text::rig_toml),
    t(
        "rig_opencv",
        "OpenCV FileStorage rigs (YAML, XML)",
        text::rig_opencv,
    ),
    t(
        "rig_middlebury",
        "Middlebury calib.txt",
        text::rig_middlebury,
    ),
    t("scene", "synthetic scene files (TOML)", text::scene),
    t("ply", "PLY point clouds (binary, ASCII)", text::ply),
    t("csv_layout", "plate layout CSV", text::csv_layout),
    t("csv_captures", "captures CSV", text::csv_captures),
    t("csv_patches", "patches.csv", text::csv_patches),
    t("csv_groups", "left,group tables", text::csv_groups),
    t("csv_times", "left,hours tables", text::csv_times),
    t(
        "csv_tables",
        "observations, growth, series and orientations CSV",
        text::csv_tables,
    ),
    t(
        "csv_light",
        "fluorescence curves, capture times, PPFD tables",
        text::csv_light,
    ),
    t("roi_json", "ROI lists (JSON)", text::roi_json),
    t(
        "settings_leaf",
        "leaf-angle settings (TOML)",
        text::settings_leaf,
    ),
    t(
        "settings_discs",
        "leaf-disc settings (TOML)",
        text::settings_discs,
    ),
    t(
        "settings_other",
        "every other workflow's settings (TOML)",
        text::settings_other,
    ),
    t("rules", "the platform's rules files", web::rules),
    t(
        "screen_settings",
        "platform settings, acquisition rigs, job configurations",
        web::screen_settings,
    ),
    t(
        "http_params",
        "the dashboard's query strings, forms and path parameters",
        web::http_params,
    ),
];

const fn t(name: &'static str, what: &'static str, run: fn(&[u8])) -> Target {
    Target { name, what, run }
}

/// The target called `name`.
pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}

/// Panics unless an error message names the input.
pub fn assert_names_input(message: &str) {
    assert!(
        message.contains(INPUT),
        "the error does not name its input: {message}"
    );
}

/// The input as UTF-8 text, or `None` (readers refuse other bytes before they parse).
pub fn utf8(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}
