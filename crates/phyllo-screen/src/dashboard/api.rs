//! The JSON API under `/api/`: what every page shows, the operator's actions, CSV downloads
//! of a campaign's observations and growth, images by content hash, the live counters as
//! server-sent events, and the OpenAPI document that describes it all (`openapi`).

use std::convert::Infallible;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use axum::extract::{Path, RawQuery, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use serde::Deserialize;

use super::auth::Role;
use super::params::{hours_query, job_id, jobs_query, sha256_param};
use super::{AppState, DashError, data, error_chain, openapi};
use crate::campaign::{CampaignField, CheckedCampaign};
use crate::db::Db;

type St = State<Arc<AppState>>;
type ApiResult = std::result::Result<Response, DashError>;

/// The routes (nested under `/api`).
pub fn routes() -> Router<Arc<AppState>> {
    Router::new()
        .route("/openapi.json", get(openapi_doc))
        .route("/session", get(session))
        .route("/campaigns", get(campaigns).post(create_campaign))
        .route("/campaigns/{name}", get(campaign))
        .route("/campaigns/{name}/observations.csv", get(observations_csv))
        .route("/campaigns/{name}/growth.csv", get(growth_csv))
        .route("/campaigns/{name}/plants/{plant}", get(plant))
        .route("/jobs", get(jobs))
        .route("/jobs/{id}/retry", post(retry))
        .route("/jobs/{id}/cancel", post(cancel))
        .route("/nodes", get(nodes))
        .route("/runtime", get(runtime))
        .route("/acquisition", get(acquisition))
        .route("/acquisition/{key}/{action}", post(pause_resume))
        .route("/configs/{sha256}", get(config))
        .route("/blobs/{sha256}", get(blob))
        .route("/events", get(events))
        .fallback(|| async {
            DashError::NotFound("no such API endpoint: see /api/openapi.json".into())
        })
}

fn json(value: &impl serde::Serialize) -> Response {
    Json(value).into_response()
}

async fn openapi_doc() -> Response {
    json(&openapi::document())
}

async fn session(State(s): St, Extension(role): Extension<Role>) -> Response {
    json(&serde_json::json!({
        "role": role,
        "csrf_token": s.auth.csrf(),
        "tokens_required": s.auth.has_tokens(),
    }))
}

async fn campaigns(State(s): St) -> ApiResult {
    Ok(json(&data::campaigns(&s.db).await?))
}

/// A new campaign in the API's POST body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignForm {
    /// Its unique name.
    pub name: String,
    /// The plate layout (CSV text).
    pub layout_csv: String,
    /// The leaf-disc profile (TOML text); empty or absent for the defaults.
    #[serde(default)]
    pub profile_toml: Option<String>,
    /// The rules (TOML text); empty or absent for the disc workflow.
    #[serde(default)]
    pub rules_toml: Option<String>,
}

/// Checks and stores a new campaign; on error the field (`name`, `layout_csv`,
/// `profile_toml`, `rules_toml`) and the message.
pub async fn create_from_form(
    db: &Db,
    f: &CampaignForm,
) -> std::result::Result<i64, (&'static str, String)> {
    let blank = |t: &Option<String>| {
        t.as_deref()
            .filter(|t| !t.trim().is_empty())
            .map(str::to_string)
    };
    let (profile, rules) = (blank(&f.profile_toml), blank(&f.rules_toml));
    let checked = CheckedCampaign::from_text(
        f.name.trim(),
        &f.layout_csv,
        profile.as_deref(),
        rules.as_deref(),
        ["layout", "profile", "rules"],
    )
    .map_err(|e| match e {
        CampaignField::Name(e) => ("name", error_chain(&e)),
        CampaignField::Layout(e) => ("layout_csv", error_chain(&e)),
        CampaignField::Profile(e) => ("profile_toml", error_chain(&e)),
        CampaignField::Rules(e) => ("rules_toml", error_chain(&e)),
    })?;
    crate::campaign::insert_campaign(db, &checked)
        .await
        .map_err(|e| match e {
            crate::ScreenError::Invalid { what, reason } => ("name", format!("{what}: {reason}")),
            other => ("", DashError::from(other).message()),
        })
}

async fn create_campaign(
    State(s): St,
    body: Result<Json<CampaignForm>, axum::extract::rejection::JsonRejection>,
) -> Response {
    let Json(f) = match body {
        Ok(b) => b,
        Err(e) => {
            return (
                StatusCode::BAD_REQUEST,
                Json(serde_json::json!({
                    "error": format!("the body is not a campaign: {}", e.body_text()),
                    "field": "body",
                    "status": 400,
                })),
            )
                .into_response();
        }
    };
    match create_from_form(&s.db, &f).await {
        Ok(id) => (
            StatusCode::CREATED,
            Json(serde_json::json!({ "id": id, "name": f.name.trim() })),
        )
            .into_response(),
        Err(("", msg)) => DashError::Database(msg).into_response(),
        Err((field, msg)) => (
            StatusCode::BAD_REQUEST,
            Json(serde_json::json!({ "error": msg, "field": field, "status": 400 })),
        )
            .into_response(),
    }
}

async fn campaign(State(s): St, Path(name): Path<String>) -> ApiResult {
    Ok(json(&data::campaign_overview(&s.db, &name).await?))
}

fn csv_response(bytes: Vec<u8>, file: &str) -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{file}\""),
            ),
        ],
        bytes,
    )
        .into_response()
}

fn safe_file_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

async fn observations_csv(State(s): St, Path(name): Path<String>) -> ApiResult {
    let (obs, _) = data::campaign_tables(&s.db, &name).await?;
    let bytes = phyllo::formats::observations::to_csv(&obs)
        .map_err(|e| DashError::Database(e.to_string()))?;
    Ok(csv_response(
        bytes,
        &format!("{}-observations.csv", safe_file_name(&name)),
    ))
}

async fn growth_csv(State(s): St, Path(name): Path<String>) -> ApiResult {
    let (_, growth) = data::campaign_tables(&s.db, &name).await?;
    let bytes =
        phyllo::formats::growth::to_csv(&growth).map_err(|e| DashError::Database(e.to_string()))?;
    Ok(csv_response(
        bytes,
        &format!("{}-growth.csv", safe_file_name(&name)),
    ))
}

async fn plant(State(s): St, Path((name, plant)): Path<(String, String)>) -> ApiResult {
    Ok(json(&data::plant(&s.db, &name, &plant).await?))
}

async fn jobs(State(s): St, RawQuery(q): RawQuery) -> ApiResult {
    let (states, limit) = jobs_query(q.as_deref())?;
    Ok(json(&data::jobs(&s.db, &states, limit).await?))
}

/// Retries or cancels job `id`: (whether it changed, its state now).
pub async fn job_action(
    db: &Db,
    id: i64,
    retry: bool,
) -> std::result::Result<(bool, String), DashError> {
    let changed = if retry {
        crate::queue::retry(db, id).await?
    } else {
        crate::queue::cancel(db, id).await?
    };
    let state = db
        .rows("SELECT state FROM job WHERE id = $1", &[id.into()])
        .await?
        .first()
        .map(|r| r.s(0))
        .ok_or_else(|| DashError::NotFound(format!("no job {id}")))?;
    Ok((changed, state))
}

async fn act(s: &AppState, raw: &str, retry: bool) -> ApiResult {
    let id = job_id(raw)?;
    let (changed, state) = job_action(&s.db, id, retry).await?;
    Ok(json(
        &serde_json::json!({ "id": id, "changed": changed, "state": state }),
    ))
}

async fn retry(State(s): St, Path(id): Path<String>) -> ApiResult {
    act(&s, &id, true).await
}

async fn cancel(State(s): St, Path(id): Path<String>) -> ApiResult {
    act(&s, &id, false).await
}

async fn nodes(State(s): St) -> ApiResult {
    Ok(json(&crate::status::nodes(&s.db).await?))
}

async fn runtime(State(s): St, RawQuery(q): RawQuery) -> ApiResult {
    let hours = hours_query(q.as_deref())?;
    let free = free_bytes(&s).await;
    Ok(json(&data::runtime(&s.db, hours, free).await?))
}

/// Free space of the blob store (its call may touch the disk or the network).
pub async fn free_bytes(s: &Arc<AppState>) -> Option<u64> {
    let store = s.store.clone();
    tokio::task::spawn_blocking(move || store.free_bytes())
        .await
        .ok()
        .flatten()
}

async fn acquisition(State(s): St) -> ApiResult {
    Ok(json(&data::acquisition(&s.db).await?))
}

/// Pauses or resumes `key` (acquisition or processing).
pub async fn set_paused(
    db: &Db,
    key: &str,
    action: &str,
) -> std::result::Result<&'static str, DashError> {
    if key != "acquisition" && key != "processing" {
        return Err(DashError::BadRequest(format!(
            "'{key}' cannot be paused: say acquisition or processing"
        )));
    }
    let value = match action {
        "pause" => "paused",
        "resume" => "active",
        other => {
            return Err(DashError::BadRequest(format!(
                "'{other}' is not an action: say pause or resume"
            )));
        }
    };
    crate::platform::set_core(db, key, value).await?;
    Ok(value)
}

async fn pause_resume(State(s): St, Path((key, action)): Path<(String, String)>) -> ApiResult {
    let value = set_paused(&s.db, &key, &action).await?;
    Ok(json(&serde_json::json!({ "key": key, "state": value })))
}

async fn config(State(s): St, Path(hash): Path<String>) -> ApiResult {
    Ok(json(&data::config(&s.db, sha256_param(&hash)?).await?))
}

fn content_type(bytes: &[u8]) -> &'static str {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        "image/png"
    } else if bytes.starts_with(&[0xff, 0xd8, 0xff]) {
        "image/jpeg"
    } else if bytes.starts_with(b"II*\0") || bytes.starts_with(b"MM\0*") {
        "image/tiff"
    } else {
        "application/octet-stream"
    }
}

/// A blob by its hash, as stored (images: PNG, JPEG, TIFF).
pub async fn blob_response(s: &Arc<AppState>, raw: &str) -> ApiResult {
    let hash = sha256_param(raw)?.to_string();
    let store = s.store.clone();
    let h = hash.clone();
    let got = tokio::task::spawn_blocking(move || {
        if store.contains(&h) {
            Some(store.get(&h))
        } else {
            None
        }
    })
    .await
    .map_err(|e| DashError::Database(e.to_string()))?;
    match got {
        None => Err(DashError::NotFound(format!("no blob {hash}"))),
        Some(Err(e)) => Err(DashError::Database(format!(
            "blob {hash}: {}",
            e.to_string().replace(&s.data_root, "<data root>")
        ))),
        Some(Ok(bytes)) => Ok((
            [
                (header::CONTENT_TYPE, content_type(&bytes)),
                (header::CACHE_CONTROL, "public, max-age=31536000, immutable"),
            ],
            bytes,
        )
            .into_response()),
    }
}

async fn blob(State(s): St, Path(hash): Path<String>) -> ApiResult {
    blob_response(&s, &hash).await
}

async fn events(State(s): St) -> Sse<impl futures_util::Stream<Item = Result<Event, Infallible>>> {
    let stream = futures_util::stream::unfold((s, true), |(s, first)| async move {
        if !first {
            tokio::time::sleep(Duration::from_secs(2)).await;
        }
        if s.stopping.load(Ordering::Relaxed) {
            return None;
        }
        let ev = match live_cached(&s).await {
            Ok(l) => Event::default()
                .event("live")
                .json_data(&l)
                .unwrap_or_else(|e| Event::default().event("db-error").data(e.to_string())),
            Err(e) => Event::default().event("db-error").data(e.message()),
        };
        Some((Ok(ev), (s, false)))
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}

/// The live counters, read at most once per 1.5 s for all streams together.
async fn live_cached(s: &AppState) -> std::result::Result<data::Live, DashError> {
    let mut held = s.live.lock().await;
    if let Some((at, l)) = held.as_ref()
        && at.elapsed() < Duration::from_millis(1500)
    {
        return Ok(l.clone());
    }
    let l = data::live(&s.db).await?;
    *held = Some((std::time::Instant::now(), l.clone()));
    Ok(l)
}
