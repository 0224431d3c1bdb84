//! Who may see and do what.
//!
//! - **Tokens and roles.** Without tokens the dashboard serves everyone as operator, and only
//!   on a loopback address: [`Auth::check_bind`] refuses any other address unless a token is
//!   set. With tokens, every request presents one, either as `Authorization: Bearer TOKEN`
//!   (scripts) or as the `phyllo_token` cookie that the login page sets (browsers; HttpOnly,
//!   SameSite=Strict). The viewer token can read; the operator token can also retry, cancel,
//!   pause, resume and create campaigns. Tokens are compared in constant time.
//! - **Cross-site requests.** Every POST must come from the dashboard's own origin: a
//!   `Sec-Fetch-Site` other than `same-origin` (or `none`) or an `Origin` other than the
//!   server's is refused, and a POST without a bearer token must carry the server's CSRF token
//!   (a random value drawn at start, embedded in the dashboard's forms as the `csrf` query
//!   parameter and sent by scripts as the `X-CSRF-Token` header; `GET /api/session` tells it).

use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{HeaderMap, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Redirect, Response};

use super::{AppState, DashError};
use crate::error::{Result, ScreenError};

/// What a request may do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Read every page and every API answer.
    Viewer,
    /// Also retry and cancel jobs, pause and resume, create campaigns.
    Operator,
}

/// The dashboard's tokens and its CSRF token.
#[derive(Clone)]
pub struct Auth {
    viewer: Option<String>,
    operator: Option<String>,
    csrf: String,
}

impl std::fmt::Debug for Auth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Auth")
            .field("viewer", &self.viewer.as_ref().map(|_| "…"))
            .field("operator", &self.operator.as_ref().map(|_| "…"))
            .finish_non_exhaustive()
    }
}

impl Default for Auth {
    fn default() -> Self {
        Self {
            viewer: None,
            operator: None,
            csrf: random_hex(),
        }
    }
}

/// 32 random hex digits from the operating system (`/dev/urandom`); a hash of the time, the
/// process and a stack address where that cannot be read.
fn random_hex() -> String {
    use std::io::Read as _;
    let mut bytes = [0u8; 16];
    let ok = std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .is_ok();
    if ok {
        return bytes.iter().map(|b| format!("{b:02x}")).collect();
    }
    let seed = format!(
        "{:?}{}{:p}",
        std::time::SystemTime::now(),
        std::process::id(),
        &bytes
    );
    crate::blob::sha256_hex(seed.as_bytes())[..32].to_string()
}

/// The shortest token accepted.
pub const MIN_TOKEN_CHARS: usize = 16;

fn eq_ct(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Auth {
    /// Tokens for viewers and operators (either may be absent); each at least
    /// [`MIN_TOKEN_CHARS`] characters, and the two different.
    pub fn new(viewer: Option<String>, operator: Option<String>) -> Result<Self> {
        for (name, t) in [("viewer token", &viewer), ("operator token", &operator)] {
            if let Some(t) = t
                && (t.chars().count() < MIN_TOKEN_CHARS || t.chars().any(char::is_whitespace))
            {
                return Err(ScreenError::invalid(
                    name,
                    format!(
                        "must be at least {MIN_TOKEN_CHARS} characters without spaces (it has {})",
                        t.chars().count()
                    ),
                ));
            }
        }
        if viewer.is_some() && viewer == operator {
            return Err(ScreenError::invalid(
                "viewer token",
                "must differ from the operator token",
            ));
        }
        Ok(Self {
            viewer,
            operator,
            ..Self::default()
        })
    }

    /// Whether any token is set.
    pub fn has_tokens(&self) -> bool {
        self.viewer.is_some() || self.operator.is_some()
    }

    /// Refuses a non-loopback address without a token.
    pub fn check_bind(&self, addr: &SocketAddr) -> Result<()> {
        if addr.ip().is_loopback() || self.has_tokens() {
            return Ok(());
        }
        Err(ScreenError::invalid(
            format!("--bind {addr}"),
            "is not a loopback address: serving other machines needs an access token \
             (--operator-token or PHYLLO_DASHBOARD_OPERATOR_TOKEN, optionally a viewer token)",
        ))
    }

    /// The role a presented token gives; every request is operator without tokens.
    pub fn role_of(&self, presented: Option<&str>) -> Option<Role> {
        if !self.has_tokens() {
            return Some(Role::Operator);
        }
        let t = presented?;
        if self.operator.as_deref().is_some_and(|o| eq_ct(o, t)) {
            Some(Role::Operator)
        } else if self.viewer.as_deref().is_some_and(|v| eq_ct(v, t)) {
            Some(Role::Viewer)
        } else {
            None
        }
    }

    /// The CSRF token of this server.
    pub fn csrf(&self) -> &str {
        &self.csrf
    }
}

fn bearer(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::AUTHORIZATION)?
        .to_str()
        .ok()?
        .strip_prefix("Bearer ")
        .map(str::trim)
}

/// The `phyllo_token` cookie.
pub fn cookie_token(headers: &HeaderMap) -> Option<&str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .find_map(|c| c.trim().strip_prefix("phyllo_token="))
}

fn query_param(query: Option<&str>, key: &str) -> Option<String> {
    form_urlencoded::parse(query?.as_bytes())
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.into_owned())
}

/// Whether a state-changing request comes from the dashboard's own origin.
fn same_origin(headers: &HeaderMap) -> std::result::Result<(), String> {
    if let Some(site) = headers.get("sec-fetch-site").and_then(|v| v.to_str().ok())
        && site != "same-origin"
        && site != "none"
    {
        return Err(format!("a {site} request may not change anything"));
    }
    if let Some(origin) = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()) {
        let host = headers
            .get(header::HOST)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        let own = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"));
        if own != Some(host) {
            return Err(format!(
                "a request from origin {origin} may not change anything here"
            ));
        }
    }
    Ok(())
}

/// The middleware: authenticates, refuses cross-site and viewers' POSTs, and records the role
/// in the request for the pages.
pub async fn guard(State(state): State<Arc<AppState>>, mut req: Request, next: Next) -> Response {
    let path = req.uri().path().to_string();
    let brapi = path.starts_with("/brapi/");
    let api = path.starts_with("/api/") || brapi;
    let public = path.starts_with("/static/") || path == "/login";
    let headers = req.headers();
    let from_bearer = bearer(headers);
    let role = state
        .auth
        .role_of(from_bearer.or_else(|| cookie_token(headers)));
    let changes = !matches!(*req.method(), Method::GET | Method::HEAD);
    if changes {
        if let Err(why) = same_origin(headers) {
            return DashError::Forbidden(why).into_response();
        }
        let csrf = headers
            .get("x-csrf-token")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
            .or_else(|| query_param(req.uri().query(), "csrf"));
        if from_bearer.is_none()
            && path != "/login"
            && csrf.is_none_or(|c| !eq_ct(&c, state.auth.csrf()))
        {
            return DashError::Forbidden(
                "the request lacks the dashboard's CSRF token (the csrf parameter or the \
                 X-CSRF-Token header; GET /api/session tells it)"
                    .into(),
            )
            .into_response();
        }
    }
    let role = match (role, public) {
        (Some(r), _) => r,
        (None, true) => Role::Viewer,
        (None, false) if brapi => {
            // BrAPI's 401 is a JSON string.
            let body = serde_json::Value::String(
                "ERROR - this server needs a token: send Authorization: Bearer TOKEN".into(),
            );
            return (
                axum::http::StatusCode::UNAUTHORIZED,
                [(axum::http::header::CONTENT_TYPE, "application/json")],
                body.to_string(),
            )
                .into_response();
        }
        (None, false) if api => {
            return DashError::Unauthorized(
                "this dashboard needs a token: send Authorization: Bearer TOKEN".into(),
            )
            .into_response();
        }
        (None, false) => {
            let next = req
                .uri()
                .path_and_query()
                .map_or("/".to_string(), |p| p.to_string());
            return Redirect::to(&format!("/login?next={}", urlencode(&next))).into_response();
        }
    };
    if changes && path != "/login" && role != Role::Operator {
        return DashError::Forbidden("only an operator may do this".into()).into_response();
    }
    req.extensions_mut().insert(role);
    next.run(req).await
}

/// Percent-encodes everything but unreserved characters.
pub fn urlencode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn loopback_needs_no_token_other_addresses_do() {
        let none = Auth::default();
        assert!(none.check_bind(&"127.0.0.1:8080".parse().unwrap()).is_ok());
        assert!(none.check_bind(&"[::1]:8080".parse().unwrap()).is_ok());
        let e = none
            .check_bind(&"0.0.0.0:8080".parse().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("0.0.0.0:8080") && e.contains("token"), "{e}");
        let with = Auth::new(None, Some("operator-token-0123".into())).unwrap();
        assert!(with.check_bind(&"0.0.0.0:8080".parse().unwrap()).is_ok());
    }

    #[test]
    fn roles_follow_the_token() {
        let a = Auth::new(
            Some("viewer-token-01234".into()),
            Some("operator-token-0123".into()),
        )
        .unwrap();
        assert_eq!(a.role_of(Some("operator-token-0123")), Some(Role::Operator));
        assert_eq!(a.role_of(Some("viewer-token-01234")), Some(Role::Viewer));
        assert_eq!(a.role_of(Some("viewer-token-0123")), None);
        assert_eq!(a.role_of(None), None);
        assert_eq!(Auth::default().role_of(None), Some(Role::Operator));
        assert!(Auth::new(None, Some("short".into())).is_err());
        assert!(
            Auth::new(
                Some("same-token-0123456".into()),
                Some("same-token-0123456".into())
            )
            .is_err()
        );
        assert_ne!(Auth::default().csrf(), Auth::default().csrf());
        assert_eq!(Auth::default().csrf().len(), 32);
    }

    #[test]
    fn cross_site_posts_are_refused() {
        let mut h = HeaderMap::new();
        h.insert(header::HOST, "127.0.0.1:8080".parse().unwrap());
        assert!(same_origin(&h).is_ok());
        h.insert(header::ORIGIN, "http://127.0.0.1:8080".parse().unwrap());
        assert!(same_origin(&h).is_ok());
        h.insert(header::ORIGIN, "http://evil.example".parse().unwrap());
        assert!(same_origin(&h).is_err());
        h.insert(header::ORIGIN, "http://127.0.0.1:8080".parse().unwrap());
        h.insert("sec-fetch-site", "cross-site".parse().unwrap());
        assert!(same_origin(&h).is_err());
    }
}
