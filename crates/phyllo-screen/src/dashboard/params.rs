//! The parameters of the dashboard's requests: query strings, form bodies and path segments,
//! each checked with an error that names the parameter (answered 400). Pure functions, fuzzed
//! by `phyllo-fuzz`.

use std::collections::HashMap;

use super::DashError;

/// The query of the jobs listing: `state` (comma-separated; default error,dead) and `limit`
/// (1–1000, default 50).
pub fn jobs_query(query: Option<&str>) -> std::result::Result<(Vec<String>, i64), DashError> {
    let mut states = vec!["error".to_string(), "dead".to_string()];
    let mut limit = 50;
    let pairs: HashMap<String, String> = form_pairs(query.unwrap_or(""));
    for (k, v) in &pairs {
        match k.as_str() {
            "state" => {
                states = v
                    .split(',')
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
                    .collect();
                if states.is_empty() {
                    return Err(DashError::BadRequest(
                        "state: give at least one job state".into(),
                    ));
                }
            }
            "limit" => {
                limit = v.parse().map_err(|_| {
                    DashError::BadRequest(format!(
                        "limit '{v}': must be a whole number from 1 to 1000"
                    ))
                })?;
            }
            other => {
                return Err(DashError::BadRequest(format!(
                    "unknown parameter '{other}': the jobs listing takes state and limit"
                )));
            }
        }
    }
    if !(1..=1000).contains(&limit) {
        return Err(DashError::BadRequest(format!(
            "limit {limit}: must be a whole number from 1 to 1000"
        )));
    }
    Ok((states, limit))
}

/// `a=b&c=d` decoded (`+` and `%XX`), a query string or a form body.
pub fn form_pairs(query: &str) -> HashMap<String, String> {
    form_urlencoded::parse(query.as_bytes())
        .into_owned()
        .collect()
}

/// A job id in a path: a positive whole number.
pub fn job_id(raw: &str) -> std::result::Result<i64, DashError> {
    raw.parse::<i64>().ok().filter(|v| *v > 0).ok_or_else(|| {
        DashError::BadRequest(format!("job id '{raw}': must be a positive whole number"))
    })
}

/// The query of the runtime statistics: `hours` (the window, default 24).
pub fn hours_query(query: Option<&str>) -> std::result::Result<f64, DashError> {
    let mut hours: f64 = 24.0;
    for (k, v) in form_pairs(query.unwrap_or("")) {
        match k.as_str() {
            "hours" => {
                hours = v.parse().map_err(|_| {
                    DashError::BadRequest(format!("hours '{v}': must be a number of hours"))
                })?;
            }
            other => {
                return Err(DashError::BadRequest(format!(
                    "unknown parameter '{other}': the runtime statistics take hours"
                )));
            }
        }
    }
    if !(hours.is_finite() && hours > 0.0 && hours <= 8760.0) {
        return Err(DashError::BadRequest(format!(
            "hours {hours}: must be more than 0 and at most 8760 (a year)"
        )));
    }
    Ok(hours)
}

/// A content hash in a path: 64 lower-case hexadecimal digits.
pub fn sha256_param(raw: &str) -> std::result::Result<&str, DashError> {
    if raw.len() == 64
        && raw
            .bytes()
            .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
    {
        Ok(raw)
    } else {
        Err(DashError::BadRequest(format!(
            "'{raw}' is not a SHA-256: 64 lower-case hexadecimal digits"
        )))
    }
}
