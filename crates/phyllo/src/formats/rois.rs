//! Manual leaf regions (the ROIs of Biskup 2009, §5.1): a JSON list of
//! `{"id": "...", "polygon": [[x, y], ...]}` in left-image pixels (before rectification), one
//! leaf patch per region. The id names the same leaf across a time series.
//!
//! A region may also give the leaflet's `"base": [x, y]` and `"tip": [x, y]` (both or
//! neither, in the same pixels): its midvein runs from the one to the other, and
//! `phyllo leaf-angles` then reports the leaflet's orientation ([`crate::orientation`]).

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
    /// Where the leaflet's midvein starts (the petiole's end), in left-image pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<[f64; 2]>,
    /// Where the midvein ends (the leaflet's tip), in left-image pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip: Option<[f64; 2]>,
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
        let field = |name: &str| format!("{}: region '{}', {name}", path.display(), r.id);
        match (r.base, r.tip) {
            (None, None) => {}
            (Some(b), Some(t)) => {
                for (name, p) in [("base", b), ("tip", t)] {
                    if p.iter().any(|v| !v.is_finite()) {
                        return Err(Error::config(field(name), "is NaN or infinite"));
                    }
                }
                if (b[0] - t[0]).hypot(b[1] - t[1]) < 2.0 {
                    return Err(Error::config(
                        field("tip"),
                        "lies within 2 px of the base: the midvein needs two distinct points",
                    ));
                }
            }
            (Some(_), None) => {
                return Err(Error::config(field("tip"), "missing: a base needs a tip"));
            }
            (None, Some(_)) => {
                return Err(Error::config(field("base"), "missing: a tip needs a base"));
            }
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
        let mut r = vec![Region {
            id: "leaf \"3\"".into(),
            polygon: vec![[0.0, 0.0], [10.5, 0.0], [5.0, 8.0]],
            base: None,
            tip: None,
        }];
        let text = serde_json::to_string(&r).unwrap();
        assert!(!text.contains("base"), "{text}");
        assert_eq!(parse(&text, p).unwrap(), r);
        r[0].base = Some([1.0, 1.0]);
        r[0].tip = Some([5.0, 6.0]);
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(parse(&text, p).unwrap(), r);
        let e = parse(
            r#"[{"id": "a", "polygon": [[0, 0], [9, 1], [4, 5]], "base": [1, 1]}]"#,
            p,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("'a', tip") && e.to_string().contains("missing"),
            "{e}"
        );
        let e = parse(
            r#"[{"id": "a", "polygon": [[0, 0], [9, 1], [4, 5]], "base": [1, 1], "tip": [1, 2]}]"#,
            p,
        )
        .unwrap_err();
        assert!(e.to_string().contains("within 2 px"), "{e}");
        let e = parse(r#"[{"id": "a", "polygon": [[0, 0], [1, 1]]}]"#, p).unwrap_err();
        assert!(e.to_string().contains("needs at least 3"), "{e}");
        let e = parse(r#"[{"id": "a", "points": []}]"#, p).unwrap_err();
        assert!(e.to_string().contains("rois.json"), "{e}");
    }
}
