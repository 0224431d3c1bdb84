//! Two-column tables keyed by a pair's left image: `left,group` (the treatment of each pair)
//! and `left,hours` (its capture time), as `phyllo analyze` takes them. The first row is the
//! header (any names); the key must match the `left` column of `patches.csv` as written.

use std::collections::BTreeMap;
use std::path::Path;

use super::{Table, csv_bytes};
use crate::error::Result;

/// (line, key, value) per row.
type Rows = Vec<(u64, String, String)>;

fn pairs(t: Table) -> Result<(Table, Rows)> {
    if t.header.len() < 2 {
        return Err(t.error(1, "expected two columns: left and a value"));
    }
    let rows: Rows = t
        .rows
        .iter()
        .map(|(line, f)| (*line, f[0].clone(), f[1].clone()))
        .collect();
    // An empty key names no pair (and would be written as a blank line, which readers skip:
    // found by the fuzz target csv_groups).
    if let Some((line, _, _)) = rows.iter().find(|(_, k, _)| k.is_empty()) {
        return Err(t.error(*line, "the left image name is empty"));
    }
    Ok((t, rows))
}

/// Reads a `left,group` table.
pub fn read_groups(path: &Path) -> Result<BTreeMap<String, String>> {
    groups_from_table(Table::read(path)?)
}

/// [`read_groups`] on a table already read ([`Table::parse`] reads one from bytes).
pub fn groups_from_table(t: Table) -> Result<BTreeMap<String, String>> {
    Ok(pairs(t)?.1.into_iter().map(|(_, k, v)| (k, v)).collect())
}

/// Reads a `left,hours` table; an hour that is not a finite number is an error naming the
/// line.
pub fn read_times(path: &Path) -> Result<BTreeMap<String, f64>> {
    times_from_table(Table::read(path)?)
}

/// [`read_times`] on a table already read ([`Table::parse`] reads one from bytes).
pub fn times_from_table(t: Table) -> Result<BTreeMap<String, f64>> {
    let (t, rows) = pairs(t)?;
    rows.into_iter()
        .map(|(line, k, v)| {
            let h = v
                .parse::<f64>()
                .ok()
                .filter(|h| h.is_finite())
                .ok_or_else(|| t.error(line, format!("'{v}' is not a number of hours")))?;
            Ok((k, h))
        })
        .collect()
}

/// Writes a `left,group` table.
pub fn write_groups(path: &Path, groups: &BTreeMap<String, String>) -> Result<()> {
    crate::error::write_file(path, groups_to_csv(groups)?)
}

/// The bytes [`write_groups`] writes.
pub fn groups_to_csv(groups: &BTreeMap<String, String>) -> Result<Vec<u8>> {
    csv_bytes(
        &["left", "group"],
        groups.iter().map(|(k, v)| vec![k.clone(), v.clone()]),
    )
}

/// Writes a `left,hours` table.
pub fn write_times(path: &Path, times: &BTreeMap<String, f64>) -> Result<()> {
    crate::error::write_file(path, times_to_csv(times)?)
}

/// The bytes [`write_times`] writes.
pub fn times_to_csv(times: &BTreeMap<String, f64>) -> Result<Vec<u8>> {
    csv_bytes(
        &["left", "hours"],
        times.iter().map(|(k, v)| vec![k.clone(), v.to_string()]),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_bad_hours() {
        let dir = std::env::temp_dir().join(format!("phyllo-keyed-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut g = BTreeMap::new();
        g.insert("pairs/left, 01.png".to_string(), "drought".to_string());
        let mut t = BTreeMap::new();
        t.insert("pairs/left, 01.png".to_string(), 6.25);
        write_groups(&dir.join("g.csv"), &g).unwrap();
        write_times(&dir.join("t.csv"), &t).unwrap();
        assert_eq!(read_groups(&dir.join("g.csv")).unwrap(), g);
        assert_eq!(read_times(&dir.join("t.csv")).unwrap(), t);
        std::fs::write(dir.join("t.csv"), "left,hours\na.png,soon\n").unwrap();
        let e = read_times(&dir.join("t.csv")).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("soon"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
