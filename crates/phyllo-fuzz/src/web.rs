//! The screening platform's parsers (`phyllo-screen`): rules files, platform settings,
//! acquisition rigs, job configurations checked against `config_spec`, and the dashboard's
//! request parameters and campaign form.

use std::collections::HashMap;

use phyllo_screen::campaign::CheckedCampaign;
use phyllo_screen::dashboard::params;
use phyllo_screen::rules::RulesFile;

fn source() -> String {
    format!("{}.toml", crate::INPUT)
}

/// Rules files: a file that parses is written as TOML and parses back as the same rules.
pub fn rules(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    let rules = match RulesFile::parse(text, &source()) {
        Ok(r) => r,
        Err(e) => return crate::assert_names_input(&e.to_string()),
    };
    let written = toml::to_string(&rules).unwrap_or_else(|e| panic!("rules do not write: {e}"));
    let back = RulesFile::parse(&written, &source())
        .unwrap_or_else(|e| panic!("written rules do not read back: {e}\n{written}"));
    assert_eq!(back, rules, "the TOML round trip changed the rules");
}

/// Platform settings and acquisition rigs (TOML), and job configurations (JSON) checked
/// against every scope of the specification: each is accepted or refused with an error that
/// names the input.
pub fn screen_settings(data: &[u8]) {
    let Some(text) = crate::utf8(data) else {
        return;
    };
    if let Err(e) = phyllo_screen::PlatformSettings::parse(text, &source()) {
        crate::assert_names_input(&e.to_string());
    }
    if let Err(e) = phyllo_screen::acquire::rig::Rig::parse(text, &source()) {
        crate::assert_names_input(&e.to_string());
    }
    if let Ok(json) = serde_json::from_str::<serde_json::Value>(text) {
        let mut scopes: Vec<&str> = phyllo_screen::spec::PARAMS
            .iter()
            .map(|p| p.scope)
            .collect();
        scopes.dedup();
        for scope in scopes {
            if let Err(e) = phyllo_screen::spec::check(scope, &json, &source()) {
                crate::assert_names_input(&e.to_string());
            }
        }
    }
}

/// The dashboard's request parameters (the first line of the input as a query string and a
/// path segment) and its campaign form (the rest: name, layout, profile and rules separated
/// by NUL bytes). Accepted values keep their documented ranges; refused ones get a message.
pub fn http_params(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let (query, form) = text.split_once('\n').unwrap_or((&text, ""));
    match params::jobs_query(Some(query)) {
        Ok((states, limit)) => {
            assert!(!states.is_empty(), "no job state");
            assert!((1..=1000).contains(&limit), "a jobs limit of {limit}");
        }
        Err(e) => bad_request(&e),
    }
    match params::hours_query(Some(query)) {
        Ok(hours) => assert!(
            hours.is_finite() && hours > 0.0 && hours <= 8760.0,
            "a window of {hours} hours"
        ),
        Err(e) => bad_request(&e),
    }
    if let Ok(id) = params::job_id(query) {
        assert!(id > 0, "a job id of {id}");
    }
    if let Ok(hash) = params::sha256_param(query) {
        assert_eq!(hash.len(), 64);
    }
    // Decoding and encoding a form are inverse (after the first decoding).
    let pairs = params::form_pairs(query);
    let encoded = form_urlencoded::Serializer::new(String::new())
        .extend_pairs(pairs.iter())
        .finish();
    let back: HashMap<String, String> = params::form_pairs(&encoded);
    assert_eq!(back, pairs, "a form changed in a round trip");
    let mut parts = form.split('\0');
    let mut next = || parts.next().unwrap_or("");
    let (name, layout, profile, rules) = (next(), next(), next(), next());
    let sources = [
        "fuzz-input layout",
        "fuzz-input profile",
        "fuzz-input rules",
    ];
    let profile = (!profile.is_empty()).then_some(profile);
    let rules = (!rules.is_empty()).then_some(rules);
    match CheckedCampaign::from_text(name, layout, profile, rules, sources) {
        Ok(c) => assert!(!c.name.trim().is_empty(), "a campaign without a name"),
        Err(field) => {
            let message = field.into_error().to_string();
            assert!(!message.is_empty());
        }
    }
}

/// A refused parameter is a 400 with a message.
fn bad_request(e: &phyllo_screen::dashboard::DashError) {
    use phyllo_screen::dashboard::DashError;
    match e {
        DashError::BadRequest(m) => assert!(!m.is_empty(), "a 400 without a message"),
        other => panic!("a bad parameter answered {other:?}, not 400"),
    }
}
