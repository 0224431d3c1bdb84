//! The plate layout of a disc campaign: what grows in each well.
//!
//! CSV with the header `plate,well,treatment,genotype,leaf,position` (any column order; more
//! columns are ignored): `plate`, `well` and `treatment` are required, `genotype` may be empty,
//! `leaf` is the leaf number or empty, `position` the disc's place on the lamina (`base`,
//! `middle`, `tip`) or empty. An optional `replicate` column names the leaf a disc was
//! punched from: discs of one treatment and replicate are subsamples, averaged in the
//! window RGR ([`crate::growth_window`]). Each (plate, well) appears once.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::{Table, csv_bytes};
use crate::error::Result;

/// The header, in column order.
pub const HEADER: [&str; 6] = ["plate", "well", "treatment", "genotype", "leaf", "position"];

/// One well of the layout.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Well {
    /// Treatment.
    pub treatment: String,
    /// Genotype.
    pub genotype: String,
    /// Leaf number.
    pub leaf: Option<u32>,
    /// Position on the lamina: base, middle or tip (or empty).
    pub position: String,
    /// The replicate (the leaf the disc comes from), or empty.
    pub replicate: String,
}

/// (plate, well) → its description.
pub type Layout = BTreeMap<(String, String), Well>;

/// Reads a layout; errors name the file and line.
pub fn read(path: &Path) -> Result<Layout> {
    from_table(&Table::read(path)?)
}

/// Parses a layout held as text (a database copy); `path` names it in errors.
pub fn parse_text(text: &str, path: &Path) -> Result<Layout> {
    from_table(&Table::parse(text.as_bytes(), path)?)
}

/// [`read`] on a table already read ([`Table::parse`] reads one from bytes).
pub fn from_table(t: &Table) -> Result<Layout> {
    let c: Vec<usize> = HEADER.iter().map(|n| t.column(n)).collect::<Result<_>>()?;
    let c_rep = t.optional_column("replicate");
    let mut layout = Layout::new();
    for (line, f) in &t.rows {
        let line = *line;
        let (plate, well) = (f[c[0]].clone(), f[c[1]].clone());
        if plate.is_empty() || well.is_empty() || f[c[2]].is_empty() {
            return Err(t.error(line, "plate, well and treatment must not be empty"));
        }
        let leaf = if f[c[4]].is_empty() {
            None
        } else {
            Some(
                f[c[4]]
                    .parse::<u32>()
                    .map_err(|_| t.error(line, format!("leaf '{}' is not a number", f[c[4]])))?,
            )
        };
        let position = f[c[5]].to_lowercase();
        if !["", "base", "middle", "tip"].contains(&position.as_str()) {
            return Err(t.error(line, format!("position '{}': base, middle or tip", f[c[5]])));
        }
        let w = Well {
            treatment: f[c[2]].clone(),
            genotype: f[c[3]].clone(),
            leaf,
            position,
            replicate: c_rep.map(|c| f[c].clone()).unwrap_or_default(),
        };
        if layout.insert((plate.clone(), well.clone()), w).is_some() {
            return Err(t.error(line, format!("plate {plate} well {well} appears twice")));
        }
    }
    Ok(layout)
}

/// Writes a layout.
pub fn write(path: &Path, layout: &Layout) -> Result<()> {
    crate::error::write_file(path, to_csv(layout)?)
}

/// The bytes [`write`] writes.
pub fn to_csv(layout: &Layout) -> Result<Vec<u8>> {
    let mut header = HEADER.to_vec();
    header.push("replicate");
    csv_bytes(
        &header,
        layout.iter().map(|((plate, well), w)| {
            vec![
                plate.clone(),
                well.clone(),
                w.treatment.clone(),
                w.genotype.clone(),
                w.leaf.map_or(String::new(), |l| l.to_string()),
                w.position.clone(),
                w.replicate.clone(),
            ]
        }),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors_name_the_line() {
        let dir = std::env::temp_dir().join(format!("phyllo-layout-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut l = Layout::new();
        l.insert(
            ("P1".into(), "A1".into()),
            Well {
                treatment: "control, 20 °C".into(),
                genotype: "Col-0".into(),
                leaf: Some(3),
                position: "tip".into(),
                replicate: "plant 7, leaf 3".into(),
            },
        );
        l.insert(
            ("P1".into(), "A2".into()),
            Well {
                treatment: "stf-1".into(),
                genotype: String::new(),
                leaf: None,
                position: String::new(),
                replicate: String::new(),
            },
        );
        let p = dir.join("layout.csv");
        write(&p, &l).unwrap();
        assert_eq!(read(&p).unwrap(), l);
        std::fs::write(
            &p,
            "# plate layout\nPlate, Well,treatment,genotype,leaf,position\n\nP1,A1,c,,x,\n",
        )
        .unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("leaf 'x'"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
