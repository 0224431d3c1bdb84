//! The monitoring dashboard (`phyllo screen serve`): the screening platform in a web browser, as
//! the dissertation's client program (Biskup 2009, Appendix S1) showed it on the operator's
//! screen. Server-rendered pages (askama templates compiled into the binary), a little plain
//! JavaScript for live counters (server-sent events) and charts (uPlot, vendored with its
//! licence under `static/vendor/uplot`), and a JSON API under `/api/` for everything the pages
//! show, described by the OpenAPI document at `/api/openapi.json`.
//!
//! Security: the server binds to 127.0.0.1 unless told otherwise, and binding any other
//! address is refused without an access token ([`auth`]). Operator actions (retry, cancel,
//! pause, resume, create) are POSTs that must come from the dashboard's own pages. Images are
//! served by content hash from the blob store only, and no page shows a file-system path
//! outside the data root. A database that cannot be reached gives a page (and a 503) that says
//! so; the server keeps running and recovers when the database returns.
//!
//! Modules: [`data`] (what each page shows, read from the database), [`auth`] (tokens, roles,
//! cross-site checks), `pages` and `plate` (the HTML), `api` (JSON, CSV, events, the OpenAPI document),
//! `brapi` (BrAPI v2 under `/brapi/v2`: studies, observation units, variables, observations).

mod api;
pub mod auth;
pub mod bench;
pub mod brapi;
pub mod data;
mod openapi;
mod pages;
pub mod params;
mod plate;

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use axum::Router;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};

use crate::blob::BlobStore;
use crate::db::Db;
use crate::error::{Result, ScreenError};
use crate::platform::Platform;

pub use auth::{Auth, Role};

/// How the dashboard is served.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// The address to listen on. Default 127.0.0.1:8080.
    pub bind: SocketAddr,
    /// The tokens and their roles.
    pub auth: Auth,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 8080)),
            auth: Auth::default(),
        }
    }
}

/// An error a handler answers with.
#[derive(Debug)]
pub enum DashError {
    /// 404: no such campaign, plant, job, blob.
    NotFound(String),
    /// 400: a bad parameter.
    BadRequest(String),
    /// 401: no or a wrong token.
    Unauthorized(String),
    /// 403: a viewer's operator action, a cross-site request.
    Forbidden(String),
    /// 503: the database cannot be reached (or failed).
    Database(String),
}

impl From<ScreenError> for DashError {
    fn from(e: ScreenError) -> Self {
        match e {
            ScreenError::Invalid { what, reason } => Self::BadRequest(format!("{what}: {reason}")),
            other => Self::Database(error_chain(&other)),
        }
    }
}

/// An error with its causes, `outer: inner: innermost` (a cause the outer message already
/// quotes is left out).
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let more = c.to_string();
        if !text.contains(&more) {
            text = format!("{text}: {more}");
        }
        cause = c.source();
    }
    text
}

impl DashError {
    /// The HTTP status.
    pub fn status(&self) -> StatusCode {
        match self {
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::BadRequest(_) => StatusCode::BAD_REQUEST,
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::Forbidden(_) => StatusCode::FORBIDDEN,
            Self::Database(_) => StatusCode::SERVICE_UNAVAILABLE,
        }
    }

    /// The message shown.
    pub fn message(&self) -> String {
        match self {
            Self::NotFound(m)
            | Self::BadRequest(m)
            | Self::Unauthorized(m)
            | Self::Forbidden(m) => m.clone(),
            Self::Database(m) => format!("the database cannot be reached or failed: {m}"),
        }
    }
}

/// The JSON form of an error (`{"error": …, "status": …}`), the API's answer.
impl IntoResponse for DashError {
    fn into_response(self) -> Response {
        let status = self.status();
        let body = serde_json::json!({ "error": self.message(), "status": status.as_u16() });
        (
            status,
            [(header::CONTENT_TYPE, "application/json")],
            body.to_string(),
        )
            .into_response()
    }
}

/// What every handler shares.
pub struct AppState {
    /// The database.
    pub db: Db,
    /// The blob store.
    pub store: Arc<dyn BlobStore>,
    /// The data location (a folder or `s3://…`).
    pub data_root: String,
    /// Tokens and roles.
    pub auth: Auth,
    /// Set when the server stops: the event streams end.
    pub stopping: AtomicBool,
    /// The latest live counters and when they were read: every event stream shares one
    /// reading per tick, however many pages are open.
    pub live: tokio::sync::Mutex<Option<(std::time::Instant, data::Live)>>,
    /// The BrAPI observations' campaigns as last read.
    pub brapi: brapi::Cache,
}

impl AppState {
    /// The state of a dashboard on platform `p`.
    pub fn new(p: &Platform, auth: Auth) -> Self {
        Self {
            db: p.db().clone(),
            store: p.store_arc(),
            data_root: p.data().to_string(),
            auth,
            stopping: AtomicBool::new(false),
            live: tokio::sync::Mutex::new(None),
            brapi: brapi::Cache::default(),
        }
    }
}

/// The dashboard's routes on `state`.
pub fn router(state: Arc<AppState>) -> Router {
    let auth = state.clone();
    Router::new()
        .merge(pages::routes())
        .nest("/api", api::routes())
        .nest("/brapi/v2", brapi::routes())
        .layer(axum::middleware::from_fn_with_state(auth, auth::guard))
        .with_state(state)
}

/// Serves the dashboard of platform `p` until `shutdown` resolves; checks the bind address
/// against the tokens first (a non-loopback address needs one).
pub fn serve<F>(
    p: Platform,
    opts: &ServeOptions,
    ready: &dyn Fn(SocketAddr),
    shutdown: F,
) -> Result<()>
where
    F: std::future::Future<Output = ()> + Send + 'static,
{
    opts.auth.check_bind(&opts.bind)?;
    let state = Arc::new(AppState::new(&p, opts.auth.clone()));
    let app = router(state.clone());
    p.block_on(async {
        let listener = tokio::net::TcpListener::bind(opts.bind)
            .await
            .map_err(|e| ScreenError::io("listen on", opts.bind.to_string(), e))?;
        let addr = listener
            .local_addr()
            .map_err(|e| ScreenError::io("listen on", opts.bind.to_string(), e))?;
        ready(addr);
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                shutdown.await;
                state.stopping.store(true, Ordering::Relaxed);
            })
            .await
            .map_err(|e| ScreenError::io("serve on", addr.to_string(), e))
    })
}

/// Resolves on SIGTERM or SIGINT (the server's stop).
pub async fn terminated() {
    use tokio::signal::unix::{SignalKind, signal};
    match (
        signal(SignalKind::terminate()),
        signal(SignalKind::interrupt()),
    ) {
        (Ok(mut term), Ok(mut int)) => {
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
        }
        _ => std::future::pending::<()>().await,
    }
}
