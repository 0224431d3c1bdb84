//! Campaigns: created from a plate layout, a leaf-disc profile and rules (each configuration
//! checked against `config_spec` and stored by its hash, so every result traces to its exact
//! parameters); captures submitted as observations with their first job; and the export of a
//! campaign into the files `phyllo discs` writes.

use std::path::{Path, PathBuf};

use phyllo::campaign::{Campaign, CampaignReport, Observation, growth_rates, statistics};
use phyllo::discs::DiscConfig;
use phyllo::formats::{captures, layout};
use phyllo::workflow::{Report, Settings};
use serde_json::Value;

use crate::blob::sha256_hex;
use crate::db::{Db, Tx, Val, now_us};
use crate::error::{Result, ScreenError};
use crate::platform::Platform;
use crate::queue::{self, NewJob};
use crate::rules::{self, RulesFile};

/// A campaign as the database holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct CampaignRow {
    /// Its id.
    pub id: i64,
    /// Its name.
    pub name: String,
    /// active, paused or done.
    pub state: String,
    /// The hash of its leaf-disc profile.
    pub profile_hash: String,
    /// The profile.
    pub profile: DiscConfig,
    /// The plate layout (CSV text).
    pub layout_csv: String,
}

/// What a new campaign is made of.
#[derive(Clone, Debug)]
pub struct NewCampaign {
    /// Its unique name.
    pub name: String,
    /// The plate layout CSV.
    pub layout: PathBuf,
    /// The leaf-disc profile (TOML); the defaults when none.
    pub config: Option<PathBuf>,
    /// The rules (TOML); the disc workflow when none.
    pub rules: Option<PathBuf>,
}

/// Canonical JSON of a serializable value and its SHA-256.
pub fn hashed_json(value: &impl serde::Serialize) -> Result<(String, String)> {
    let body = serde_json::to_string(value).map_err(|e| ScreenError::Json {
        what: "configuration".into(),
        source: e,
    })?;
    let hash = sha256_hex(body.as_bytes());
    Ok((body, hash))
}

async fn store_config(
    tx: &mut Tx,
    scope: &str,
    value: &impl serde::Serialize,
) -> Result<(i64, String)> {
    let (body, hash) = hashed_json(value)?;
    tx.exec(
        "INSERT INTO config (scope, hash, body, created_us) VALUES ($1, $2, $3, $4) ON CONFLICT (hash) DO NOTHING",
        &[scope.into(), hash.as_str().into(), body.into(), now_us().into()],
    )
    .await?;
    let id = tx
        .rows(
            "SELECT id FROM config WHERE hash = $1",
            &[hash.as_str().into()],
        )
        .await?
        .first()
        .map_or(0, |r| r.i(0));
    Ok((id, hash))
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| ScreenError::io("read", path, e))
}

/// A campaign checked and ready to store: what [`create`] makes of its files and the
/// dashboard of its form fields.
#[derive(Clone, Debug)]
pub struct CheckedCampaign {
    /// Its unique name (not empty).
    pub name: String,
    /// The plate layout (CSV text, parsed once to check it).
    pub layout_csv: String,
    /// The leaf-disc profile, checked against `config_spec`.
    pub profile: DiscConfig,
    /// The rules, checked against the job types and the rule registry.
    pub rules: RulesFile,
}

/// Which part of a new campaign is wrong, and how.
#[derive(Debug)]
pub enum CampaignField {
    /// The name.
    Name(ScreenError),
    /// The plate layout.
    Layout(ScreenError),
    /// The leaf-disc profile.
    Profile(ScreenError),
    /// The rules.
    Rules(ScreenError),
}

impl CampaignField {
    /// The error, whichever field it belongs to.
    pub fn into_error(self) -> ScreenError {
        match self {
            Self::Name(e) | Self::Layout(e) | Self::Profile(e) | Self::Rules(e) => e,
        }
    }
}

impl CheckedCampaign {
    /// Checks a new campaign given as text: the layout CSV, the profile TOML (`None`: the
    /// defaults) and the rules TOML (`None`: the disc workflow); `sources` names each in
    /// errors (layout, profile, rules). An error says which field is wrong.
    pub fn from_text(
        name: &str,
        layout_csv: &str,
        profile_toml: Option<&str>,
        rules_toml: Option<&str>,
        sources: [&str; 3],
    ) -> std::result::Result<Self, CampaignField> {
        if name.trim().is_empty() {
            return Err(CampaignField::Name(ScreenError::invalid(
                "campaign name",
                "must not be empty",
            )));
        }
        layout::parse_text(layout_csv, Path::new(sources[0]))
            .map_err(|e| CampaignField::Layout(e.into()))?;
        let profile = match profile_toml {
            Some(text) => DiscConfig::from_toml(text, Path::new(sources[1]))
                .map_err(|e| CampaignField::Profile(e.into()))?,
            None => DiscConfig::default(),
        };
        let json = serde_json::to_value(&profile).map_err(|e| {
            CampaignField::Profile(ScreenError::Json {
                what: "profile".into(),
                source: e,
            })
        })?;
        crate::spec::check("profile", &json, sources[1]).map_err(CampaignField::Profile)?;
        let rules = match rules_toml {
            Some(text) => RulesFile::parse(text, sources[2]).map_err(CampaignField::Rules)?,
            None => RulesFile::disc_workflow(),
        };
        Ok(Self {
            name: name.to_string(),
            layout_csv: layout_csv.to_string(),
            profile,
            rules,
        })
    }
}

/// Creates a campaign. Every file is read and checked first (the layout, the profile against
/// `config_spec`, the rules against the job types and the rule registry); nothing is stored
/// when anything is wrong, nor when the name exists.
pub fn create(p: &Platform, new: &NewCampaign) -> Result<i64> {
    let layout_text = read_text(&new.layout)?;
    let profile_text = new.config.as_deref().map(read_text).transpose()?;
    let rules_text = new.rules.as_deref().map(read_text).transpose()?;
    let names = [
        new.layout.display().to_string(),
        new.config
            .as_ref()
            .map_or("the default profile".to_string(), |c| {
                c.display().to_string()
            }),
        new.rules
            .as_ref()
            .map_or("the disc workflow".to_string(), |c| c.display().to_string()),
    ];
    let checked = CheckedCampaign::from_text(
        &new.name,
        &layout_text,
        profile_text.as_deref(),
        rules_text.as_deref(),
        [&names[0], &names[1], &names[2]],
    )
    .map_err(CampaignField::into_error)?;
    p.block_on(insert_campaign(p.db(), &checked))
}

/// Stores a checked campaign in one transaction; refused when the name exists.
pub async fn insert_campaign(db: &Db, new: &CheckedCampaign) -> Result<i64> {
    let mut tx = db.begin().await?;
    let exists = tx
        .rows(
            "SELECT id FROM campaign WHERE name = $1",
            &[new.name.as_str().into()],
        )
        .await?;
    if !exists.is_empty() {
        return Err(ScreenError::invalid(
            format!("campaign '{}'", new.name),
            "a campaign of this name exists; choose another name",
        ));
    }
    let rows = tx
        .rows(
            "INSERT INTO campaign (name, state, layout_csv, created_us) VALUES ($1, 'active', $2, $3) RETURNING id",
            &[new.name.as_str().into(), new.layout_csv.as_str().into(), now_us().into()],
        )
        .await?;
    let id = rows.first().map_or(0, |r| r.i(0));
    let (profile_id, _) = store_config(&mut tx, "profile", &new.profile).await?;
    let (rules_id, _) = store_config(&mut tx, "rules", &new.rules).await?;
    for (role, cid) in [("profile", profile_id), ("rules", rules_id)] {
        tx.exec(
            "INSERT INTO campaign_config (campaign_id, role, config_id) VALUES ($1, $2, $3)",
            &[id.into(), role.into(), cid.into()],
        )
        .await?;
    }
    rules::store(&mut tx, id, &new.rules).await?;
    tx.commit().await?;
    Ok(id)
}

/// A campaign with its profile (the columns [`row`] reads).
const CAMPAIGN_SELECT: &str = "SELECT c.id, c.name, c.state, c.layout_csv, f.hash, f.body FROM campaign c \
     JOIN campaign_config cc ON cc.campaign_id = c.id AND cc.role = 'profile' \
     JOIN config f ON f.id = cc.config_id";

/// A campaign by name.
pub async fn find(db: &Db, name: &str) -> Result<CampaignRow> {
    let rows = db
        .rows(
            &format!("{CAMPAIGN_SELECT} WHERE c.name = $1"),
            &[name.into()],
        )
        .await?;
    let r = rows.first().ok_or_else(|| {
        ScreenError::invalid(format!("campaign '{name}'"), "no campaign of this name")
    })?;
    row(r)
}

/// A campaign by id.
pub async fn by_id(db: &Db, id: i64) -> Result<CampaignRow> {
    let rows = db
        .rows(&format!("{CAMPAIGN_SELECT} WHERE c.id = $1"), &[id.into()])
        .await?;
    let r = rows.first().ok_or_else(|| {
        ScreenError::invalid(format!("campaign {id}"), "no campaign with this id")
    })?;
    row(r)
}

fn row(r: &crate::db::Row) -> Result<CampaignRow> {
    let profile: DiscConfig = serde_json::from_str(&r.s(5)).map_err(|e| ScreenError::Json {
        what: "campaign profile".into(),
        source: e,
    })?;
    Ok(CampaignRow {
        id: r.i(0),
        name: r.s(1),
        state: r.s(2),
        layout_csv: r.s(3),
        profile_hash: r.s(4),
        profile,
    })
}

/// What a submission did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Submitted {
    /// New observations (each with its first job).
    pub observations: usize,
    /// Rows already submitted before (skipped).
    pub duplicates: usize,
}

/// Submits a captures table (the format `phyllo discs` reads): each row becomes an
/// observation and its `register` job. Every row is checked first — its plate and well in
/// the layout, its image files there — and nothing is stored when any is wrong. Rows already
/// submitted are skipped (their de-duplication key).
pub fn submit(p: &Platform, campaign: &str, captures_csv: &Path) -> Result<Submitted> {
    let caps = captures::read(captures_csv)?;
    let c = p.block_on(find(p.db(), campaign))?;
    let wells = layout::parse_text(&c.layout_csv, Path::new("layout"))?;
    for cap in &caps {
        let at = format!(
            "{}: line {} (capture {})",
            captures_csv.display(),
            cap.line,
            cap.capture
        );
        if !wells.contains_key(&(cap.plate.clone(), cap.well.clone())) {
            return Err(ScreenError::invalid(
                at,
                format!(
                    "plate {} well {} is not in the campaign's layout",
                    cap.plate, cap.well
                ),
            ));
        }
        let mut files = vec![&cap.first, &cap.second];
        if let Some((a, b)) = &cap.references {
            files.extend([a, b]);
        }
        for f in files {
            if !f.is_file() {
                return Err(ScreenError::invalid(
                    at,
                    format!("{} is missing", f.display()),
                ));
            }
        }
    }
    let max_attempts = p.settings().max_attempts;
    p.block_on(async {
        let mut tx = p.db().begin().await?;
        let mut out = Submitted::default();
        for cap in &caps {
            let s = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
            let row = NewObservation {
                capture: cap.capture.clone(),
                time_h: cap.time_h,
                plate: cap.plate.clone(),
                well: cap.well.clone(),
                first: s(&cap.first),
                second: s(&cap.second),
                references: cap.references.as_ref().map(|r| (s(&r.0), s(&r.1))),
            };
            if insert_observation(&mut tx, &c, &row, max_attempts)
                .await?
                .is_some()
            {
                out.observations += 1;
            } else {
                out.duplicates += 1;
            }
        }
        tx.commit().await?;
        p.db().analyze(&["observation", "job"]).await?;
        Ok(out)
    })
}

/// One stereo pair to register: a captures row with its files.
#[derive(Clone, Debug, PartialEq)]
pub struct NewObservation {
    /// The capture (cycle) it belongs to.
    pub capture: String,
    /// Its time (h since the campaign's start).
    pub time_h: f64,
    /// Plate.
    pub plate: String,
    /// Well.
    pub well: String,
    /// The first image.
    pub first: PathBuf,
    /// The second image.
    pub second: PathBuf,
    /// Reference images of the empty well, when taken.
    pub references: Option<(PathBuf, PathBuf)>,
}

/// Inserts one observation and its `register` job inside `tx`; `None` when (campaign,
/// capture, plate, well) was registered before (nothing is stored then).
pub async fn insert_observation(
    tx: &mut Tx,
    c: &CampaignRow,
    o: &NewObservation,
    max_attempts: i64,
) -> Result<Option<i64>> {
    let s = |p: &Path| p.display().to_string();
    let rows = tx
        .rows(
            "INSERT INTO observation (campaign_id, capture, time_h, plate, well, source_first, source_second, \
             source_first_ref, source_second_ref, status, created_us) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, 'new', $10) \
             ON CONFLICT (campaign_id, capture, plate, well) DO NOTHING RETURNING id",
            &[
                c.id.into(),
                o.capture.as_str().into(),
                Val::from(o.time_h),
                o.plate.as_str().into(),
                o.well.as_str().into(),
                s(&o.first).into(),
                s(&o.second).into(),
                o.references.as_ref().map(|r| s(&r.0)).into(),
                o.references.as_ref().map(|r| s(&r.1)).into(),
                now_us().into(),
            ],
        )
        .await?;
    let Some(obs) = rows.first().map(|r| r.i(0)) else {
        return Ok(None);
    };
    queue::insert(
        tx,
        &NewJob {
            campaign_id: Some(c.id),
            observation_id: Some(obs),
            job_type: "register".into(),
            priority: 0,
            dedupe_key: Some(format!("register:observation:{obs}")),
            input: serde_json::json!({ "observation": obs }),
            config_hash: Some(c.profile_hash.clone()),
            max_attempts,
        },
    )
    .await?;
    Ok(Some(obs))
}

/// The observations of a campaign as `phyllo discs` lists them: captures in time order (equal
/// times in submission order), each disc of a capture in segmentation order, one INVALID row
/// for a pair without discs. Only captures whose pipeline has finished are listed.
pub async fn observations(db: &Db, campaign: &CampaignRow) -> Result<Vec<Observation>> {
    let wells = layout::parse_text(&campaign.layout_csv, Path::new("layout"))?;
    let rows = db
        .rows(
            "SELECT o.id, o.capture, o.time_h, o.plate, o.well, o.first_blob, o.second_blob, o.status \
             FROM observation o WHERE o.campaign_id = $1 AND o.status IN ('measured', 'invalid') \
             ORDER BY o.time_h, o.id",
            &[campaign.id.into()],
        )
        .await?;
    let discs = db
        .rows(
            "SELECT po.observation_id, p.plant_key, po.a2d_px, po.a2d_mm2, po.a3d_mm2, po.status \
             FROM plant_observation po JOIN plant p ON p.id = po.plant_id \
             JOIN observation o ON o.id = po.observation_id WHERE o.campaign_id = $1 \
             ORDER BY po.observation_id, po.disc_order",
            &[campaign.id.into()],
        )
        .await?;
    // The discs of each observation, in disc order (one pass; the query sorts them).
    let mut by_observation: std::collections::HashMap<i64, Vec<&crate::db::Row>> =
        std::collections::HashMap::new();
    for d in &discs {
        by_observation.entry(d.i(0)).or_default().push(d);
    }
    let mut out = Vec::new();
    for r in &rows {
        let id = r.i(0);
        let treatment = wells
            .get(&(r.s(3), r.s(4)))
            .map(|w| w.treatment.clone())
            .unwrap_or_default();
        let base = Observation {
            capture: r.s(1),
            time_h: r.f(2),
            plate: r.s(3),
            well: r.s(4),
            plant_id: String::new(),
            treatment,
            a2d_px: 0,
            a2d_mm2: None,
            a3d_mm2: None,
            status: String::new(),
            input_sha256: (r.s(5), r.s(6)),
        };
        let mine = by_observation.remove(&id).unwrap_or_default();
        if mine.is_empty() {
            out.push(Observation {
                status: "INVALID: no disc found in the first image".into(),
                ..base
            });
            continue;
        }
        for d in mine {
            out.push(Observation {
                plant_id: d.s(1),
                a2d_px: d.i(2) as usize,
                a2d_mm2: d.of(3),
                a3d_mm2: d.of(4),
                status: d.s(5),
                ..base.clone()
            });
        }
    }
    Ok(out)
}

/// The campaign's observations, growth and statistics, computed as `phyllo discs` computes
/// them.
pub fn report(p: &Platform, name: &str) -> Result<CampaignReport> {
    p.block_on(async {
        let c = find(p.db(), name).await?;
        let obs = observations(p.db(), &c).await?;
        let growth = growth_rates(&obs, c.profile.running_mean_h());
        let stats = statistics(&obs);
        Ok(CampaignReport {
            campaign: Campaign {
                observations: obs,
                growth,
                statistics: stats,
            },
            config: c.profile,
            windows: Vec::new(),
        })
    })
}

/// Writes the files `phyllo discs` writes (observations, growth, statistics, plots) into
/// `dir`; returns them.
pub fn export(p: &Platform, name: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    let r = report(p, name)?;
    Ok(r.write(&dir.to_path_buf())?)
}

/// The JSON of a stored configuration of a campaign (`profile`, `rules`).
pub async fn config_json(db: &Db, campaign: i64, role: &str) -> Result<Value> {
    let rows = db
        .rows(
            "SELECT f.body FROM campaign_config cc JOIN config f ON f.id = cc.config_id \
             WHERE cc.campaign_id = $1 AND cc.role = $2",
            &[campaign.into(), role.into()],
        )
        .await?;
    let text = rows.first().map(|r| r.s(0)).ok_or_else(|| {
        ScreenError::invalid(
            format!("campaign {campaign}"),
            format!("has no {role} configuration"),
        )
    })?;
    serde_json::from_str(&text).map_err(|e| ScreenError::Json {
        what: format!("{role} configuration"),
        source: e,
    })
}
