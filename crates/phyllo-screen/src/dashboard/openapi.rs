//! The OpenAPI 3.0 document of the JSON API (`GET /api/openapi.json`), written out by hand
//! next to the routes it describes; a test checks that its paths are the router's.

use serde_json::{Value, json};

fn num() -> Value {
    json!({ "type": "number" })
}
fn num_or_null() -> Value {
    json!({ "type": "number", "nullable": true })
}
fn int() -> Value {
    json!({ "type": "integer" })
}
fn int_or_null() -> Value {
    json!({ "type": "integer", "nullable": true })
}
fn text() -> Value {
    json!({ "type": "string" })
}
fn text_or_null() -> Value {
    json!({ "type": "string", "nullable": true })
}
fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}
fn r(name: &str) -> Value {
    json!({ "$ref": format!("#/components/schemas/{name}") })
}
fn obj(props: &[(&str, Value)]) -> Value {
    let mut p = serde_json::Map::new();
    for (k, v) in props {
        p.insert((*k).to_string(), v.clone());
    }
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    json!({ "type": "object", "properties": p, "required": required })
}

fn ok_json(description: &str, schema: Value) -> Value {
    json!({ "description": description, "content": { "application/json": { "schema": schema } } })
}

fn errors(codes: &[&str]) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    for c in codes {
        let what = match *c {
            "400" => "a bad parameter",
            "401" => "no or a wrong token",
            "403" => "a cross-site request, a missing CSRF token, or a viewer's action",
            "404" => "no such campaign, plant, job, configuration or blob",
            _ => "the database cannot be reached or failed",
        };
        m.insert((*c).to_string(), ok_json(what, r("Error")));
    }
    m
}

fn op(summary: &str, params: Value, ok: Value, codes: &[&str]) -> Value {
    let mut responses = errors(codes);
    responses.insert("200".into(), ok);
    json!({ "summary": summary, "parameters": params, "responses": responses })
}

fn path_param(name: &str, schema: Value, description: &str) -> Value {
    json!({ "name": name, "in": "path", "required": true, "schema": schema, "description": description })
}

fn sha256() -> Value {
    json!({ "type": "string", "pattern": "^[0-9a-f]{64}$" })
}

fn schemas() -> Value {
    let log_line = obj(&[
        ("time_us", int()),
        ("level", text()),
        ("source", text()),
        ("job", int_or_null()),
        ("message", text()),
    ]);
    let job = obj(&[
        ("id", int()),
        ("job_type", text()),
        ("state", text()),
        ("attempt", int()),
        ("config_sha256", text_or_null()),
        ("input", json!({})),
        ("error", text_or_null()),
        ("started_us", int_or_null()),
        ("finished_us", int_or_null()),
    ]);
    let image = obj(&[
        ("sha256", sha256()),
        ("capture", text()),
        ("plate", text()),
        ("well", text()),
        ("time_h", num()),
    ]);
    let summary = obj(&[
        ("name", text()),
        (
            "state",
            json!({ "type": "string", "enum": ["acquiring", "paused", "active", "done"] }),
        ),
        ("created_us", int()),
        ("observations", int()),
        ("finished", int()),
        ("captures", int()),
        ("last_time_h", num_or_null()),
        ("cycle_time_h", num_or_null()),
        (
            "progress",
            json!({ "type": "number", "minimum": 0, "maximum": 1 }),
        ),
    ]);
    let well = obj(&[
        ("plate", text()),
        ("well", text()),
        ("row", int()),
        ("col", int()),
        ("treatment", text()),
        ("genotype", text()),
        ("plant_id", text_or_null()),
        ("latest_a3d_mm2", num_or_null()),
        ("latest_time_h", num_or_null()),
        ("latest_rgr_percent_per_h", num_or_null()),
    ]);
    let capture = obj(&[
        ("observation_id", int()),
        ("capture", text()),
        ("time_h", num()),
        ("observation_status", text()),
        ("status", text()),
        ("a2d_px", int()),
        ("a2d_mm2", num_or_null()),
        ("a3d_mm2", num_or_null()),
        ("mean_z_mm", num_or_null()),
        ("crop_sha256", sha256()),
        ("mask_sha256", sha256()),
        (
            "input_sha256",
            json!({ "type": "array", "items": { "type": "string", "nullable": true }, "minItems": 2, "maxItems": 2 }),
        ),
        ("jobs", array(r("Job"))),
    ]);
    let pair =
        json!({ "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2 });
    json!({
        "Error": obj(&[("error", text()), ("status", int())]),
        "Session": obj(&[
            ("role", json!({ "type": "string", "enum": ["viewer", "operator"] })),
            ("csrf_token", text()),
            ("tokens_required", json!({ "type": "boolean" })),
        ]),
        "CampaignSummary": summary,
        "NewCampaign": {
            "type": "object",
            "properties": {
                "name": text(),
                "layout_csv": text(),
                "profile_toml": text_or_null(),
                "rules_toml": text_or_null(),
            },
            "required": ["name", "layout_csv"],
            "additionalProperties": false,
        },
        "Created": obj(&[("id", int()), ("name", text())]),
        "FieldError": obj(&[("error", text()), ("field", text()), ("status", int())]),
        "WellCell": well,
        "LatestImage": image,
        "CampaignOverview": obj(&[
            ("summary", r("CampaignSummary")),
            ("profile_sha256", sha256()),
            ("wells", array(r("WellCell"))),
            ("treatments", array(text())),
            ("latest_image", json!({ "allOf": [r("LatestImage")], "nullable": true })),
        ]),
        "Job": job,
        "PlantCapture": capture,
        "PlantDetail": obj(&[
            ("campaign", text()),
            ("plant_id", text()),
            ("plate", text()),
            ("well", text()),
            ("treatment", text()),
            ("genotype", text()),
            ("captures", array(r("PlantCapture"))),
            ("rgr", array(obj(&[
                ("time_h", num()),
                ("rgr_a2d_percent_per_h", num()),
                ("rgr_a3d_percent_per_h", num()),
            ]))),
            ("nights_h", array(pair.clone())),
        ]),
        "LogLine": log_line,
        "Node": obj(&[
            ("name", text()),
            ("state", text()),
            ("heartbeat_age_s", num()),
            ("jobs_done", int()),
            ("current_job", int_or_null()),
        ]),
        "Runtime": obj(&[("job_type", text()), ("count", int()), ("mean_s", num()), ("p95_s", num())]),
        "JobsPage": obj(&[
            ("counts", array(obj(&[("job_type", text()), ("state", text()), ("count", int())]))),
            ("backlog", array(json!({ "type": "array", "items": {}, "minItems": 2, "maxItems": 2 }))),
            ("jobs", array(obj(&[
                ("job", r("Job")),
                ("campaign", text_or_null()),
                ("failures", int()),
                ("log", array(r("LogLine"))),
            ]))),
            ("states", array(text())),
        ]),
        "JobAction": obj(&[("id", int()), ("changed", json!({ "type": "boolean" })), ("state", text())]),
        "RuntimePage": obj(&[
            ("hours", num()),
            ("runtime", array(r("Runtime"))),
            ("throughput", array(json!({ "type": "array", "items": { "type": "integer" }, "minItems": 2, "maxItems": 2 }))),
            ("warnings", array(r("LogLine"))),
            ("load_average", json!({ "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "nullable": true })),
            ("free_bytes", int_or_null()),
        ]),
        "AcquisitionPage": obj(&[
            ("acquisition", text()),
            ("processing", text()),
            ("campaigns", array(obj(&[
                ("campaign", text()),
                ("cycle", int()),
                ("last_position", text()),
                ("last_images", array(r("LatestImage"))),
            ]))),
        ]),
        "PauseState": obj(&[("key", text()), ("state", json!({ "type": "string", "enum": ["active", "paused"] }))]),
        "Config": obj(&[("sha256", sha256()), ("scope", text()), ("body", json!({}))]),
    })
}

/// The paths the document lists (relative to `/api`), in the router's order.
#[cfg(test)]
pub const PATHS: &[&str] = &[
    "/openapi.json",
    "/session",
    "/campaigns",
    "/campaigns/{name}",
    "/campaigns/{name}/observations.csv",
    "/campaigns/{name}/growth.csv",
    "/campaigns/{name}/plants/{plant}",
    "/jobs",
    "/jobs/{id}/retry",
    "/jobs/{id}/cancel",
    "/nodes",
    "/runtime",
    "/acquisition",
    "/acquisition/{key}/{action}",
    "/configs/{sha256}",
    "/blobs/{sha256}",
    "/events",
];

/// The OpenAPI document.
pub fn document() -> Value {
    let name = path_param("name", text(), "the campaign's name");
    let id = path_param(
        "id",
        json!({ "type": "integer", "format": "int64", "minimum": 1, "maximum": i64::MAX }),
        "the job's id",
    );
    let csrf = json!({
        "name": "X-CSRF-Token", "in": "header", "required": false, "schema": text(),
        "description": "the server's CSRF token (GET /api/session); not needed with a bearer token",
    });
    let csv = |what: &str| {
        let mut responses = errors(&["401", "404", "503"]);
        responses.insert(
            "200".into(),
            json!({ "description": what, "content": { "text/csv": { "schema": text() } } }),
        );
        json!({ "get": { "summary": what, "parameters": [name.clone()], "responses": responses } })
    };
    let action = |what: &str| json!({ "post": op(what, json!([id.clone(), csrf.clone()]), ok_json("the job's state now", r("JobAction")), &["400", "401", "403", "404", "503"]) });
    let mut create = op(
        "create a campaign from a layout, a profile and rules (operator)",
        json!([csrf.clone()]),
        ok_json("never: a created campaign answers 201", r("Created")),
        &["401", "403", "503"],
    );
    create["requestBody"] = json!({ "required": true, "content": { "application/json": { "schema": r("NewCampaign") } } });
    if let Some(m) = create["responses"].as_object_mut() {
        m.remove("200");
        m.insert(
            "201".into(),
            ok_json("the campaign was created", r("Created")),
        );
        m.insert(
            "400".into(),
            ok_json(
                "a field is wrong (named in `field`), or the body is not a campaign",
                r("FieldError"),
            ),
        );
    }
    let blob_responses = {
        let mut m = errors(&["400", "401", "404", "503"]);
        m.insert(
            "200".into(),
            json!({ "description": "the bytes as stored", "content": {
                "image/png": { "schema": { "type": "string", "format": "binary" } },
                "image/jpeg": { "schema": { "type": "string", "format": "binary" } },
                "image/tiff": { "schema": { "type": "string", "format": "binary" } },
                "application/octet-stream": { "schema": { "type": "string", "format": "binary" } },
            } }),
        );
        m
    };
    let events_responses = {
        let mut m = errors(&["401"]);
        m.insert(
            "200".into(),
            json!({ "description": "server-sent events: `live` every 2 s with the job counts per state, the running nodes and the pause states; `db-error` when the database cannot be read", "content": { "text/event-stream": { "schema": text() } } }),
        );
        m
    };
    json!({
        "openapi": "3.0.3",
        "info": {
            "title": "phyllo screening platform dashboard",
            "version": env!("CARGO_PKG_VERSION"),
            "description": "What the dashboard's pages show, as JSON. With tokens, send Authorization: Bearer TOKEN.",
        },
        "servers": [{ "url": "/api" }],
        "components": {
            "schemas": schemas(),
            "securitySchemes": { "bearer": { "type": "http", "scheme": "bearer" } },
        },
        "paths": {
            "/openapi.json": { "get": op("this document", json!([]), ok_json("the OpenAPI document", json!({ "type": "object" })), &["401"]) },
            "/session": { "get": op("the caller's role and the CSRF token", json!([]), ok_json("the session", r("Session")), &["401"]) },
            "/campaigns": {
                "get": op("every campaign, newest first", json!([]), ok_json("the campaigns", array(r("CampaignSummary"))), &["401", "503"]),
                "post": create,
            },
            "/campaigns/{name}": { "get": op("a campaign: summary, plate map, latest image", json!([name.clone()]), ok_json("the campaign", r("CampaignOverview")), &["401", "404", "503"]) },
            "/campaigns/{name}/observations.csv": csv("the campaign's observations (the observations.csv of phyllo discs)"),
            "/campaigns/{name}/growth.csv": csv("the campaign's growth (the growth.csv of phyllo discs)"),
            "/campaigns/{name}/plants/{plant}": { "get": op(
                "a plant: its captures with crops, masks and jobs, its growth, the nights",
                json!([name.clone(), path_param("plant", text(), "the plant (plate:well:n)")]),
                ok_json("the plant", r("PlantDetail")),
                &["401", "404", "503"],
            ) },
            "/jobs": { "get": op(
                "job counts, and the newest jobs in the states asked for with their log lines",
                json!([
                    { "name": "state", "in": "query", "required": false, "style": "form", "explode": false,
                      "schema": { "type": "array", "minItems": 1, "items": { "type": "string", "enum": ["new", "running", "done", "invalid", "error", "dead", "cancelled"] } },
                      "description": "job states, comma-separated; default error,dead" },
                    { "name": "limit", "in": "query", "required": false, "schema": { "type": "integer", "minimum": 1, "maximum": 1000 }, "description": "at most this many jobs; default 50" },
                ]),
                ok_json("the jobs", r("JobsPage")),
                &["400", "401", "503"],
            ) },
            "/jobs/{id}/retry": action("put a failed, dead or cancelled job back into the queue (operator)"),
            "/jobs/{id}/cancel": action("cancel a job that has not finished (operator)"),
            "/nodes": { "get": op("the worker nodes", json!([]), ok_json("the nodes", array(r("Node"))), &["401", "503"]) },
            "/runtime": { "get": op(
                "run times per job type of the jobs finished in the window, throughput, the watchdog's warnings, load, free space",
                json!([{ "name": "hours", "in": "query", "required": false, "schema": { "type": "number", "exclusiveMinimum": true, "minimum": 0, "maximum": 8760 }, "description": "the window (h); default 24" }]),
                ok_json("the runtime statistics", r("RuntimePage")),
                &["400", "401", "503"],
            ) },
            "/acquisition": { "get": op("whether acquisition and processing run; each campaign's acquisition", json!([]), ok_json("the acquisition", r("AcquisitionPage")), &["401", "503"]) },
            "/acquisition/{key}/{action}": { "post": op(
                "pause or resume acquisition or processing (operator)",
                json!([
                    path_param("key", json!({ "type": "string", "enum": ["acquisition", "processing"] }), "what"),
                    path_param("action", json!({ "type": "string", "enum": ["pause", "resume"] }), "pause or resume"),
                    csrf.clone(),
                ]),
                ok_json("the new state", r("PauseState")),
                &["400", "401", "403", "503"],
            ) },
            "/configs/{sha256}": { "get": op("a stored configuration by its hash", json!([path_param("sha256", sha256(), "the configuration's hash")]), ok_json("the configuration", r("Config")), &["400", "401", "404", "503"]) },
            "/blobs/{sha256}": { "get": { "summary": "an image (or other blob) by its content hash", "parameters": [path_param("sha256", sha256(), "the blob's hash")], "responses": blob_responses } },
            "/events": { "get": { "summary": "the live counters as server-sent events", "parameters": [], "responses": events_responses } },
        },
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn the_document_lists_every_route_and_resolves_its_references() {
        let doc = document();
        let paths: Vec<&str> = doc["paths"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut want = PATHS.to_vec();
        want.sort_unstable();
        let mut got = paths.clone();
        got.sort_unstable();
        assert_eq!(got, want);
        // Every $ref names a schema of the document.
        let text = doc.to_string();
        let schemas = doc["components"]["schemas"].as_object().unwrap();
        for part in text.split("#/components/schemas/").skip(1) {
            let name = part.split('"').next().unwrap();
            assert!(schemas.contains_key(name), "dangling $ref {name}");
        }
        // Every operation answers 200 or 201 and lists its errors.
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                let r = op["responses"].as_object().unwrap();
                assert!(
                    r.contains_key("200") || r.contains_key("201"),
                    "{method} {path}"
                );
                assert!(r.keys().any(|k| k.starts_with('4')), "{method} {path}");
            }
        }
    }
}
