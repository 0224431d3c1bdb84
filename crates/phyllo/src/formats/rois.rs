//! Manual leaf regions (the ROIs of Biskup 2009, §5.1): a JSON list of
//! `{"id": "...", "polygon": [[x, y], ...]}` in left-image pixels (before rectification), one
//! leaf patch per region. The id names the same leaf across a time series.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A manual region: a polygon in left-image pixels, with an id.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// The region's id.
    pub id: String,
    /// Vertices `[x, y]` in left-image pixels.
    pub polygon: Vec<[f64; 2]>,
}

/// Parses an ROI list; `path` names the source in errors.
pub fn parse(text: &str, path: &Path) -> Result<Vec<Region>> {
    let regions: Vec<Region> = serde_json::from_str(text).map_err(|e| Error::Settings {
        path: path.to_path_buf(),
        what: "ROI list (a JSON list of {\"id\": \"...\", \"polygon\": [[x, y], ...]})",
        source: Box::new(e),
    })?;
    for r in &regions {
        if r.polygon.len() < 3 {
            return Err(Error::config(
                format!("{}: region '{}'", path.display(), r.id),
                format!("{} vertices; a polygon needs at least 3", r.polygon.len()),
            ));
        }
        if r.polygon.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::config(
                format!("{}: region '{}'", path.display(), r.id),
                "a vertex is NaN or infinite",
            ));
        }
    }
    Ok(regions)
}

/// Reads an ROI list.
pub fn read(path: &Path) -> Result<Vec<Region>> {
    parse(&crate::error::read_text(path)?, path)
}

/// Writes an ROI list (pretty JSON).
pub fn write(path: &Path, regions: &[Region]) -> Result<()> {
    let text = serde_json::to_string_pretty(regions).map_err(|e| Error::Encode {
        what: path.display().to_string(),
        source: Box::new(e),
    })?;
    crate::error::write_file(path, text)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_bad_polygons() {
        let p = Path::new("rois.json");
        let r = vec![Region {
            id: "leaf \"3\"".into(),
            polygon: vec![[0.0, 0.0], [10.5, 0.0], [5.0, 8.0]],
        }];
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(parse(&text, p).unwrap(), r);
        let e = parse(r#"[{"id": "a", "polygon": [[0, 0], [1, 1]]}]"#, p).unwrap_err();
        assert!(e.to_string().contains("needs at least 3"), "{e}");
        let e = parse(r#"[{"id": "a", "points": []}]"#, p).unwrap_err();
        assert!(e.to_string().contains("rois.json"), "{e}");
    }
}
