//! What the dashboard shows, read from the database: one function per page, each returning a
//! serializable value that the page renders and the JSON API returns as it is.

use std::collections::BTreeMap;
use std::path::Path;

use phyllo::formats::layout;
use phyllo::formats::observations::Observation;
use serde::Serialize;

use super::DashError;
use crate::campaign::{self, CampaignRow};
use crate::db::{Db, Val, now_us};

pub(super) type Result<T> = std::result::Result<T, DashError>;

mod ops;
pub use ops::*;

/// One campaign in the list.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CampaignSummary {
    /// Its name.
    pub name: String,
    /// acquiring (an acquisition is registering pairs), paused (acquisition paused), active
    /// (no acquisition running: captures are submitted) or done.
    pub state: String,
    /// When it was created (µs since the epoch).
    pub created_us: i64,
    /// Observations (stereo pairs) registered.
    pub observations: i64,
    /// Observations whose pipeline has finished (measured or invalid).
    pub finished: i64,
    /// Captures (cycles) registered.
    pub captures: i64,
    /// The latest capture's time (h), when any.
    pub last_time_h: Option<f64>,
    /// Mean time between captures (h), from the first and last capture.
    pub cycle_time_h: Option<f64>,
    /// Finished observations over registered ones (0–1); 1 with none.
    pub progress: f64,
}

fn state_label(row_state: &str, acquiring: bool, acquisition_paused: bool) -> String {
    match (row_state, acquiring, acquisition_paused) {
        ("done", _, _) => "done",
        (_, true, true) => "paused",
        (_, true, false) => "acquiring",
        (s, false, _) => s,
    }
    .to_string()
}

pub(super) async fn core_value(db: &Db, key: &str) -> Result<Option<String>> {
    Ok(db
        .rows("SELECT value FROM core_state WHERE key = $1", &[key.into()])
        .await?
        .first()
        .map(|r| r.s(0)))
}

/// Every campaign, newest first.
pub async fn campaigns(db: &Db) -> Result<Vec<CampaignSummary>> {
    summaries(db, None).await
}

/// The campaigns' summaries (of one campaign by id, or of all): one pass over the
/// observations per figure, grouped by campaign.
async fn summaries(db: &Db, only: Option<i64>) -> Result<Vec<CampaignSummary>> {
    let (cw, ow, args): (&str, &str, Vec<Val>) = match only {
        Some(id) => (
            " WHERE c.id = $1",
            " WHERE campaign_id = $1",
            vec![id.into()],
        ),
        None => ("", "", Vec::new()),
    };
    let rows = db
        .rows(
            &format!(
                "SELECT c.id, c.name, c.state, c.created_us, COALESCE(a.n, 0), COALESCE(a.done, 0), \
                 COALESCE(k.captures, 0), a.tmin, a.tmax FROM campaign c \
                 LEFT JOIN (SELECT campaign_id, COUNT(*) AS n, \
                   SUM(CASE WHEN status IN ('measured', 'invalid') THEN 1 ELSE 0 END) AS done, \
                   MIN(time_h) AS tmin, MAX(time_h) AS tmax FROM observation{ow} GROUP BY campaign_id) a \
                   ON a.campaign_id = c.id \
                 LEFT JOIN (SELECT campaign_id, COUNT(*) AS captures FROM \
                   (SELECT DISTINCT campaign_id, capture FROM observation{ow}) d GROUP BY campaign_id) k \
                   ON k.campaign_id = c.id{cw} ORDER BY c.id DESC"
            ),
            &args,
        )
        .await?;
    let paused = core_value(db, "acquisition").await?.as_deref() == Some("paused");
    let acquiring: Vec<String> = db
        .rows(
            "SELECT key FROM core_state WHERE key LIKE 'acquisition:%'",
            &[],
        )
        .await?
        .iter()
        .map(|r| r.s(0))
        .collect();
    Ok(rows
        .iter()
        .map(|r| {
            let (n, done, captures) = (r.i(4), r.i(5), r.i(6));
            let cycle = match (r.of(7), r.of(8)) {
                (Some(a), Some(b)) if captures > 1 => Some((b - a) / (captures - 1) as f64),
                _ => None,
            };
            let key = format!("acquisition:{}", r.i(0));
            CampaignSummary {
                name: r.s(1),
                state: state_label(&r.s(2), acquiring.contains(&key), paused),
                created_us: r.i(3),
                observations: n,
                finished: done,
                captures,
                last_time_h: r.of(8),
                cycle_time_h: cycle,
                progress: if n > 0 { done as f64 / n as f64 } else { 1.0 },
            }
        })
        .collect())
}

/// A campaign by name; 404 when there is none ([`campaign::find`]'s only invalid case).
async fn find_campaign(db: &Db, name: &str) -> Result<CampaignRow> {
    campaign::find(db, name).await.map_err(|e| match e {
        crate::ScreenError::Invalid { .. } => {
            DashError::NotFound(format!("no campaign named '{name}'"))
        }
        other => other.into(),
    })
}

/// One well of the plate map.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WellCell {
    /// Plate.
    pub plate: String,
    /// Well (`A1`).
    pub well: String,
    /// Row index (0 for A).
    pub row: usize,
    /// Column index (0 for 1).
    pub col: usize,
    /// Treatment from the layout.
    pub treatment: String,
    /// Genotype from the layout.
    pub genotype: String,
    /// The well's first plant (disc), when one was tracked.
    pub plant_id: Option<String>,
    /// Its latest A3D (mm²), among the campaign's last four capture times.
    pub latest_a3d_mm2: Option<f64>,
    /// Its latest measurement's time (h).
    pub latest_time_h: Option<f64>,
    /// Its RGR of A3D between its last two measurements among the campaign's last four
    /// capture times (%/h).
    pub latest_rgr_percent_per_h: Option<f64>,
}

/// Splits `A12` into (row 0, column 11); `None` for other names.
fn well_position(well: &str) -> Option<(usize, usize)> {
    let mut chars = well.chars();
    let r = chars.next()?.to_ascii_uppercase();
    if !r.is_ascii_uppercase() {
        return None;
    }
    let c: usize = chars.as_str().parse().ok()?;
    (c >= 1).then(|| ((r as u8 - b'A') as usize, c - 1))
}

/// A campaign's page.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CampaignOverview {
    /// The campaign.
    pub summary: CampaignSummary,
    /// The hash of its leaf-disc profile.
    pub profile_sha256: String,
    /// The wells of its layout, sorted by plate and well name.
    pub wells: Vec<WellCell>,
    /// The treatments (sorted).
    pub treatments: Vec<String>,
    /// The first image of the latest registered observation (a blob hash).
    pub latest_image: Option<LatestImage>,
}

/// An image of an observation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LatestImage {
    /// Its blob (SHA-256), served at `/blobs/{sha256}`.
    pub sha256: String,
    /// Capture.
    pub capture: String,
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// Time (h).
    pub time_h: f64,
}

/// A campaign's summary, plate map and latest image.
pub async fn campaign_overview(db: &Db, name: &str) -> Result<CampaignOverview> {
    let c = find_campaign(db, name).await?;
    let summary = summaries(db, Some(c.id))
        .await?
        .into_iter()
        .next()
        .ok_or_else(|| DashError::NotFound(format!("no campaign named '{name}'")))?;
    let wells =
        layout::parse_text(&c.layout_csv, Path::new("layout")).map_err(crate::ScreenError::from)?;
    // The measurements of the campaign's last four capture times (an index range, however
    // long the campaign): each well's latest two among them.
    let times: Vec<f64> = db
        .rows(
            "SELECT DISTINCT time_h FROM observation WHERE campaign_id = $1 ORDER BY time_h DESC LIMIT 4",
            &[c.id.into()],
        )
        .await?
        .iter()
        .map(|r| r.f(0))
        .collect();
    let since = times.last().copied().unwrap_or(f64::INFINITY);
    let latest = db
        .rows(
            "SELECT p.plant_key, p.plate, p.well, o.time_h, po.a3d_mm2 FROM observation o \
             JOIN plant_observation po ON po.observation_id = o.id JOIN plant p ON p.id = po.plant_id \
             WHERE o.campaign_id = $1 AND o.time_h >= $2 AND po.a3d_mm2 IS NOT NULL \
             ORDER BY p.plate, p.well, p.disc_index, p.plant_key, o.time_h DESC, o.id DESC",
            &[c.id.into(), since.into()],
        )
        .await?;
    // (plate, well) → (its first plant, its (time h, A3D mm²) measurements, latest first).
    type Latest = (String, Vec<(f64, f64)>);
    let mut per_well: BTreeMap<(String, String), Latest> = BTreeMap::new();
    for r in &latest {
        let key = (r.s(1), r.s(2));
        let e = per_well.entry(key).or_insert_with(|| (r.s(0), Vec::new()));
        if e.0 == r.s(0) {
            e.1.push((r.f(3), r.f(4)));
        }
    }
    let mut cells = Vec::new();
    let mut treatments: Vec<String> = Vec::new();
    for ((plate, well), w) in &wells {
        let (row, col) = well_position(well).unwrap_or((0, cells.len()));
        let m = per_well.get(&(plate.clone(), well.clone()));
        let pts = m.map(|m| m.1.as_slice()).unwrap_or(&[]);
        let rgr = match pts {
            [(t1, a1), (t0, a0), ..] if t1 > t0 && *a0 > 0.0 && *a1 > 0.0 => {
                Some(100.0 * (a1 / a0).ln() / (t1 - t0))
            }
            _ => None,
        };
        if !treatments.contains(&w.treatment) {
            treatments.push(w.treatment.clone());
        }
        cells.push(WellCell {
            plate: plate.clone(),
            well: well.clone(),
            row,
            col,
            treatment: w.treatment.clone(),
            genotype: w.genotype.clone(),
            plant_id: m.map(|m| m.0.clone()),
            latest_a3d_mm2: pts.first().map(|p| p.1),
            latest_time_h: pts.first().map(|p| p.0),
            latest_rgr_percent_per_h: rgr,
        });
    }
    treatments.sort();
    let image = latest_images(db, c.id, 1).await?;
    Ok(CampaignOverview {
        summary,
        profile_sha256: c.profile_hash.clone(),
        wells: cells,
        treatments,
        latest_image: image.into_iter().next(),
    })
}

/// The first images of a campaign's `n` latest registered observations, newest first.
pub(super) async fn latest_images(db: &Db, campaign: i64, n: i64) -> Result<Vec<LatestImage>> {
    Ok(db
        .rows(
            "SELECT first_blob, capture, plate, well, time_h FROM observation \
             WHERE campaign_id = $1 AND first_blob IS NOT NULL ORDER BY id DESC LIMIT $2",
            &[campaign.into(), n.into()],
        )
        .await?
        .iter()
        .map(|r| LatestImage {
            sha256: r.s(0),
            capture: r.s(1),
            plate: r.s(2),
            well: r.s(3),
            time_h: r.f(4),
        })
        .collect())
}

/// A job as a plant's page lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JobBrief {
    /// Its id.
    pub id: i64,
    /// Its type.
    pub job_type: String,
    /// Its state.
    pub state: String,
    /// Runs so far.
    pub attempt: i64,
    /// The hash of the configuration it ran with (`/api/configs/{hash}`).
    pub config_sha256: Option<String>,
    /// Its input (JSON).
    pub input: serde_json::Value,
    /// The last error.
    pub error: Option<String>,
    /// When it started and finished (µs since the epoch).
    pub started_us: Option<i64>,
    /// When it finished.
    pub finished_us: Option<i64>,
}

pub(super) fn job_brief(r: &crate::db::Row, at: usize) -> JobBrief {
    JobBrief {
        id: r.i(at),
        job_type: r.s(at + 1),
        state: r.s(at + 2),
        attempt: r.i(at + 3),
        config_sha256: r.os(at + 4),
        input: serde_json::from_str(&r.s(at + 5)).unwrap_or(serde_json::Value::Null),
        error: r.os(at + 6),
        started_us: r.oi(at + 7),
        finished_us: r.oi(at + 8),
    }
}

pub(super) const JOB_COLUMNS: &str = "j.id, j.job_type, j.state, j.attempt, j.config_hash, j.input, j.error, j.started_us, j.finished_us";

/// One capture of a plant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlantCapture {
    /// The observation's id.
    pub observation_id: i64,
    /// Capture.
    pub capture: String,
    /// Time (h).
    pub time_h: f64,
    /// The observation's pipeline status (new, registered, measured, invalid).
    pub observation_status: String,
    /// The disc's status (VALID or INVALID: reason).
    pub status: String,
    /// A2D (px).
    pub a2d_px: i64,
    /// A2D (mm²).
    pub a2d_mm2: Option<f64>,
    /// A3D (mm²).
    pub a3d_mm2: Option<f64>,
    /// Mean distance (mm).
    pub mean_z_mm: Option<f64>,
    /// The disc's crop (a blob hash).
    pub crop_sha256: String,
    /// Its mask.
    pub mask_sha256: String,
    /// SHA-256 of the first and second image.
    pub input_sha256: (Option<String>, Option<String>),
    /// The jobs of the observation.
    pub jobs: Vec<JobBrief>,
}

/// One RGR value of a plant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RgrPoint {
    /// Midpoint time (h).
    pub time_h: f64,
    /// RGR of A2D (%/h).
    pub rgr_a2d_percent_per_h: f64,
    /// RGR of A3D (%/h), with the profile's running mean.
    pub rgr_a3d_percent_per_h: f64,
}

/// A plant's page.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlantDetail {
    /// The campaign.
    pub campaign: String,
    /// The plant (`plate:well:n`).
    pub plant_id: String,
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// Treatment.
    pub treatment: String,
    /// Genotype.
    pub genotype: String,
    /// Its captures in time order.
    pub captures: Vec<PlantCapture>,
    /// Its growth, as `phyllo discs` computes it.
    pub rgr: Vec<RgrPoint>,
    /// The nights within the captures' time span (h, h), from the profile's light schedule.
    pub nights_h: Vec<(f64, f64)>,
}

/// A plant's measurements, crops, growth and jobs.
pub async fn plant(db: &Db, campaign_name: &str, plant_id: &str) -> Result<PlantDetail> {
    let c = find_campaign(db, campaign_name).await?;
    let rows = db
        .rows(
            "SELECT id, plate, well FROM plant WHERE campaign_id = $1 AND plant_key = $2",
            &[c.id.into(), plant_id.into()],
        )
        .await?;
    let Some(p) = rows.first() else {
        return Err(DashError::NotFound(format!(
            "campaign '{campaign_name}' has no plant '{plant_id}'"
        )));
    };
    let (pid, plate, well) = (p.i(0), p.s(1), p.s(2));
    let wells =
        layout::parse_text(&c.layout_csv, Path::new("layout")).map_err(crate::ScreenError::from)?;
    let (treatment, genotype) = wells
        .get(&(plate.clone(), well.clone()))
        .map(|w| (w.treatment.clone(), w.genotype.clone()))
        .unwrap_or_default();
    let caps = db
        .rows(
            "SELECT o.id, o.capture, o.time_h, o.status, po.status, po.a2d_px, po.a2d_mm2, po.a3d_mm2, \
             po.mean_z_mm, po.crop_blob, po.mask_blob, o.first_blob, o.second_blob \
             FROM plant_observation po JOIN observation o ON o.id = po.observation_id \
             WHERE po.plant_id = $1 ORDER BY o.time_h, o.id",
            &[pid.into()],
        )
        .await?;
    let jobs = db
        .rows(
            &format!(
                "SELECT j.observation_id, {JOB_COLUMNS} FROM job j \
                 JOIN plant_observation po ON po.observation_id = j.observation_id \
                 WHERE po.plant_id = $1 ORDER BY j.id"
            ),
            &[pid.into()],
        )
        .await?;
    let mut by_obs: BTreeMap<i64, Vec<JobBrief>> = BTreeMap::new();
    for r in &jobs {
        by_obs.entry(r.i(0)).or_default().push(job_brief(r, 1));
    }
    let captures: Vec<PlantCapture> = caps
        .iter()
        .map(|r| PlantCapture {
            observation_id: r.i(0),
            capture: r.s(1),
            time_h: r.f(2),
            observation_status: r.s(3),
            status: r.s(4),
            a2d_px: r.i(5),
            a2d_mm2: r.of(6),
            a3d_mm2: r.of(7),
            mean_z_mm: r.of(8),
            crop_sha256: r.s(9),
            mask_sha256: r.s(10),
            input_sha256: (r.os(11), r.os(12)),
            jobs: by_obs.remove(&r.i(0)).unwrap_or_default(),
        })
        .collect();
    let obs: Vec<Observation> = captures
        .iter()
        .map(|k| Observation {
            capture: k.capture.clone(),
            time_h: k.time_h,
            plate: plate.clone(),
            well: well.clone(),
            plant_id: plant_id.to_string(),
            treatment: treatment.clone(),
            a2d_px: k.a2d_px.max(0) as usize,
            a2d_mm2: k.a2d_mm2,
            a3d_mm2: k.a3d_mm2,
            status: k.status.clone(),
            input_sha256: Default::default(),
        })
        .collect();
    let rgr = phyllo::campaign::growth_rates(&obs, c.profile.running_mean_h())
        .into_iter()
        .map(|g| RgrPoint {
            time_h: g.time_h,
            rgr_a2d_percent_per_h: g.rgr_a2d_percent_per_h,
            rgr_a3d_percent_per_h: g.rgr_a3d_percent_per_h,
        })
        .collect();
    let nights_h = match (captures.first(), captures.last()) {
        (Some(a), Some(b)) => c.profile.schedule().nights(a.time_h, b.time_h),
        _ => Vec::new(),
    };
    Ok(PlantDetail {
        campaign: c.name.clone(),
        plant_id: plant_id.to_string(),
        plate,
        well,
        treatment,
        genotype,
        captures,
        rgr,
        nights_h,
    })
}

/// A campaign's observations and growth, as `phyllo discs` and `phyllo screen export` write
/// them.
pub async fn campaign_tables(
    db: &Db,
    name: &str,
) -> Result<(Vec<Observation>, Vec<phyllo::formats::growth::Growth>)> {
    let c = find_campaign(db, name).await?;
    let obs = campaign::observations(db, &c).await?;
    let growth = phyllo::campaign::growth_rates(&obs, c.profile.running_mean_h());
    Ok((obs, growth))
}

/// A stored configuration by its hash (a profile, rules or a job's parameters).
pub async fn config(db: &Db, sha256: &str) -> Result<serde_json::Value> {
    let rows = db
        .rows(
            "SELECT scope, body FROM config WHERE hash = $1",
            &[sha256.into()],
        )
        .await?;
    let Some(r) = rows.first() else {
        return Err(DashError::NotFound(format!(
            "no configuration with hash {sha256}"
        )));
    };
    let body: serde_json::Value = serde_json::from_str(&r.s(1)).unwrap_or(serde_json::Value::Null);
    Ok(serde_json::json!({ "sha256": sha256, "scope": r.s(0), "body": body }))
}

/// The live counters the pages show in their header (sent as server-sent events).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Live {
    /// Jobs per state.
    pub jobs: BTreeMap<String, i64>,
    /// Nodes whose state is running.
    pub nodes_running: i64,
    /// `acquisition` in `core_state`.
    pub acquisition: String,
    /// `processing` in `core_state`.
    pub processing: String,
    /// When (µs since the epoch).
    pub time_us: i64,
}

/// The live counters.
pub async fn live(db: &Db) -> Result<Live> {
    let mut jobs: BTreeMap<String, i64> = crate::queue::state::ALL
        .iter()
        .map(|s| (s.to_string(), 0))
        .collect();
    for r in db
        .rows("SELECT state, COUNT(*) FROM job GROUP BY state", &[])
        .await?
    {
        jobs.insert(r.s(0), r.i(1));
    }
    let nodes = db
        .rows("SELECT COUNT(*) FROM nodes WHERE state = 'running'", &[])
        .await?
        .first()
        .map_or(0, |r| r.i(0));
    Ok(Live {
        jobs,
        nodes_running: nodes,
        acquisition: core_value(db, "acquisition")
            .await?
            .unwrap_or_else(|| "active".into()),
        processing: core_value(db, "processing")
            .await?
            .unwrap_or_else(|| "active".into()),
        time_us: now_us(),
    })
}
