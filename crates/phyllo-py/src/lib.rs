//! `phyllo._native`: the compiled part of the phyllo Python package (`python/phyllo`).
//!
//! - Arrays: [`read_image`], [`write_image`]; [`disparity`] matches NumPy arrays, reading a
//!   C-contiguous `float32` pair in place; [`stereo`] is `phyllo disparity` / `phyllo
//!   reconstruct` on arrays; [`measure_disc_pair`] measures one pair's leaf discs.
//! - Workflows: [`run_workflow`] runs any workflow of the facade on files, as the `phyllo`
//!   command does, and returns its summary and the files it wrote; the Python layer reads
//!   those back as arrays and column dicts.
//!
//! Every call that computes runs without the GIL, stops on Ctrl-C, and reports progress to a
//! callback ([`run`]). Errors are exceptions of one hierarchy ([`errors`]).

mod arrays;
mod errors;
mod run;
mod workflows;

use std::path::PathBuf;

use phyllo::progress::{Progress, checkpoint};
use phyllo::stereo::{DisparityRange, MatchConfig, StereoPair, coarse_span, read_stereo_rig};
use phyllo::stereo_match::matcher::{Kernel, match_views};
use phyllo::workflow::Settings;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use arrays::Gray;

/// Why a JSON config does not deserialize, naming the key (`filters.max_zenith_deg: …`)
/// rather than the line and column of the JSON text phyllo made of the caller's dict.
#[derive(Debug)]
pub(crate) struct KeyError(String);

impl std::fmt::Display for KeyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for KeyError {}

/// Deserializes JSON text; the error names the key path.
pub(crate) fn from_json<T: serde::de::DeserializeOwned>(json: &str) -> Result<T, KeyError> {
    let mut de = serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let mut msg = inner.to_string();
        let line = format!(" at line {} column {}", inner.line(), inner.column());
        if let Some(stripped) = msg.strip_suffix(&line) {
            msg = stripped.to_owned();
        }
        KeyError(if path == "." || path.is_empty() {
            msg
        } else {
            format!("{path}: {msg}")
        })
    })
}

/// A settings type from JSON text (the keys of its TOML file), validated; errors name the key.
pub(crate) fn parse_config<C: Settings>(py: Python<'_>, json: &str) -> PyResult<C> {
    let what = C::WHAT;
    let parsed = from_json::<C>(json)
        .map_err(|e| Box::new(e) as Box<dyn std::error::Error + Send + Sync>)
        .and_then(|c| {
            c.validate()
                .map(|()| c)
                .map_err(|e| Box::new(e) as Box<dyn std::error::Error + Send + Sync>)
        });
    parsed.map_err(|source| settings_error(py, what, source))
}

/// A config that does not parse, as the `ConfigError` of a settings file named `config`.
fn settings_error(
    py: Python<'_>,
    what: &'static str,
    source: Box<dyn std::error::Error + Send + Sync>,
) -> PyErr {
    errors::to_py(
        py,
        &phyllo::Error::Settings {
            path: PathBuf::from("config"),
            what,
            source,
        },
    )
}

/// Reads an image file (PNG, JPEG, TIFF, PGM/PPM, PFM) as an array: `(H, W)` gray or
/// `(H, W, 3)` RGB, of the file's sample type (uint8, uint16, float32).
#[pyfunction]
fn read_image(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyAny>> {
    let img = run::detached(py, None, |_| phyllo::files::read_image(&path))?;
    Ok(arrays::image_to_py(py, img))
}

/// Writes an array as an image file; the extension picks the format.
#[pyfunction]
fn write_image(py: Python<'_>, path: PathBuf, image: &Bound<'_, PyAny>) -> PyResult<()> {
    let img = arrays::py_to_image(py, "image", image)?;
    run::detached(py, None, |_| {
        phyllo::image::io::write(&path, &img).map_err(phyllo::Error::from)
    })
}

/// An image as gray `float32`, as phyllo converts what it reads before matching (RGB by
/// its luma weights, integer samples unscaled).
#[pyfunction]
fn gray<'py>(py: Python<'py>, image: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let img = arrays::py_to_image(py, "image", image)?;
    Ok(arrays::map_to_py(py, img.to_gray_f32()))
}

/// Matches a rectified pair: `d = x_left − x_right`. `config` is the `[matching]` table as
/// JSON. Returns the disparity, peak and peak-ratio maps and the disparities searched.
#[pyfunction]
#[pyo3(signature = (left, right, config, progress=None))]
fn disparity<'py>(
    py: Python<'py>,
    left: &Bound<'py, PyAny>,
    right: &Bound<'py, PyAny>,
    config: &str,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config: MatchConfig = parse_config_match(py, config)?;
    let (l, r) = (
        Gray::from_py(py, "left", left)?,
        Gray::from_py(py, "right", right)?,
    );
    let (lv, rv) = (l.view()?, r.view()?);
    let (result, span) = run::detached(py, progress, |p| {
        p.stage("match", 1);
        let span = match config.disparities {
            DisparityRange::Span(s) => s,
            DisparityRange::Auto => coarse_span(lv, rv, config.window)?,
            DisparityRange::Depth { .. } => {
                return Err(phyllo::Error::config(
                    "disparities",
                    "a depth range needs the rig: use phyllo.stereo with a rig, or give the \
                     range as MIN:MAX",
                ));
            }
        };
        checkpoint(p)?;
        let params = config.params(span);
        let d = match_views(lv, rv, &params, Kernel::Auto, &|| p.cancelled())?;
        p.advance(1);
        Ok((d, span))
    })?;
    match_dict(py, result, span)
}

/// A match as `{"disparity", "peak", "peak_ratio": maps, "disparities": (min, max)}`.
fn match_dict(
    py: Python<'_>,
    result: phyllo::stereo_match::matcher::Disparity,
    span: phyllo::stereo_match::matcher::DisparitySpan,
) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("disparity", arrays::map_to_py(py, result.disparity))?;
    out.set_item("peak", arrays::map_to_py(py, result.peak))?;
    out.set_item("peak_ratio", arrays::map_to_py(py, result.peak_ratio))?;
    out.set_item("disparities", (span.min_px, span.max_px))?;
    Ok(out)
}

/// The `[matching]` table alone: [`MatchConfig`] is not a settings file of its own.
fn parse_config_match(py: Python<'_>, json: &str) -> PyResult<MatchConfig> {
    let c: MatchConfig =
        from_json(json).map_err(|e| settings_error(py, "matching table", Box::new(e)))?;
    c.validate("").map_err(|e| errors::to_py(py, &e))?;
    Ok(c)
}

/// The address of the first pixel that phyllo reads for a gray input (tests: a C-contiguous
/// `float32` array is read in place).
#[pyfunction]
fn _input_address(py: Python<'_>, image: &Bound<'_, PyAny>) -> PyResult<(usize, bool)> {
    let g = Gray::from_py(py, "image", image)?;
    let v = g.view()?;
    let addr = if v.height() > 0 {
        v.row(0).as_ptr() as usize
    } else {
        0
    };
    Ok((addr, g.is_borrowed()))
}

/// `phyllo disparity` / `phyllo reconstruct` on arrays: the pair (as read: gray or RGB) is
/// rectified with the rig unless `rectified`, matched with `config` (the stereo settings as
/// JSON), and triangulated where the geometry is known.
#[pyfunction]
#[pyo3(signature = (left, right, rig, config, progress=None))]
fn stereo<'py>(
    py: Python<'py>,
    left: &Bound<'py, PyAny>,
    right: &Bound<'py, PyAny>,
    rig: Option<PathBuf>,
    config: &str,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config: phyllo::stereo::StereoConfig = parse_config(py, config)?;
    let l = arrays::py_to_image(py, "left", left)?;
    let r = arrays::py_to_image(py, "right", right)?;
    let (result, span, geometry, rectified_left) = run::detached(py, progress, |p| {
        phyllo::files::same_size(
            "left".as_ref(),
            l.size(),
            "right".as_ref(),
            r.size(),
            "a stereo pair must have one size",
        )?;
        let rig = rig
            .as_deref()
            .map(|path| read_stereo_rig(path, l.size()))
            .transpose()?;
        p.stage("match", 1);
        let pair = StereoPair::from_images(&l, &r, rig.as_ref(), config.rectified)?;
        let span = pair.span(config.matching.disparities, config.matching.window)?;
        checkpoint(p)?;
        let d = pair.match_with(&config.matching.params(span))?;
        p.advance(1);
        let geometry = pair
            .depth_map(&d.disparity)
            .zip(pair.point_map(&d.disparity));
        Ok((d, span, geometry, pair.left_gray))
    })?;
    let out = match_dict(py, result, span)?;
    out.set_item("left_rectified", arrays::map_to_py(py, rectified_left))?;
    if let Some((depth, points)) = geometry {
        out.set_item("depth_mm", arrays::map_to_py(py, depth))?;
        out.set_item("points_mm", arrays::points_to_py(py, points))?;
    }
    Ok(out)
}

/// Measures the leaf discs of one pair (`first`, `second`: the stage's two positions; gray
/// or RGB arrays, converted to gray `float32`); `config` is the disc profile as JSON.
/// Returns one dict per disc of the first image and why the pair is invalid, if it is.
#[pyfunction]
#[pyo3(signature = (first, second, config, references=None, progress=None))]
fn measure_disc_pair<'py>(
    py: Python<'py>,
    first: &Bound<'py, PyAny>,
    second: &Bound<'py, PyAny>,
    config: &str,
    references: Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config: phyllo::discs::DiscConfig = parse_config(py, config)?;
    let gray = |what: &str, o: &Bound<'py, PyAny>| -> PyResult<phyllo::image::GrayF32> {
        Ok(arrays::py_to_image(py, what, o)?.to_gray_f32())
    };
    let (a, b) = (gray("first", first)?, gray("second", second)?);
    let refs = references
        .map(|(x, y)| Ok::<_, PyErr>((gray("references[0]", &x)?, gray("references[1]", &y)?)))
        .transpose()?;
    let m = run::detached(py, progress, |p| {
        p.stage("pair", 1);
        let m = phyllo::discs::measure_pair(&a, &b, refs.as_ref().map(|(x, y)| (x, y)), &config)?;
        p.advance(1);
        Ok(m)
    })?;
    workflows::pair_to_py(py, &m)
}

/// The compiled module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(write_image, m)?)?;
    m.add_function(wrap_pyfunction!(gray, m)?)?;
    m.add_function(wrap_pyfunction!(disparity, m)?)?;
    m.add_function(wrap_pyfunction!(stereo, m)?)?;
    m.add_function(wrap_pyfunction!(measure_disc_pair, m)?)?;
    m.add_function(wrap_pyfunction!(_input_address, m)?)?;
    m.add_function(wrap_pyfunction!(workflows::run_workflow, m)?)?;
    m.add_function(wrap_pyfunction!(workflows::defaults, m)?)?;
    Ok(())
}
