//! Hot-folder ingest: registers the image pairs that other acquisition software writes into a
//! folder, mapping each file name to plate, well, time and image by a pattern with named
//! fields, e.g. `{plate}_{well}_{time_h}h_{image}.png` or `{capture}/{plate}-{well}-{image}.tif`.
//!
//! The folder is scanned in full every interval and reconciled with the database: the
//! database, not a stream of file events, is the truth, so nothing is missed across restarts,
//! on network file systems (which send no inotify events) or past the inotify watch limit,
//! and nothing is registered twice ((campaign, capture, plate, well) is unique, so even two
//! watchers of one folder cannot). A file counts only when it is complete: hidden and
//! temporary names (`.*`, `*.tmp`, `*.part`, `*~`) are skipped, its size and modification time
//! must be unchanged for `settle_s`, and a PNG must end with its IEND chunk and a JPEG with its
//! end-of-image marker. A pair is registered when both of its images are complete.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

use serde::Serialize;

use crate::campaign::{self, CampaignRow, NewObservation};
use crate::error::{Result, ScreenError};
use crate::platform::Platform;

/// A named field of a file-name pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Field {
    Plate,
    Well,
    Capture,
    TimeH,
    Timestamp,
    Image,
}

#[derive(Clone, Debug, PartialEq, Eq)]
enum Part {
    Literal(String),
    Field(Field),
}

/// A file-name pattern: literal text and the fields `{plate}`, `{well}`, `{image}` (`1`/`2`,
/// `first`/`second` or `left`/`right`), and the time as `{time_h}` (hours since the
/// campaign's start), `{timestamp}` (14 digits `YYYYMMDD`, `HHMMSS`, with any separators
/// between the groups, UTC) or only `{capture}` (a cycle name; its time then comes from
/// `{time_h}` or `{timestamp}` too). Paths relative to the watched folder are matched, with
/// `/` between folders.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pattern {
    parts: Vec<Part>,
    text: String,
}

/// What a file name says.
#[derive(Clone, Debug, PartialEq)]
pub struct Named {
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// The capture name: `{capture}`, else the time as written.
    pub capture: String,
    /// Hours since the start.
    pub time_h: f64,
    /// 1 or 2.
    pub image: u8,
}

impl Pattern {
    /// Parses a pattern; every field is known, fields are separated by literal text, and
    /// plate, well, image and a time are present.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = |r: String| ScreenError::invalid(format!("pattern '{text}'"), r);
        let mut parts = Vec::new();
        let mut rest = text;
        while !rest.is_empty() {
            if let Some(open) = rest.find('{') {
                if open > 0 {
                    parts.push(Part::Literal(rest[..open].to_string()));
                }
                let close = rest[open..]
                    .find('}')
                    .ok_or_else(|| bad("a '{' without its '}'".into()))?;
                let name = &rest[open + 1..open + close];
                let f = match name {
                    "plate" => Field::Plate,
                    "well" => Field::Well,
                    "capture" => Field::Capture,
                    "time_h" => Field::TimeH,
                    "timestamp" => Field::Timestamp,
                    "image" => Field::Image,
                    _ => {
                        return Err(bad(format!(
                            "unknown field {{{name}}} (known: plate, well, capture, time_h, timestamp, image)"
                        )));
                    }
                };
                if matches!(parts.last(), Some(Part::Field(_))) {
                    return Err(bad(format!(
                        "{{{name}}} follows another field without text between them"
                    )));
                }
                if parts.contains(&Part::Field(f)) {
                    return Err(bad(format!("{{{name}}} appears twice")));
                }
                parts.push(Part::Field(f));
                rest = &rest[open + close + 1..];
            } else {
                parts.push(Part::Literal(rest.to_string()));
                rest = "";
            }
        }
        for (f, name) in [
            (Field::Plate, "plate"),
            (Field::Well, "well"),
            (Field::Image, "image"),
        ] {
            if !parts.contains(&Part::Field(f)) {
                return Err(bad(format!("needs {{{name}}}")));
            }
        }
        if !parts.contains(&Part::Field(Field::TimeH))
            && !parts.contains(&Part::Field(Field::Timestamp))
        {
            return Err(bad("needs the time: {time_h} or {timestamp}".into()));
        }
        Ok(Self {
            parts,
            text: text.to_string(),
        })
    }

    /// Whether the pattern has `{timestamp}` (which needs the campaign's start time).
    pub fn has_timestamp(&self) -> bool {
        self.parts.contains(&Part::Field(Field::Timestamp))
    }

    /// What `name` says, or `None` when it does not match. `start_s` is the campaign's start
    /// (s since the epoch) for `{timestamp}`.
    pub fn matches(&self, name: &str, start_s: f64) -> Option<Named> {
        let mut values: Vec<(Field, &str)> = Vec::new();
        let mut at = 0;
        for (k, part) in self.parts.iter().enumerate() {
            match part {
                Part::Literal(l) => {
                    if !name[at..].starts_with(l.as_str()) {
                        return None;
                    }
                    at += l.len();
                }
                Part::Field(f) => {
                    // Up to the next literal (its first occurrence), or to the end.
                    let end = match self.parts.get(k + 1) {
                        Some(Part::Literal(l)) => at + name[at..].find(l.as_str())?,
                        _ => name.len(),
                    };
                    let v = &name[at..end];
                    if v.is_empty() || (*f != Field::Capture && v.contains('/')) {
                        return None;
                    }
                    values.push((*f, v));
                    at = end;
                }
            }
        }
        if at != name.len() {
            return None;
        }
        let get = |f: Field| values.iter().find(|v| v.0 == f).map(|v| v.1);
        let image = match get(Field::Image)? {
            "1" | "first" | "left" | "L" | "l" => 1,
            "2" | "second" | "right" | "R" | "r" => 2,
            _ => return None,
        };
        let (time_h, time_text) = if let Some(t) = get(Field::TimeH) {
            (t.parse::<f64>().ok().filter(|v| v.is_finite())?, t)
        } else {
            let t = get(Field::Timestamp)?;
            ((parse_timestamp(t)? - start_s) / 3600.0, t)
        };
        Some(Named {
            plate: get(Field::Plate)?.to_string(),
            well: get(Field::Well)?.to_string(),
            capture: get(Field::Capture).unwrap_or(time_text).to_string(),
            time_h,
            image,
        })
    }
}

impl std::fmt::Display for Pattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// Seconds since the epoch (UTC) of a timestamp's 14 digits `YYYYMMDDHHMMSS` (separators
/// between them are ignored).
pub fn parse_timestamp(text: &str) -> Option<f64> {
    let digits: Vec<i64> = text
        .chars()
        .filter(char::is_ascii_digit)
        .map(|c| i64::from(c as u8 - b'0'))
        .collect();
    if digits.len() != 14 {
        return None;
    }
    let n = |a: usize, b: usize| digits[a..b].iter().fold(0, |acc, d| acc * 10 + d);
    let (y, mo, d, h, mi, s) = (n(0, 4), n(4, 6), n(6, 8), n(8, 10), n(10, 12), n(12, 14));
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 23 || mi > 59 || s > 60 {
        return None;
    }
    // Days from the civil date (H. Hinnant's days_from_civil).
    let yy = if mo <= 2 { y - 1 } else { y };
    let era = yy.div_euclid(400);
    let yoe = yy - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + h * 3600 + mi * 60 + s) as f64)
}

/// How a watch runs.
#[derive(Clone, Debug)]
pub struct WatchOptions {
    /// The folder.
    pub dir: PathBuf,
    /// The file-name pattern.
    pub pattern: Pattern,
    /// Seconds between scans.
    pub interval_s: f64,
    /// How long a file's size and time must stay unchanged (s).
    pub settle_s: f64,
    /// The campaign's start for `{timestamp}` (s since the epoch).
    pub start_s: f64,
    /// Scan until everything complete is registered, then return.
    pub once: bool,
}

/// What a watch did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct WatchStats {
    /// Scans made.
    pub scans: u64,
    /// Pairs registered by this watcher.
    pub registered: u64,
    /// Pairs found that were registered before (by an earlier run or another watcher).
    pub known: u64,
    /// Pairs waiting for an image or for their files to settle, at the last scan.
    pub waiting: u64,
    /// Files whose name does not match the pattern.
    pub unmatched: u64,
}

/// Whether the file's end says it is complete (PNG: IEND chunk; JPEG: EOI marker); other
/// formats are judged by their size and time alone.
fn looks_complete(path: &Path, size: u64) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or_default()
        .to_ascii_lowercase();
    let need: &[u8] = match ext.as_str() {
        "png" => &[0x49, 0x45, 0x4E, 0x44, 0xAE, 0x42, 0x60, 0x82],
        "jpg" | "jpeg" => &[0xFF, 0xD9],
        _ => return size > 0,
    };
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    if size < need.len() as u64 || f.seek(SeekFrom::End(-(need.len() as i64))).is_err() {
        return false;
    }
    let mut tail = vec![0u8; need.len()];
    f.read_exact(&mut tail).is_ok() && tail == need
}

fn skipped(name: &str) -> bool {
    name.starts_with('.')
        || name.ends_with(".tmp")
        || name.ends_with(".part")
        || name.ends_with(".partial")
        || name.ends_with('~')
}

/// Every file under `dir` (relative path with `/`, size, modification time).
fn list(dir: &Path) -> Result<Vec<(String, u64, SystemTime)>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            // A folder removed between listing and reading it.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && d != dir => continue,
            Err(e) => return Err(ScreenError::io("read", &d, e)),
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if skipped(&name) {
                continue;
            }
            let Ok(meta) = e.metadata() else { continue };
            let path = e.path();
            if meta.is_dir() {
                stack.push(path);
            } else if meta.is_file() {
                let rel = path
                    .strip_prefix(dir)
                    .unwrap_or(&path)
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().to_string())
                    .collect::<Vec<_>>()
                    .join("/");
                out.push((
                    rel,
                    meta.len(),
                    meta.modified().unwrap_or(SystemTime::UNIX_EPOCH),
                ));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Watches `opts.dir` for campaign `c` until `stop` (or, with `once`, until every complete
/// pair is registered and nothing is waiting).
pub fn watch(
    p: &Platform,
    c: &CampaignRow,
    opts: &WatchOptions,
    stop: &AtomicBool,
) -> Result<WatchStats> {
    if !opts.dir.is_dir() {
        return Err(ScreenError::invalid(
            opts.dir.display().to_string(),
            "is not a folder",
        ));
    }
    let wells = phyllo::formats::layout::parse_text(&c.layout_csv, Path::new("layout"))?;
    let max_attempts = p.settings().max_attempts;
    let mut stats = WatchStats::default();
    // Per file: its last size and time, and since when they have been unchanged.
    let mut seen: HashMap<String, (u64, SystemTime, Instant)> = HashMap::new();
    let mut warned: BTreeSet<String> = BTreeSet::new();
    loop {
        stats.scans += 1;
        let known: BTreeSet<(String, String, String)> = p.block_on(async {
            Ok::<_, ScreenError>(
                p.db()
                    .rows(
                        "SELECT capture, plate, well FROM observation WHERE campaign_id = $1",
                        &[c.id.into()],
                    )
                    .await?
                    .iter()
                    .map(|r| (r.s(0), r.s(1), r.s(2)))
                    .collect(),
            )
        })?;
        let files = list(&opts.dir)?;
        let now = Instant::now();
        let mut present = BTreeSet::new();
        // Per pair: its time, its two files, and whether both have stayed unchanged long enough.
        type Slot = (f64, [Option<(String, u64)>; 2], bool);
        let mut pairs: BTreeMap<(String, String, String), Slot> = BTreeMap::new();
        let mut unmatched = 0;
        for (rel, size, mtime) in files {
            present.insert(rel.clone());
            let Some(n) = opts.pattern.matches(&rel, opts.start_s) else {
                unmatched += 1;
                continue;
            };
            let entry = seen.entry(rel.clone()).or_insert((size, mtime, now));
            if entry.0 != size || entry.1 != mtime {
                *entry = (size, mtime, now);
            }
            let settled = now.duration_since(entry.2).as_secs_f64() >= opts.settle_s;
            let slot = pairs
                .entry((n.capture.clone(), n.plate.clone(), n.well.clone()))
                .or_insert((n.time_h, [None, None], true));
            slot.1[usize::from(n.image - 1)] = Some((rel, size));
            slot.2 &= settled;
        }
        seen.retain(|k, _| present.contains(k));
        stats.unmatched = unmatched;
        let mut ready = Vec::new();
        let mut waiting = 0;
        let mut known_now = 0;
        for ((capture, plate, well), (time_h, files, settled)) in pairs {
            if known.contains(&(capture.clone(), plate.clone(), well.clone())) {
                known_now += 1;
                continue;
            }
            let [Some((a, sa)), Some((b, sb))] = files else {
                waiting += 1;
                continue;
            };
            if !settled
                || !looks_complete(&opts.dir.join(&a), sa)
                || !looks_complete(&opts.dir.join(&b), sb)
            {
                waiting += 1;
                continue;
            }
            if !wells.contains_key(&(plate.clone(), well.clone())) {
                if warned.insert(format!("{plate}/{well}")) {
                    p.log(
                        "warn",
                        "watch",
                        None,
                        &format!("{a}: plate {plate} well {well} is not in campaign '{}''s layout; skipped", c.name),
                    )?;
                }
                continue;
            }
            ready.push(NewObservation {
                capture,
                time_h,
                plate,
                well,
                first: opts.dir.join(a),
                second: opts.dir.join(b),
                references: None,
            });
        }
        stats.waiting = waiting;
        if stats.scans == 1 {
            stats.known = known_now;
        }
        if !ready.is_empty() {
            let added = p.block_on(async {
                let mut tx = p.db().begin().await?;
                let mut n = 0;
                for o in &ready {
                    if campaign::insert_observation(&mut tx, c, o, max_attempts)
                        .await?
                        .is_some()
                    {
                        n += 1;
                    }
                }
                tx.commit().await?;
                Ok::<_, ScreenError>(n)
            })?;
            stats.registered += added;
            tracing::info!("registered {added} pairs from {}", opts.dir.display());
        }
        if stop.load(Ordering::Relaxed)
            || (opts.once && ready.is_empty() && waiting == 0 && stats.scans > 1)
        {
            break;
        }
        let until = Instant::now() + Duration::from_secs_f64(opts.interval_s.max(0.01));
        while Instant::now() < until && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50).min(until - Instant::now()));
        }
        if stop.load(Ordering::Relaxed) {
            break;
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns() {
        let p = Pattern::parse("{plate}_{well}_{time_h}h_{image}.png").expect("pattern");
        let n = p.matches("P1_A3_1.5h_2.png", 0.0).expect("match");
        assert_eq!(
            (n.plate.as_str(), n.well.as_str(), n.time_h, n.image),
            ("P1", "A3", 1.5, 2)
        );
        assert_eq!(n.capture, "1.5");
        assert!(p.matches("P1_A3_1.5h_3.png", 0.0).is_none());
        assert!(p.matches("P1_A3_1.5h_2.png.bak", 0.0).is_none());
        assert!(p.matches("sub/P1_A3_1.5h_2.png", 0.0).is_none());
        let q =
            Pattern::parse("{capture}/{plate}-{well}-{timestamp}-{image}.png").expect("pattern");
        let t0 = parse_timestamp("20261217T000000").expect("t0");
        let n = q
            .matches("c0003/P2-B6-20261217T043000-left.png", t0)
            .expect("match");
        assert_eq!((n.capture.as_str(), n.time_h, n.image), ("c0003", 4.5, 1));
        for bad in [
            "{plate}{well}_{time_h}_{image}",
            "{plate}_{well}_{image}",
            "{plate}_{well}_{time_h}_{colour}",
            "{plate}_{well",
            "{plate}_{plate}_{time_h}_{image}_{well}",
        ] {
            assert!(Pattern::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn timestamps() {
        assert_eq!(parse_timestamp("19700101-000000"), Some(0.0));
        assert_eq!(parse_timestamp("2000-03-01 00:00:00"), Some(951_868_800.0));
        assert_eq!(parse_timestamp("20001301000000"), None);
        assert_eq!(parse_timestamp("2000"), None);
    }
}
