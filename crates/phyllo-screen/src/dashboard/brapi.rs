//! BrAPI v2 (the Breeding API, brapi.org): the Core and Phenotyping subset that breeding and
//! phenotyping databases (Breedbase, BMS, …) use to exchange observations, served under
//! `/brapi/v2` for the platform's data.
//!
//! | BrAPI | phyllo |
//! |---|---|
//! | study (`/studies`) | a campaign (`studyDbId` = its name) |
//! | observation unit (`/observationunits`) | a plant (a leaf disc tracked across captures; `observationUnitDbId` = its database id), at level `plant` below `well` and `plate` |
//! | observation variable (`/variables`) | A2D and A3D (mm²), their RGR (%/h), leaf zenith and azimuth (°) |
//! | observation (`/observations`) | one value of one variable for one plant at one time |
//!
//! Times: `observationTimeStamp` is the campaign's creation plus the capture's `time_h` (the
//! platform stores times relative to the campaign; `additionalInfo.time_h` gives them as
//! stored). RGR values are the `phyllo discs` growth table's, at the midpoint of two captures.
//! Leaf zenith and azimuth are defined for `phyllo leaf-angles` results; the screening
//! platform stores none, so they have no observations here.
//!
//! Responses follow the BrAPI envelope (`metadata` with `pagination`, `status` and
//! `datafiles`; `result`, with `result.data` for lists); pages count from 0, `pageSize`
//! defaults to 1000 (at most 10 000). Errors are JSON strings, as the specification's 400, 401
//! and 404 responses define them. Filters on concepts phyllo has no data for (locations,
//! seasons, programs, trials, germplasm ids, external references) match nothing. The test
//! validates every response against the specification's OpenAPI document.

use std::collections::HashMap;
use std::sync::Arc;

use axum::Router;
use axum::extract::{Path, RawQuery, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use phyllo::formats::layout;
use phyllo::light_model::time::ZonedTime;
use serde_json::{Map, Value, json};

use super::params::form_pairs;
use super::{AppState, DashError};
use crate::campaign::{self, CampaignRow};

type St = State<Arc<AppState>>;

/// The BrAPI version served.
const VERSION: &str = "2.1";
/// The default and the largest page size.
const PAGE_SIZE: (usize, usize) = (1000, 10_000);

/// An error in the BrAPI form: the status and a JSON string.
struct BrapiError(StatusCode, String);

impl From<DashError> for BrapiError {
    fn from(e: DashError) -> Self {
        Self(e.status(), e.message())
    }
}

impl From<crate::ScreenError> for BrapiError {
    fn from(e: crate::ScreenError) -> Self {
        DashError::from(e).into()
    }
}

impl IntoResponse for BrapiError {
    fn into_response(self) -> Response {
        let body = Value::String(format!("ERROR - {}", self.1)).to_string();
        (self.0, [(header::CONTENT_TYPE, "application/json")], body).into_response()
    }
}

type Res = std::result::Result<Response, BrapiError>;

/// The routes (nested under `/brapi/v2`).
pub fn routes() -> Router<Arc<AppState>> {
    Router::new()
        .route("/serverinfo", get(serverinfo))
        .route("/studies", get(studies))
        .route("/studies/{id}", get(study))
        .route("/observationunits", get(units))
        .route("/observationunits/{id}", get(unit))
        .route("/variables", get(variables))
        .route("/variables/{id}", get(variable))
        .route("/observations", get(observations))
        .route("/observations/{id}", get(observation))
}

fn ok(body: Value) -> Response {
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "application/json")],
        body.to_string(),
    )
        .into_response()
}

fn not_found(what: &str, id: &str) -> BrapiError {
    BrapiError(StatusCode::NOT_FOUND, format!("no {what} with DbId '{id}'"))
}

fn metadata(pagination: Value) -> Value {
    json!({ "datafiles": [], "status": [], "pagination": pagination })
}

fn single(item: Value) -> Response {
    ok(json!({
        "metadata": metadata(json!({ "currentPage": 0, "pageSize": 1, "totalCount": 1, "totalPages": 1 })),
        "result": item,
    }))
}

/// A list query: its filters and its page.
struct Query {
    filters: HashMap<String, String>,
    page: usize,
    page_size: usize,
}

/// Filters on concepts phyllo has no data for: any value matches nothing.
const ABSENT: &[&str] = &[
    "locationDbId",
    "seasonDbId",
    "programDbId",
    "trialDbId",
    "germplasmDbId",
    "commonCropName",
    "externalReferenceID",
    "externalReferenceId",
    "externalReferenceSource",
    "observationUnitLevelRelationshipDbId",
    "studyPUI",
    "studyCode",
    "observationVariablePUI",
    "ontologyDbId",
    "traitClass",
    "methodDbId",
    "scaleDbId",
    "traitDbId",
];

impl Query {
    fn parse(raw: Option<&str>) -> std::result::Result<Self, BrapiError> {
        let filters = form_pairs(raw.unwrap_or(""));
        let number = |key: &str, default: usize, min: usize, max: usize| match filters.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse::<usize>()
                .ok()
                .filter(|n| (min..=max).contains(n))
                .ok_or_else(|| {
                    BrapiError(
                        StatusCode::BAD_REQUEST,
                        format!("{key} '{v}': must be a whole number from {min} to {max}"),
                    )
                }),
        };
        let page = number("page", 0, 0, 1_000_000)?;
        let page_size = number("pageSize", PAGE_SIZE.0, 1, PAGE_SIZE.1)?;
        if let Some(v) = filters.get("active")
            && v != "true"
            && v != "false"
        {
            return Err(BrapiError(
                StatusCode::BAD_REQUEST,
                format!("active '{v}': must be true or false"),
            ));
        }
        Ok(Self {
            filters,
            page,
            page_size,
        })
    }

    /// Whether a filter on a concept phyllo has no data for is set.
    fn asks_for_absent(&self) -> bool {
        ABSENT.iter().any(|k| self.filters.contains_key(*k))
    }

    /// Whether `value` passes the filter `key` (unset: everything passes).
    fn matches(&self, key: &str, value: &str) -> bool {
        self.filters.get(key).is_none_or(|f| f == value)
    }

    /// The list response of `data` (all matching items), paged.
    fn respond(&self, data: Vec<Value>) -> Response {
        let total = data.len();
        let page: Vec<Value> = data
            .into_iter()
            .skip(self.page.saturating_mul(self.page_size))
            .take(self.page_size)
            .collect();
        self.respond_page(page, total)
    }

    /// The list response of one page of `total` matching items.
    fn respond_page(&self, page: Vec<Value>, total: usize) -> Response {
        let pages = total.div_ceil(self.page_size);
        ok(json!({
            "metadata": metadata(json!({
                "currentPage": self.page,
                "pageSize": self.page_size,
                "totalCount": total,
                "totalPages": pages,
            })),
            "result": { "data": page },
        }))
    }
}

/// An object of the pairs whose value is not null (BrAPI's fields are not nullable).
fn object(pairs: Vec<(&str, Value)>) -> Value {
    let mut m = Map::new();
    for (k, v) in pairs {
        if !v.is_null() {
            m.insert(k.to_string(), v);
        }
    }
    Value::Object(m)
}

fn rfc3339(unix_s: f64) -> String {
    ZonedTime {
        unix_s,
        offset_min: 0,
    }
    .to_rfc3339()
}

async fn serverinfo(RawQuery(q): RawQuery) -> Res {
    let q = form_pairs(q.as_deref().unwrap_or(""));
    if let Some(v) = q.get("dataType")
        && v != "application/json"
    {
        return Ok(single(json!({ "calls": [] })));
    }
    let calls: Vec<Value> = [
        "serverinfo",
        "studies",
        "studies/{studyDbId}",
        "observationunits",
        "observationunits/{observationUnitDbId}",
        "variables",
        "variables/{observationVariableDbId}",
        "observations",
        "observations/{observationDbId}",
    ]
    .iter()
    .map(|s| {
        json!({
            "service": s,
            "methods": ["GET"],
            "versions": [VERSION],
            "contentTypes": ["application/json"],
            "dataTypes": ["application/json"],
        })
    })
    .collect();
    Ok(single(json!({
        "calls": calls,
        "serverName": "phyllo screening platform",
        "serverDescription": "Leaf-disc areas (A2D, A3D) and growth rates of a phyllo screening \
                              platform (Biskup 2009, §5.4), as BrAPI v2 studies, observation units, \
                              variables and observations",
        "organizationName": "phyllo",
        "documentationURL": "https://brapi.org/specification",
    })))
}

/// A variable phyllo measures: id, name, trait, method, scale (unit), decimals.
struct Variable {
    id: &'static str,
    trait_name: &'static str,
    trait_description: &'static str,
    method: &'static str,
    method_description: &'static str,
    unit: &'static str,
    decimals: u32,
}

const VARIABLES: &[Variable] = &[
    Variable {
        id: "A2D_mm2",
        trait_name: "leaf disc projected area",
        trait_description: "Area of the leaf disc's outline in the first image, at the disc's \
                            distance",
        method: "phyllo discs segmentation",
        method_description: "Disc segmented in the first image of a stereo pair, its pixel \
                             area scaled to the disc's mean distance (Biskup 2009, §5.4)",
        unit: "mm2",
        decimals: 4,
    },
    Variable {
        id: "A3D_mm2",
        trait_name: "leaf disc surface area",
        trait_description: "3D area of the leaf disc's surface",
        method: "phyllo discs stereo surface",
        method_description: "The disc's surface reconstructed by stereo matching of the pair \
                             and its triangles summed (Biskup 2009, §5.4)",
        unit: "mm2",
        decimals: 4,
    },
    Variable {
        id: "RGR_A2D_percent_per_h",
        trait_name: "relative growth rate of the projected area",
        trait_description: "Relative growth rate of A2D between two captures, at their midpoint",
        method: "phyllo discs growth, A2D",
        method_description: "100 · ln(A2D(t2)/A2D(t1)) / (t2 − t1) (Biskup 2009, §5.4)",
        unit: "%/h",
        decimals: 4,
    },
    Variable {
        id: "RGR_A3D_percent_per_h",
        trait_name: "relative growth rate of the surface area",
        trait_description: "Relative growth rate of A3D between two captures, at their \
                            midpoint, with the profile's running mean",
        method: "phyllo discs growth, A3D",
        method_description: "100 · ln(A3D(t2)/A3D(t1)) / (t2 − t1), running mean over the \
                             profile's window (Biskup 2009, §5.4)",
        unit: "%/h",
        decimals: 4,
    },
    Variable {
        id: "leaf_zenith_deg",
        trait_name: "leaf inclination",
        trait_description: "Zenith angle of the leaf normal (0° horizontal leaf)",
        method: "phyllo leaf-angles plane fit",
        method_description: "Plane fitted by RANSAC and PCA to the stereo points of a leaf \
                             patch; angle of its normal from the vertical (Biskup 2009, §5.1)",
        unit: "degree",
        decimals: 2,
    },
    Variable {
        id: "leaf_azimuth_deg",
        trait_name: "leaf azimuth",
        trait_description: "Compass bearing of the leaf normal's horizontal part",
        method: "phyllo leaf-angles plane fit",
        method_description: "Bearing of the fitted plane's normal, clockwise from north \
                             (Biskup 2009, §5.1)",
        unit: "degree",
        decimals: 2,
    },
];

fn variable_json(v: &Variable) -> Value {
    json!({
        "observationVariableDbId": v.id,
        "observationVariableName": v.id,
        "trait": {
            "traitDbId": v.id,
            "traitName": v.trait_name,
            "traitDescription": v.trait_description,
        },
        "method": {
            "methodDbId": v.id,
            "methodName": v.method,
            "description": v.method_description,
            "bibliographicalReference": "Biskup B. (2009) 3D Stereo Imaging of Plant Structure, dissertation",
        },
        "scale": {
            "scaleDbId": v.unit,
            "scaleName": v.unit,
            "units": v.unit,
            "dataType": "Numerical",
            "decimalPlaces": v.decimals,
        },
        "status": "recommended",
    })
}

async fn variables(RawQuery(q): RawQuery) -> Res {
    let q = Query::parse(q.as_deref())?;
    let data = if q.asks_for_absent() {
        Vec::new()
    } else {
        VARIABLES
            .iter()
            .filter(|v| {
                q.matches("observationVariableDbId", v.id)
                    && q.matches("observationVariableName", v.id)
                    && q.matches("traitName", v.trait_name)
                    && q.matches("methodName", v.method)
                    && q.matches("scaleName", v.unit)
            })
            .map(variable_json)
            .collect()
    };
    Ok(q.respond(data))
}

async fn variable(Path(id): Path<String>) -> Res {
    VARIABLES
        .iter()
        .find(|v| v.id == id)
        .map(|v| single(variable_json(v)))
        .ok_or_else(|| not_found("observation variable", &id))
}

/// Every campaign, oldest first.
async fn all_campaigns(s: &AppState) -> std::result::Result<Vec<(CampaignRow, i64)>, BrapiError> {
    let rows =
        s.db.rows("SELECT id, created_us FROM campaign ORDER BY id", &[])
            .await?;
    let mut out = Vec::with_capacity(rows.len());
    for r in &rows {
        out.push((campaign::by_id(&s.db, r.i(0)).await?, r.i(1)));
    }
    Ok(out)
}

fn study_json(c: &CampaignRow, created_us: i64) -> Value {
    let ids: Vec<&str> = VARIABLES.iter().take(4).map(|v| v.id).collect();
    json!({
        "studyDbId": c.name,
        "studyName": c.name,
        "studyType": "Phenotyping",
        "studyDescription": "A phyllo leaf-disc screening campaign: discs in multi-well plates \
                             imaged by a stereo camera, their areas and growth rates (Biskup \
                             2009, §5.4)",
        "active": c.state != "done",
        "startDate": rfc3339(created_us as f64 / 1e6),
        "observationVariableDbIds": ids,
        "observationUnitsDescription": "A plant is a leaf disc in a well, tracked across \
                                        captures",
        "observationLevels": [
            { "levelName": "plate", "levelOrder": 0 },
            { "levelName": "well", "levelOrder": 1 },
            { "levelName": "plant", "levelOrder": 2 },
        ],
        "additionalInfo": { "state": c.state, "profile_sha256": c.profile_hash },
    })
}

async fn studies(State(s): St, RawQuery(q): RawQuery) -> Res {
    let q = Query::parse(q.as_deref())?;
    let mut data = Vec::new();
    if !q.asks_for_absent() {
        for (c, created) in all_campaigns(&s).await? {
            let active = (c.state != "done").to_string();
            let has_var = q
                .filters
                .get("observationVariableDbId")
                .is_none_or(|v| VARIABLES.iter().take(4).any(|x| x.id == v));
            if q.matches("studyDbId", &c.name)
                && q.matches("studyName", &c.name)
                && q.matches("studyType", "Phenotyping")
                && q.matches("active", &active)
                && has_var
            {
                data.push(study_json(&c, created));
            }
        }
    }
    Ok(q.respond(data))
}

async fn study(State(s): St, Path(id): Path<String>) -> Res {
    let rows =
        s.db.rows(
            "SELECT id, created_us FROM campaign WHERE name = $1",
            &[id.as_str().into()],
        )
        .await?;
    let Some(r) = rows.first() else {
        return Err(not_found("study", &id));
    };
    let c = campaign::by_id(&s.db, r.i(0)).await?;
    Ok(single(study_json(&c, r.i(1))))
}

/// A plant of a campaign, as a BrAPI observation unit.
struct Unit {
    db_id: i64,
    key: String,
    plate: String,
    well: String,
}

async fn plants(s: &AppState, c: &CampaignRow) -> std::result::Result<Vec<Unit>, BrapiError> {
    Ok(s.db
        .rows(
            "SELECT id, plant_key, plate, well FROM plant WHERE campaign_id = $1 ORDER BY id",
            &[c.id.into()],
        )
        .await?
        .iter()
        .map(|r| Unit {
            db_id: r.i(0),
            key: r.s(1),
            plate: r.s(2),
            well: r.s(3),
        })
        .collect())
}

/// A well name's row letters and column digits (`B12` → `B`, `12`).
fn well_row_col(well: &str) -> (String, String) {
    let split = well
        .find(|ch: char| ch.is_ascii_digit())
        .unwrap_or(well.len());
    (well[..split].to_string(), well[split..].to_string())
}

fn unit_json(c: &CampaignRow, wells: &layout::Layout, u: &Unit) -> Value {
    let w = wells.get(&(u.plate.clone(), u.well.clone()));
    let (row, col) = well_row_col(&u.well);
    let treatments = w
        .filter(|w| !w.treatment.is_empty())
        .map(|w| json!([{ "factor": "treatment", "modality": w.treatment }]))
        .unwrap_or(Value::Null);
    let germplasm = w
        .filter(|w| !w.genotype.is_empty())
        .map(|w| Value::String(w.genotype.clone()))
        .unwrap_or(Value::Null);
    let mut position = json!({
        "observationLevel": { "levelName": "plant", "levelOrder": 2, "levelCode": u.key },
        "observationLevelRelationships": [
            { "levelName": "plate", "levelOrder": 0, "levelCode": u.plate },
            { "levelName": "well", "levelOrder": 1, "levelCode": format!("{}:{}", u.plate, u.well) },
        ],
    });
    if !row.is_empty() && !col.is_empty() {
        position["positionCoordinateX"] = json!(col);
        position["positionCoordinateXType"] = json!("GRID_COL");
        position["positionCoordinateY"] = json!(row);
        position["positionCoordinateYType"] = json!("GRID_ROW");
    }
    object(vec![
        ("observationUnitDbId", json!(u.db_id.to_string())),
        ("observationUnitName", json!(u.key)),
        ("studyDbId", json!(c.name)),
        ("studyName", json!(c.name)),
        ("germplasmName", germplasm),
        ("treatments", treatments),
        ("observationUnitPosition", position),
    ])
}

fn wells_of(c: &CampaignRow) -> layout::Layout {
    layout::parse_text(&c.layout_csv, std::path::Path::new("layout")).unwrap_or_default()
}

/// The campaigns a query's `studyDbId` selects.
async fn selected(
    s: &AppState,
    q: &Query,
) -> std::result::Result<Vec<(CampaignRow, i64)>, BrapiError> {
    Ok(all_campaigns(s)
        .await?
        .into_iter()
        .filter(|(c, _)| q.matches("studyDbId", &c.name) && q.matches("studyName", &c.name))
        .collect())
}

async fn units(State(s): St, RawQuery(q): RawQuery) -> Res {
    let q = Query::parse(q.as_deref())?;
    let mut data = Vec::new();
    if !q.asks_for_absent() {
        for (c, _) in selected(&s, &q).await? {
            let wells = wells_of(&c);
            for u in plants(&s, &c).await? {
                let level_ok = match q.filters.get("observationUnitLevelName") {
                    None => true,
                    Some(l) => l == "plant",
                };
                if q.matches("observationUnitDbId", &u.db_id.to_string())
                    && q.matches("observationUnitName", &u.key)
                    && q.matches("observationUnitLevelCode", &u.key)
                    && level_ok
                {
                    data.push(unit_json(&c, &wells, &u));
                }
            }
        }
    }
    Ok(q.respond(data))
}

/// The campaign and plant of a unit id.
async fn unit_by_id(
    s: &AppState,
    id: &str,
) -> std::result::Result<(CampaignRow, i64, Unit), BrapiError> {
    let Some(n) = id.parse::<i64>().ok().filter(|n| *n > 0) else {
        return Err(not_found("observation unit", id));
    };
    let rows =
        s.db.rows(
            "SELECT p.campaign_id, p.plant_key, p.plate, p.well, c.created_us FROM plant p \
             JOIN campaign c ON c.id = p.campaign_id WHERE p.id = $1",
            &[n.into()],
        )
        .await?;
    let Some(r) = rows.first() else {
        return Err(not_found("observation unit", id));
    };
    let c = campaign::by_id(&s.db, r.i(0)).await?;
    let unit = Unit {
        db_id: n,
        key: r.s(1),
        plate: r.s(2),
        well: r.s(3),
    };
    Ok((c, r.i(4), unit))
}

async fn unit(State(s): St, Path(id): Path<String>) -> Res {
    let (c, _, u) = unit_by_id(&s, &id).await?;
    Ok(single(unit_json(&c, &wells_of(&c), &u)))
}

/// One observation before it is written as JSON.
struct Obs {
    unit: String,
    key: String,
    var: &'static Variable,
    time_h: f64,
    value: f64,
    capture: Option<String>,
}

impl Obs {
    fn id(&self) -> String {
        let t_s = (self.time_h * 3600.0).round() as i64;
        format!("{}-{}-{t_s}", self.unit, self.var.id)
    }

    fn json(&self, c: &CampaignRow, created_us: i64) -> Value {
        let digits = self.var.decimals as usize;
        let time_h = self.time_h;
        let capture = self
            .capture
            .as_deref()
            .unwrap_or("midpoint of two captures");
        json!({
            "observationDbId": self.id(),
            "observationUnitDbId": self.unit,
            "observationUnitName": self.key,
            "observationVariableDbId": self.var.id,
            "observationVariableName": self.var.id,
            "studyDbId": c.name,
            "observationTimeStamp": rfc3339(created_us as f64 / 1e6 + time_h * 3600.0),
            "value": format!("{:.digits$}", self.value),
            "collector": "phyllo",
            "additionalInfo": { "time_h": format!("{time_h}"), "capture": capture },
        })
    }
}

fn var(id: &str) -> &'static Variable {
    VARIABLES
        .iter()
        .find(|v| v.id == id)
        .unwrap_or(&VARIABLES[0])
}

/// A campaign's observations and growth, with its plants' unit ids.
pub struct Measured {
    obs: Vec<phyllo::formats::observations::Observation>,
    growth: Vec<phyllo::formats::growth::Growth>,
    units: HashMap<String, i64>,
}

/// What a campaign's measurements were read at: its discs' count, largest id, the sum of their
/// areas (in units of 10⁻⁴ mm², as integers: a sum of floats depends on the order in which a
/// parallel scan adds them) and of their status lengths. A new, re-measured or re-judged disc
/// changes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Version(i64, i64, i64, i64);

/// The campaigns' measurements as last read, with the version they were read at: a client
/// paging through a large campaign's observations reads the campaign once, not once per page.
#[derive(Default)]
pub struct Cache(tokio::sync::Mutex<HashMap<i64, (Version, Arc<Measured>)>>);

/// Campaigns the cache holds at most.
const CACHED_CAMPAIGNS: usize = 4;

async fn version(s: &AppState, c: &CampaignRow) -> std::result::Result<Version, BrapiError> {
    let rows =
        s.db.rows(
            "SELECT COUNT(*), COALESCE(MAX(po.id), 0), \
             CAST(COALESCE(SUM(CAST(ROUND((COALESCE(po.a2d_mm2, 0.0) + COALESCE(po.a3d_mm2, 0.0)) \
             * 10000.0) AS BIGINT)), 0) AS BIGINT), \
             COALESCE(SUM(LENGTH(po.status)), 0) \
             FROM plant_observation po JOIN observation o ON o.id = po.observation_id \
             WHERE o.campaign_id = $1 AND o.status IN ('measured', 'invalid')",
            &[c.id.into()],
        )
        .await?;
    let r = &rows[0];
    Ok(Version(r.i(0), r.i(1), r.i(2), r.i(3)))
}

async fn measured(s: &AppState, c: &CampaignRow) -> std::result::Result<Arc<Measured>, BrapiError> {
    let now = version(s, c).await?;
    if let Some((v, m)) = s.brapi.0.lock().await.get(&c.id)
        && *v == now
    {
        return Ok(m.clone());
    }
    let units = plants(s, c)
        .await?
        .into_iter()
        .map(|u| (u.key, u.db_id))
        .collect();
    let obs = campaign::observations(&s.db, c).await?;
    let growth = phyllo::campaign::growth_rates(&obs, c.profile.running_mean_h());
    let m = Arc::new(Measured { obs, growth, units });
    let mut cache = s.brapi.0.lock().await;
    if cache.len() >= CACHED_CAMPAIGNS && !cache.contains_key(&c.id) {
        let evict = cache.keys().next().copied();
        if let Some(k) = evict {
            cache.remove(&k);
        }
    }
    cache.insert(c.id, (now, m.clone()));
    Ok(m)
}

impl Measured {
    /// Every observation (of one unit, or all): the areas of each valid disc in capture
    /// order, then the growth rates.
    fn list(&self, only: Option<&str>) -> Vec<Obs> {
        let make = |key: &str, id: &str, time_h: f64, value: f64, capture: Option<&str>| {
            let unit = self.units.get(key)?.to_string();
            if only.is_some_and(|o| o != unit) || !value.is_finite() {
                return None;
            }
            Some(Obs {
                unit,
                key: key.to_string(),
                var: var(id),
                time_h,
                value,
                capture: capture.map(str::to_string),
            })
        };
        let mut out = Vec::new();
        for o in self.obs.iter().filter(|o| o.is_valid()) {
            let cap = Some(o.capture.as_str());
            for (id, area) in [("A2D_mm2", o.a2d_mm2), ("A3D_mm2", o.a3d_mm2)] {
                out.extend(area.and_then(|a| make(&o.plant_id, id, o.time_h, a, cap)));
            }
        }
        for g in &self.growth {
            for (id, rgr) in [
                ("RGR_A2D_percent_per_h", g.rgr_a2d_percent_per_h),
                ("RGR_A3D_percent_per_h", g.rgr_a3d_percent_per_h),
            ] {
                out.extend(make(&g.plant_id, id, g.time_h, rgr, None));
            }
        }
        out
    }
}

async fn observations(State(s): St, RawQuery(q): RawQuery) -> Res {
    let q = Query::parse(q.as_deref())?;
    let mut total = 0;
    let mut page = Vec::new();
    let skip = q.page.saturating_mul(q.page_size);
    if !q.asks_for_absent() {
        for (c, created) in selected(&s, &q).await? {
            let m = measured(&s, &c).await?;
            let only = q.filters.get("observationUnitDbId").map(String::as_str);
            for o in m.list(only) {
                if q.matches("observationVariableDbId", o.var.id)
                    && q.matches("observationVariableName", o.var.id)
                    && q.filters
                        .get("observationDbId")
                        .is_none_or(|id| *id == o.id())
                {
                    if total >= skip && page.len() < q.page_size {
                        page.push(o.json(&c, created));
                    }
                    total += 1;
                }
            }
        }
    }
    Ok(q.respond_page(page, total))
}

async fn observation(State(s): St, Path(id): Path<String>) -> Res {
    let unit = id.split('-').next().unwrap_or_default();
    let (c, created, _) = unit_by_id(&s, unit).await.map_err(|e| {
        if e.0 == StatusCode::NOT_FOUND {
            not_found("observation", &id)
        } else {
            e
        }
    })?;
    let m = measured(&s, &c).await?;
    m.list(Some(unit))
        .into_iter()
        .find(|o| o.id() == id)
        .map(|o| single(o.json(&c, created)))
        .ok_or_else(|| not_found("observation", &id))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wells_split_into_row_and_column() {
        assert_eq!(well_row_col("B12"), ("B".into(), "12".into()));
        assert_eq!(well_row_col("AA3"), ("AA".into(), "3".into()));
        assert_eq!(well_row_col("x"), ("x".into(), String::new()));
    }

    #[test]
    fn list_queries_are_checked_and_paged() {
        assert!(Query::parse(Some("page=-1")).is_err());
        assert!(Query::parse(Some("pageSize=0")).is_err());
        assert!(Query::parse(Some("pageSize=10001")).is_err());
        assert!(Query::parse(Some("active=maybe")).is_err());
        let q = Query::parse(Some("page=1&pageSize=2&studyDbId=c")).unwrap_or_else(|_| {
            panic!("a valid query");
        });
        assert!(q.matches("studyDbId", "c") && !q.matches("studyDbId", "d"));
        assert!(q.matches("observationUnitDbId", "anything"));
        assert!(!q.asks_for_absent());
        let body = q.respond((0..5).map(|i| json!(i)).collect());
        assert_eq!(body.status(), StatusCode::OK);
        assert!(Query::parse(Some("seasonDbId=2009")).is_ok_and(|q| q.asks_for_absent()));
    }

    #[test]
    fn null_fields_are_left_out() {
        let v = object(vec![("a", json!(1)), ("b", Value::Null)]);
        assert_eq!(v, json!({ "a": 1 }));
    }
}
