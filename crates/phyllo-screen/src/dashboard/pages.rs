//! The HTML pages: askama templates (`templates/`, compiled into the binary) filled from
//! [`super::data`], and the forms of the operator's actions.

use std::sync::Arc;

use askama::Template;
use axum::body::Bytes;
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Extension, Router};

use super::api::{self, CampaignForm};
use super::auth::{Role, urlencode};
use super::params::{self, form_pairs};
use super::{AppState, DashError, data};

pub(super) type St = State<Arc<AppState>>;

/// What every page's frame needs.
pub struct Common {
    /// The page title.
    pub title: String,
    /// Which navigation entry is current.
    pub nav: &'static str,
    /// Whether the operator's buttons are shown.
    pub operator: bool,
    /// The CSRF token for the forms.
    pub csrf: String,
}

pub(super) fn common(
    s: &AppState,
    role: Role,
    title: impl Into<String>,
    nav: &'static str,
) -> Common {
    Common {
        title: title.into(),
        nav,
        operator: role == Role::Operator,
        csrf: s.auth.csrf().to_string(),
    }
}

/// An error as a page.
pub struct PageError(pub(super) DashError);

impl From<DashError> for PageError {
    fn from(e: DashError) -> Self {
        Self(e)
    }
}

impl From<crate::ScreenError> for PageError {
    fn from(e: crate::ScreenError) -> Self {
        Self(e.into())
    }
}

#[derive(Template)]
#[template(path = "error.html")]
struct ErrorT {
    page: Common,
    status: u16,
    message: String,
    database: bool,
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let status = self.0.status();
        let t = ErrorT {
            page: Common {
                title: format!(
                    "{} {}",
                    status.as_u16(),
                    status.canonical_reason().unwrap_or("")
                ),
                nav: "",
                operator: false,
                csrf: String::new(),
            },
            status: status.as_u16(),
            message: self.0.message(),
            database: matches!(self.0, DashError::Database(_)),
        };
        (status, render(&t)).into_response()
    }
}

pub(super) fn render(t: &impl Template) -> Response {
    match t.render() {
        Ok(html) => Html(html).into_response(),
        Err(e) => (
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("the page could not be rendered: {e}"),
        )
            .into_response(),
    }
}

pub(super) type PageResult = std::result::Result<Response, PageError>;

/// The routes.
pub fn routes() -> Router<Arc<AppState>> {
    Router::new()
        .route("/", get(campaigns_page))
        .route("/campaigns", post(create_campaign))
        .route("/campaigns/{name}", get(super::plate::campaign_page))
        .route("/campaigns/{name}/plants/{plant}", get(plant_page))
        .route("/jobs", get(jobs_page))
        .route("/jobs/{id}/{action}", post(job_action))
        .route("/nodes", get(nodes_page))
        .route("/runtime", get(runtime_page))
        .route("/acquisition", get(acquisition_page))
        .route("/acquisition/{key}/{action}", post(pause_resume))
        .route("/login", get(login_page).post(login))
        .route("/static/{file}", get(static_file))
        .fallback(|| async { PageError(DashError::NotFound("no such page".into())) })
}

/// `µs since the epoch` as `YYYY-MM-DD HH:MM:SS` UTC.
pub fn utc(us: i64) -> String {
    let s = us.div_euclid(1_000_000);
    let (days, rem) = (s.div_euclid(86_400), s.rem_euclid(86_400));
    let (y, m, d) = phyllo::light_model::time::civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

pub(super) fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

struct CampaignRowV {
    name: String,
    href: String,
    state: String,
    observations: i64,
    finished: i64,
    progress_percent: String,
    captures: i64,
    cycle_time: String,
    last_time: String,
    created: String,
}

#[derive(Template)]
#[template(path = "campaigns.html")]
struct CampaignsT {
    page: Common,
    rows: Vec<CampaignRowV>,
    form: CampaignFormV,
}

#[derive(Default)]
struct CampaignFormV {
    name: String,
    layout_csv: String,
    profile_toml: String,
    rules_toml: String,
    field: String,
    error: String,
}

async fn campaigns_view(
    s: &AppState,
    role: Role,
    form: CampaignFormV,
) -> Result<CampaignsT, PageError> {
    let rows = data::campaigns(&s.db)
        .await?
        .into_iter()
        .map(|c| CampaignRowV {
            href: format!("/campaigns/{}", urlencode(&c.name)),
            name: c.name,
            state: c.state,
            observations: c.observations,
            finished: c.finished,
            progress_percent: format!("{:.0}", 100.0 * c.progress),
            captures: c.captures,
            cycle_time: opt(c.cycle_time_h, 2),
            last_time: opt(c.last_time_h, 2),
            created: utc(c.created_us),
        })
        .collect();
    Ok(CampaignsT {
        page: common(s, role, "Campaigns", "campaigns"),
        rows,
        form,
    })
}

async fn campaigns_page(State(s): St, Extension(role): Extension<Role>) -> PageResult {
    Ok(render(
        &campaigns_view(&s, role, CampaignFormV::default()).await?,
    ))
}

async fn create_campaign(
    State(s): St,
    Extension(role): Extension<Role>,
    body: Bytes,
) -> PageResult {
    let f = form_pairs(&String::from_utf8_lossy(&body));
    let get = |k: &str| f.get(k).cloned().unwrap_or_default();
    let form = CampaignForm {
        name: get("name"),
        layout_csv: get("layout_csv"),
        profile_toml: Some(get("profile_toml")),
        rules_toml: Some(get("rules_toml")),
    };
    match api::create_from_form(&s.db, &form).await {
        Ok(_) => Ok(
            Redirect::to(&format!("/campaigns/{}", urlencode(form.name.trim()))).into_response(),
        ),
        Err(("", msg)) => Err(PageError(DashError::Database(msg))),
        Err((field, msg)) => {
            let v = CampaignFormV {
                name: form.name,
                layout_csv: form.layout_csv,
                profile_toml: get("profile_toml"),
                rules_toml: get("rules_toml"),
                field: field.to_string(),
                error: msg,
            };
            let t = campaigns_view(&s, role, v).await?;
            Ok((StatusCode::BAD_REQUEST, render(&t)).into_response())
        }
    }
}

struct JobV {
    id: i64,
    job_type: String,
    state: String,
    attempt: i64,
    config: String,
    input: String,
    error: String,
    started: String,
    finished: String,
    can_retry: bool,
    can_cancel: bool,
}

fn job_view(j: &data::JobBrief) -> JobV {
    JobV {
        id: j.id,
        job_type: j.job_type.clone(),
        state: j.state.clone(),
        attempt: j.attempt,
        config: j.config_sha256.clone().unwrap_or_default(),
        input: j.input.to_string(),
        error: j.error.clone().unwrap_or_default(),
        started: j.started_us.map_or(String::new(), utc),
        finished: j.finished_us.map_or(String::new(), utc),
        can_retry: matches!(j.state.as_str(), "error" | "dead" | "cancelled"),
        can_cancel: matches!(j.state.as_str(), "new" | "running" | "error"),
    }
}

struct CaptureV {
    capture: String,
    time: String,
    observation_status: String,
    status: String,
    valid: bool,
    a2d: String,
    a3d: String,
    z: String,
    crop: String,
    mask: String,
    first: String,
    second: String,
    jobs: Vec<JobV>,
}

#[derive(Template)]
#[template(path = "plant.html")]
struct PlantT {
    page: Common,
    campaign: String,
    campaign_url: String,
    plant_id: String,
    plate: String,
    well: String,
    treatment: String,
    genotype: String,
    captures: Vec<CaptureV>,
    chart_json: String,
}

/// JSON that can sit inside a `<script>` element.
fn script_json(v: &serde_json::Value) -> String {
    v.to_string()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

async fn plant_page(
    State(s): St,
    Extension(role): Extension<Role>,
    Path((name, plant)): Path<(String, String)>,
) -> PageResult {
    let d = data::plant(&s.db, &name, &plant).await?;
    let chart = serde_json::json!({
        "t": d.captures.iter().map(|c| c.time_h).collect::<Vec<_>>(),
        "a2d": d.captures.iter().map(|c| c.a2d_mm2).collect::<Vec<_>>(),
        "a3d": d.captures.iter().map(|c| c.a3d_mm2).collect::<Vec<_>>(),
        "rgr_t": d.rgr.iter().map(|g| g.time_h).collect::<Vec<_>>(),
        "rgr_a2d": d.rgr.iter().map(|g| Some(g.rgr_a2d_percent_per_h).filter(|v| v.is_finite())).collect::<Vec<_>>(),
        "rgr_a3d": d.rgr.iter().map(|g| Some(g.rgr_a3d_percent_per_h).filter(|v| v.is_finite())).collect::<Vec<_>>(),
        "nights": d.nights_h,
    });
    let captures = d
        .captures
        .iter()
        .map(|c| CaptureV {
            capture: c.capture.clone(),
            time: format!("{:.2}", c.time_h),
            observation_status: c.observation_status.clone(),
            status: c.status.clone(),
            valid: c.status == "VALID",
            a2d: opt(c.a2d_mm2, 2),
            a3d: opt(c.a3d_mm2, 2),
            z: opt(c.mean_z_mm, 1),
            crop: c.crop_sha256.clone(),
            mask: c.mask_sha256.clone(),
            first: c.input_sha256.0.clone().unwrap_or_default(),
            second: c.input_sha256.1.clone().unwrap_or_default(),
            jobs: c.jobs.iter().map(job_view).collect(),
        })
        .collect();
    let t = PlantT {
        page: common(&s, role, format!("Plant {}", d.plant_id), "campaigns"),
        campaign_url: urlencode(&d.campaign),
        campaign: d.campaign,
        plant_id: d.plant_id,
        plate: d.plate,
        well: d.well,
        treatment: d.treatment,
        genotype: d.genotype,
        captures,
        chart_json: script_json(&chart),
    };
    Ok(render(&t))
}

struct FailedV {
    job: JobV,
    campaign: String,
    failures: i64,
    log: Vec<(String, String, String)>,
}

#[derive(Template)]
#[template(path = "jobs.html")]
struct JobsT {
    page: Common,
    states: Vec<&'static str>,
    table: Vec<(String, Vec<i64>)>,
    backlog: Vec<(String, i64)>,
    shown: String,
    jobs: Vec<FailedV>,
}

async fn jobs_page(
    State(s): St,
    Extension(role): Extension<Role>,
    RawQuery(q): RawQuery,
) -> PageResult {
    let (states, limit) = params::jobs_query(q.as_deref())?;
    let d = data::jobs(&s.db, &states, limit).await?;
    let all = crate::queue::state::ALL;
    let mut table: Vec<(String, Vec<i64>)> = Vec::new();
    for c in &d.counts {
        let k = match table.iter().position(|r| r.0 == c.job_type) {
            Some(k) => k,
            None => {
                table.push((c.job_type.clone(), vec![0; all.len()]));
                table.len() - 1
            }
        };
        if let Some(i) = all.iter().position(|s| *s == c.state) {
            table[k].1[i] = c.count;
        }
    }
    let t = JobsT {
        page: common(&s, role, "Jobs", "jobs"),
        states: all.to_vec(),
        table,
        backlog: d.backlog.clone(),
        shown: d.states.join(", "),
        jobs: d
            .jobs
            .iter()
            .map(|f| FailedV {
                job: job_view(&f.job),
                campaign: f.campaign.clone().unwrap_or_default(),
                failures: f.failures,
                log: f
                    .log
                    .iter()
                    .map(|l| (utc(l.time_us), l.level.clone(), l.message.clone()))
                    .collect(),
            })
            .collect(),
    };
    Ok(render(&t))
}

/// Where to go back to after an action: the same-origin page it came from, else `fallback`.
fn back(headers: &HeaderMap, fallback: &str) -> String {
    let host = headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    headers
        .get(header::REFERER)
        .and_then(|v| v.to_str().ok())
        .and_then(|r| {
            r.strip_prefix("http://")
                .or_else(|| r.strip_prefix("https://"))
        })
        .and_then(|r| r.strip_prefix(host))
        .filter(|p| p.starts_with('/') && !p.starts_with("//"))
        .unwrap_or(fallback)
        .to_string()
}

async fn job_action(
    State(s): St,
    headers: HeaderMap,
    Path((id, action)): Path<(String, String)>,
) -> PageResult {
    let retry = match action.as_str() {
        "retry" => true,
        "cancel" => false,
        other => {
            return Err(PageError(DashError::NotFound(format!(
                "'{other}' is not a job action: retry or cancel"
            ))));
        }
    };
    let id: i64 = id
        .parse()
        .map_err(|_| DashError::BadRequest(format!("job id '{id}': must be a whole number")))?;
    api::job_action(&s.db, id, retry).await?;
    Ok(Redirect::to(&back(&headers, "/jobs")).into_response())
}

#[derive(Template)]
#[template(path = "nodes.html")]
struct NodesT {
    page: Common,
    nodes: Vec<(String, String, String, i64, String)>,
}

async fn nodes_page(State(s): St, Extension(role): Extension<Role>) -> PageResult {
    let nodes = crate::status::nodes(&s.db).await?;
    let t = NodesT {
        page: common(&s, role, "Nodes", "nodes"),
        nodes: nodes
            .iter()
            .map(|n| {
                (
                    n.name.clone(),
                    n.state.clone(),
                    format!("{:.1}", n.heartbeat_age_s),
                    n.jobs_done,
                    n.current_job.map_or(String::new(), |j| j.to_string()),
                )
            })
            .collect(),
    };
    Ok(render(&t))
}

#[derive(Template)]
#[template(path = "runtime.html")]
struct RuntimeT {
    page: Common,
    runtime: Vec<(String, usize, String, String)>,
    hours: String,
    warnings: Vec<(String, String)>,
    load: String,
    free: String,
    chart_json: String,
}

async fn runtime_page(
    State(s): St,
    Extension(role): Extension<Role>,
    RawQuery(q): RawQuery,
) -> PageResult {
    let hours = params::hours_query(q.as_deref())?;
    let free = api::free_bytes(&s).await;
    let d = data::runtime(&s.db, hours, free).await?;
    let t = RuntimeT {
        page: common(&s, role, "Runtime", "runtime"),
        runtime: d
            .runtime
            .iter()
            .map(|r| {
                (
                    r.job_type.clone(),
                    r.count,
                    format!("{:.3}", r.mean_s),
                    format!("{:.3}", r.p95_s),
                )
            })
            .collect(),
        hours: format!("{}", d.hours),
        warnings: d
            .warnings
            .iter()
            .map(|l| (utc(l.time_us), l.message.clone()))
            .collect(),
        load: d.load_average.map_or("unknown".into(), |l| {
            format!("{:.2} · {:.2} · {:.2}", l[0], l[1], l[2])
        }),
        free: d.free_bytes.map_or("unknown".into(), |b| {
            format!("{:.1} GiB", b as f64 / 1024f64.powi(3))
        }),
        chart_json: script_json(&serde_json::json!({
            "t": d.throughput.iter().map(|p| p.0 / 1_000_000).collect::<Vec<_>>(),
            "n": d.throughput.iter().map(|p| p.1).collect::<Vec<_>>(),
        })),
    };
    Ok(render(&t))
}

#[derive(Template)]
#[template(path = "acquisition.html")]
struct AcquisitionT {
    page: Common,
    acquisition: String,
    processing: String,
    campaigns: Vec<data::CampaignAcquisition>,
}

async fn acquisition_page(State(s): St, Extension(role): Extension<Role>) -> PageResult {
    let d = data::acquisition(&s.db).await?;
    let t = AcquisitionT {
        page: common(&s, role, "Acquisition", "acquisition"),
        acquisition: d.acquisition,
        processing: d.processing,
        campaigns: d.campaigns,
    };
    Ok(render(&t))
}

async fn pause_resume(
    State(s): St,
    headers: HeaderMap,
    Path((key, action)): Path<(String, String)>,
) -> PageResult {
    api::set_paused(&s.db, &key, &action).await?;
    Ok(Redirect::to(&back(&headers, "/acquisition")).into_response())
}

#[derive(Template)]
#[template(path = "login.html")]
struct LoginT {
    page: Common,
    next: String,
    error: String,
}

fn safe_next(next: Option<&String>) -> String {
    next.filter(|n| n.starts_with('/') && !n.starts_with("//") && !n.contains('\\'))
        .cloned()
        .unwrap_or_else(|| "/".into())
}

async fn login_page(State(s): St, RawQuery(q): RawQuery) -> Response {
    let pairs = form_pairs(q.as_deref().unwrap_or(""));
    render(&LoginT {
        page: common(&s, Role::Viewer, "Sign in", ""),
        next: safe_next(pairs.get("next")),
        error: String::new(),
    })
}

async fn login(State(s): St, body: Bytes) -> Response {
    let f = form_pairs(&String::from_utf8_lossy(&body));
    let token = f
        .get("token")
        .map(|t| t.trim().to_string())
        .unwrap_or_default();
    let next = safe_next(f.get("next"));
    if s.auth.has_tokens() && s.auth.role_of(Some(&token)).is_none() {
        let t = LoginT {
            page: common(&s, Role::Viewer, "Sign in", ""),
            next,
            error: "that token is not valid here".into(),
        };
        return (StatusCode::UNAUTHORIZED, render(&t)).into_response();
    }
    (
        StatusCode::SEE_OTHER,
        [
            (
                header::SET_COOKIE,
                format!("phyllo_token={token}; HttpOnly; SameSite=Strict; Path=/"),
            ),
            (header::LOCATION, next),
        ],
    )
        .into_response()
}

const UPLOT_JS: &str = include_str!("../../static/vendor/uplot/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../../static/vendor/uplot/uPlot.min.css");
const DASHBOARD_JS: &str = include_str!("../../static/dashboard.js");
const DASHBOARD_CSS: &str = include_str!("../../static/dashboard.css");

async fn static_file(Path(file): Path<String>) -> Response {
    let (body, kind) = match file.as_str() {
        "uPlot.iife.min.js" => (UPLOT_JS, "text/javascript; charset=utf-8"),
        "uPlot.min.css" => (UPLOT_CSS, "text/css; charset=utf-8"),
        "dashboard.js" => (DASHBOARD_JS, "text/javascript; charset=utf-8"),
        "dashboard.css" => (DASHBOARD_CSS, "text/css; charset=utf-8"),
        _ => {
            return PageError(DashError::NotFound(format!("no static file '{file}'")))
                .into_response();
        }
    };
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "max-age=300"),
        ],
        body,
    )
        .into_response()
}
