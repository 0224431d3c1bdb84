//! The dashboard (`phyllo screen serve`) on a real campaign in PostgreSQL: six simulated hours
//! of the demo's 24-well plate acquired and evaluated by the platform's own workers, one job
//! that fails for real until it is dead, then the server driven by its JSON API and by
//! Debian's headless Chromium: every page opened, a well clicked to the plant's curves, the
//! dead job retried, acquisition paused, no console error; tokens, cross-site POSTs and a
//! database that disappears.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

mod common;

use std::io::{BufRead as _, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::screen::{Backend, TestDb, wait_child};
use common::web::{Browser, get, http};
use common::{s, scratch};
use serde_json::json;

/// A running `phyllo screen serve` and its base URL.
struct Server {
    child: Child,
    base: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn serve(url: &str, bind: &str, env: &[(&str, &str)]) -> Server {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_phyllo"));
    cmd.args(["screen", "serve", "--db", url, "--bind", bind])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .env_remove("PHYLLO_DASHBOARD_VIEWER_TOKEN")
        .env_remove("PHYLLO_DASHBOARD_OPERATOR_TOKEN");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("start phyllo screen serve");
    let mut line = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("the listening line");
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected first line: {line:?}"))
        .trim_end_matches('/')
        .replace("0.0.0.0", "127.0.0.1");
    Server { child, base: addr }
}

fn screenshots() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("dashboard-screenshots")
}

/// The console's errors (a failed resource, a script error), none expected.
fn no_console_errors(b: &mut Browser, page: &str) {
    let errors: Vec<_> = b
        .console()
        .into_iter()
        .filter(|(level, _)| level == "SEVERE")
        .collect();
    assert!(errors.is_empty(), "console errors on {page}: {errors:?}");
}

#[test]
fn dashboard_on_a_postgres_campaign_in_headless_chromium() {
    let dir = scratch("dashboard");
    let db = TestDb::fresh(Backend::Postgres, "dashboard", &dir, false);
    let out = dir.join("demo");
    let summary = phyllo_screen::acquire::demo::run_on(&out, &db.url, 6.0, &|_| {}).unwrap();
    let n_obs = summary.observations as i64;
    assert_eq!(n_obs % 24, 0, "whole cycles of 24 wells");
    // A job that fails every run, run by a real worker until it is dead.
    let p = phyllo_screen::Platform::open(&db.url, None, 2).unwrap();
    let failing = p
        .block_on(async {
            let c = phyllo_screen::campaign::find(p.db(), "demo").await?;
            let mut tx = p.db().begin().await?;
            let id = phyllo_screen::queue::insert(
                &mut tx,
                &phyllo_screen::queue::NewJob {
                    campaign_id: Some(c.id),
                    observation_id: None,
                    job_type: "empty".into(),
                    priority: 0,
                    dedupe_key: Some("dashboard-failing".into()),
                    input: json!({ "fail_attempts": 99 }),
                    config_hash: None,
                    max_attempts: 2,
                },
            )
            .await?;
            tx.commit().await?;
            Ok::<_, phyllo_screen::ScreenError>(id.unwrap())
        })
        .unwrap();
    let mut w = Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(["screen", "worker", "--db", &db.url, "--exit-when-idle"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    assert!(wait_child(&mut w, Duration::from_secs(120), "the worker").success());

    let srv = serve(&db.url, "127.0.0.1:0", &[]);
    let api = |path: &str| get(&format!("{}{path}", srv.base), &[]);

    // The API: the campaign, its tables equal to the export, the plant's series.
    let campaigns = api("/api/campaigns").json();
    assert_eq!(campaigns[0]["name"], "demo");
    assert_eq!(campaigns[0]["observations"], json!(n_obs));
    assert_eq!(campaigns[0]["finished"], json!(n_obs));
    assert!((campaigns[0]["cycle_time_h"].as_f64().unwrap() - 1.5).abs() < 1e-9);
    for table in ["observations", "growth"] {
        let a = api(&format!("/api/campaigns/demo/{table}.csv"));
        assert_eq!(a.status, 200);
        assert!(a.header("content-type").unwrap().starts_with("text/csv"));
        let exported = std::fs::read(out.join("export").join(format!("{table}.csv"))).unwrap();
        assert!(a.body == exported, "{table}.csv differs from the export");
    }
    let overview = api("/api/campaigns/demo").json();
    let wells = overview["wells"].as_array().unwrap();
    assert_eq!(wells.len(), 24);
    let a1 = wells.iter().find(|w| w["well"] == "A1").unwrap();
    let plant_id = a1["plant_id"].as_str().unwrap().to_string();
    let plant = api(&format!(
        "/api/campaigns/demo/plants/{}",
        plant_id.replace(':', "%3A")
    ))
    .json();
    let caps = plant["captures"].as_array().unwrap();
    assert_eq!(caps.len() as i64, n_obs / 24);
    let exported =
        phyllo::formats::observations::read(&out.join("export").join("observations.csv")).unwrap();
    for c in caps {
        let e = exported
            .iter()
            .find(|o| o.plant_id == plant_id && o.capture == c["capture"].as_str().unwrap())
            .unwrap();
        let a3d = c["a3d_mm2"].as_f64().unwrap();
        assert!(
            (a3d - e.a3d_mm2.unwrap()).abs() < 1e-4,
            "{a3d} vs {:?}",
            e.a3d_mm2
        );
        assert_eq!(c["input_sha256"][0].as_str().unwrap(), e.input_sha256.0);
        assert!(!c["jobs"].as_array().unwrap().is_empty());
    }
    assert_eq!(
        a1["latest_a3d_mm2"].as_f64().unwrap(),
        caps.last().unwrap()["a3d_mm2"].as_f64().unwrap()
    );
    let crop = api(&format!(
        "/api/blobs/{}",
        caps[0]["crop_sha256"].as_str().unwrap()
    ));
    assert_eq!(crop.status, 200);
    assert_eq!(crop.header("content-type"), Some("image/png"));
    let doc = api("/api/openapi.json").json();
    assert_eq!(doc["openapi"], "3.0.3");
    assert!(doc["paths"]["/campaigns/{name}/plants/{plant}"]["get"].is_object());
    let dead = api("/api/jobs").json();
    let job = dead["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["job"]["id"] == json!(failing))
        .expect("the dead job is listed");
    assert_eq!(job["job"]["state"], "dead");
    assert_eq!(
        job["log"].as_array().unwrap().len(),
        2,
        "one log line per failed run"
    );

    // Bad parameters answer 4xx with a message.
    for (path, code, says) in [
        ("/api/jobs?state=bogus", 400, "bogus"),
        ("/api/jobs?limit=0", 400, "limit"),
        ("/api/jobs?limit=x", 400, "limit"),
        ("/api/jobs?colour=red", 400, "colour"),
        ("/api/campaigns/nope", 404, "nope"),
        ("/api/campaigns/demo/plants/P1:Z9:0", 404, "P1:Z9:0"),
        ("/api/blobs/xyz", 400, "SHA-256"),
        (
            "/api/blobs/0000000000000000000000000000000000000000000000000000000000000000",
            404,
            "blob",
        ),
        ("/api/configs/abc", 400, "SHA-256"),
        ("/api/nothing", 404, "openapi"),
    ] {
        let a = api(path);
        assert_eq!(a.status, code, "{path}: {}", a.text());
        assert!(
            a.json()["error"].as_str().unwrap().contains(says),
            "{path}: {}",
            a.text()
        );
    }

    // Cross-site and token-less POSTs are refused; the dashboard's own succeed.
    let session = api("/api/session").json();
    let csrf = session["csrf_token"].as_str().unwrap().to_string();
    assert_eq!(session["role"], "operator");
    let retry_url = format!("{}/api/jobs/{failing}/retry", srv.base);
    let a = http("POST", &retry_url, &[], b"");
    assert_eq!(a.status, 403, "{}", a.text());
    assert!(a.text().contains("CSRF"));
    let a = http(
        "POST",
        &retry_url,
        &[("X-CSRF-Token", &csrf), ("Origin", "http://evil.example")],
        b"",
    );
    assert_eq!(a.status, 403, "{}", a.text());
    let a = http(
        "POST",
        &retry_url,
        &[("X-CSRF-Token", &csrf), ("Sec-Fetch-Site", "cross-site")],
        b"",
    );
    assert_eq!(a.status, 403, "{}", a.text());
    let a = http(
        "POST",
        &format!("{}/api/jobs/abc/retry", srv.base),
        &[("X-CSRF-Token", &csrf)],
        b"",
    );
    assert_eq!(a.status, 400, "{}", a.text());
    let still = api("/api/jobs").json();
    assert!(
        still["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .any(|j| j["job"]["id"] == json!(failing))
    );

    // The browser: every page, a well, the dead job retried, acquisition paused.
    let mut b = Browser::start();
    let shots = screenshots();
    b.goto(&format!("{}/", srv.base));
    let link = b.find("#campaigns a[href='/campaigns/demo']");
    b.screenshot(&shots.join("campaigns.png"));
    no_console_errors(&mut b, "campaigns");
    b.click(&link);
    assert!(b.url().ends_with("/campaigns/demo"), "{}", b.url());
    assert_eq!(b.count("table.plate td.well"), 24);
    assert_eq!(
        b.count("table.plate td.well a"),
        24,
        "every well links to its plant"
    );
    b.screenshot(&shots.join("campaign.png"));
    no_console_errors(&mut b, "the campaign");
    let well = b.find("td.well[data-well='A1'] a");
    b.click(&well);
    assert!(b.url().contains("/plants/"), "{}", b.url());
    assert_eq!(b.count("#chart-area canvas"), 1, "the area chart is drawn");
    assert_eq!(b.count("#chart-rgr canvas"), 1, "the RGR chart is drawn");
    assert_eq!(b.count("#captures tbody tr") as i64, n_obs / 24);
    let loaded = b.script(
        "return Array.from(document.querySelectorAll('img.thumb')).every(i => i.complete && i.naturalWidth > 0);",
    );
    assert_eq!(loaded, json!(true), "every crop and mask loads");
    b.screenshot(&shots.join("plant.png"));
    no_console_errors(&mut b, "the plant");

    b.goto(&format!("{}/jobs", srv.base));
    let state = b.find(&format!("tr[data-job='{failing}'] .job-state"));
    assert_eq!(b.text(&state), "dead");
    b.screenshot(&shots.join("jobs.png"));
    let retry = b.find(&format!("tr[data-job='{failing}'] button.retry"));
    b.click(&retry);
    // The click returns before the redirect to the same address has loaded: wait for it.
    common::screen::wait_for(
        Duration::from_secs(20),
        "the retried job to leave the list",
        || b.count(&format!("tr[data-job='{failing}']")) == 0,
    );
    assert!(b.url().ends_with("/jobs"), "{}", b.url());
    let after = p
        .block_on(
            p.db()
                .rows("SELECT state FROM job WHERE id = $1", &[failing.into()]),
        )
        .unwrap();
    assert_eq!(after[0].s(0), "new", "the retried job is queued again");
    no_console_errors(&mut b, "jobs");

    for page in ["nodes", "runtime"] {
        b.goto(&format!("{}/{page}", srv.base));
        b.find(&format!("table#{page}"));
        b.screenshot(&shots.join(format!("{page}.png")));
        no_console_errors(&mut b, page);
    }
    assert_eq!(b.count("#chart-throughput canvas"), 1);
    assert!(b.count("#nodes") <= 1);

    b.goto(&format!("{}/acquisition", srv.base));
    let el = b.find("#acquisition-state");
    assert_eq!(b.text(&el), "active");
    let toggle = b.find("#toggle-acquisition");
    b.click(&toggle);
    // The form posts and the page comes back; the click need not wait for it.
    common::screen::wait_for(
        Duration::from_secs(10),
        "the page to show acquisition paused",
        || {
            b.script(
                "const e = document.querySelector('#acquisition-state'); return e ? e.textContent : '';",
            ) == "paused"
        },
    );
    assert_eq!(p.core("acquisition").unwrap().as_deref(), Some("paused"));
    // The live counters arrive by server-sent events.
    let live = b.find("[data-live='acquisition']");
    common::screen::wait_for(Duration::from_secs(10), "the live counters", || {
        b.text(&live) == "paused"
    });
    b.screenshot(&shots.join("acquisition.png"));
    no_console_errors(&mut b, "acquisition");

    // A campaign created in the browser; a wrong profile is named next to its field.
    b.goto(&format!("{}/", srv.base));
    let layout = "plate,well,treatment,genotype,leaf,position\\nP1,A1,control,Col-0,9,middle\\n";
    let fill = format!(
        "document.querySelector('[name=name]').value = 'from-browser';\
         document.querySelector('[name=layout_csv]').value = '{layout}';\
         document.querySelector('[name=profile_toml]').value = 'focal_px = -3';\
         document.querySelector('#new-campaign').submit(); return true;"
    );
    b.script(&fill);
    let e = b.find("[data-field='profile_toml']");
    assert!(b.text(&e).contains("focal_px"), "{}", b.text(&e));
    // The refused form answers 400, which the console reports; nothing else.
    let logged = b.console();
    assert!(
        logged
            .iter()
            .all(|(level, m)| level != "SEVERE"
                || m.contains("/campaigns?csrf=") && m.contains("400")),
        "{logged:?}"
    );
    b.script(
        "document.querySelector('[name=profile_toml]').value = '';\
         document.querySelector('#new-campaign').submit(); return true;",
    );
    common::screen::wait_for(Duration::from_secs(10), "the new campaign's page", || {
        b.url().ends_with("/campaigns/from-browser")
    });
    no_console_errors(&mut b, "the new campaign");
    drop(b);

    // Tokens: a non-loopback bind without one is refused; with one, requests need it.
    let o = Command::new(env!("CARGO_BIN_EXE_phyllo"))
        .args(["screen", "serve", "--db", &db.url, "--bind", "0.0.0.0:0"])
        .env_remove("PHYLLO_DASHBOARD_OPERATOR_TOKEN")
        .env_remove("PHYLLO_DASHBOARD_VIEWER_TOKEN")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = common::stderr(&o);
    assert!(err.contains("0.0.0.0:0") && err.contains("token"), "{err}");
    let (op, view) = ("operator-secret-0123456789", "viewer-secret-0123456789");
    let guarded = serve(
        &db.url,
        "0.0.0.0:0",
        &[
            ("PHYLLO_DASHBOARD_OPERATOR_TOKEN", op),
            ("PHYLLO_DASHBOARD_VIEWER_TOKEN", view),
        ],
    );
    let g = |path: &str, h: &[(&str, &str)]| get(&format!("{}{path}", guarded.base), h);
    assert_eq!(g("/api/campaigns", &[]).status, 401);
    assert_eq!(
        g(
            "/api/campaigns",
            &[("Authorization", "Bearer wrong-token-0123456789")]
        )
        .status,
        401
    );
    let page = g("/jobs", &[]);
    assert_eq!(page.status, 303);
    assert!(page.header("location").unwrap().starts_with("/login"));
    let viewer = format!("Bearer {view}");
    assert_eq!(
        g("/api/campaigns", &[("Authorization", &viewer)]).status,
        200
    );
    let url = format!("{}/api/acquisition/acquisition/resume", guarded.base);
    let a = http("POST", &url, &[("Authorization", &viewer)], b"");
    assert_eq!(a.status, 403, "a viewer may not resume: {}", a.text());
    let a = http(
        "POST",
        &url,
        &[("Authorization", &format!("Bearer {op}"))],
        b"",
    );
    assert_eq!(a.status, 200, "{}", a.text());
    assert_eq!(p.core("acquisition").unwrap().as_deref(), Some("active"));
    let login = http(
        "POST",
        &format!("{}/login", guarded.base),
        &[("Content-Type", "application/x-www-form-urlencoded")],
        format!("token={view}&next=%2Fnodes").as_bytes(),
    );
    assert_eq!(login.status, 303);
    let cookie = login.header("set-cookie").unwrap().to_string();
    assert!(cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"));
    let c = cookie.split(';').next().unwrap();
    assert_eq!(g("/nodes", &[("Cookie", c)]).status, 200);
    drop(guarded);

    // No page shows a path outside the data root.
    let outside = s(&dir);
    for path in [
        "/",
        "/campaigns/demo",
        "/jobs?state=done",
        "/runtime",
        "/acquisition",
    ] {
        let a = api(path);
        assert_eq!(a.status, 200, "{path}");
        assert!(!a.text().contains(&outside), "{path} shows {outside}");
    }

    // The API fuzzed against its own OpenAPI document (schemathesis): no server error, every
    // answer as documented, bad parameters refused with 4xx. A new campaign's CSV and TOML
    // texts are checked beyond what the schema says, so that operation skips the check that
    // schema-valid data be accepted.
    let st = phyllo_testutil::peer_python()
        .parent()
        .unwrap()
        .join("schemathesis");
    for (select, extra) in [
        ("--exclude-name", None),
        ("--include-name", Some("positive_data_acceptance")),
    ] {
        let mut cmd = Command::new(&st);
        cmd.args([
            "run",
            &format!("{}/api/openapi.json", srv.base),
            "--url",
            &format!("{}/api", srv.base),
            "-H",
            &format!("X-CSRF-Token: {csrf}"),
            "--checks",
            "all",
            "--max-examples",
            "30",
            "--seed",
            "1",
            "--workers",
            "1",
            "--exclude-path",
            "/events",
            select,
            "POST /campaigns",
        ]);
        if let Some(check) = extra {
            cmd.args(["--exclude-checks", check]);
        }
        let o = cmd.output().unwrap_or_else(|e| {
            panic!(
                "run {}: {e} (scripts/peers/setup.sh installs it)",
                st.display()
            )
        });
        assert!(
            o.status.success(),
            "schemathesis found failures:\n{}",
            String::from_utf8_lossy(&o.stdout)
        );
    }

    brapi(&srv.base, &out.join("export"), &p);

    // The database disappears: pages and the API say so, the server keeps running.
    p.block_on(async {
        let admin = phyllo_screen::db::Db::connect(
            &format!("{}/postgres", common::screen::pg_server()),
            false,
            1,
        )
        .await?;
        admin
            .exec("DROP DATABASE phyllo_test_dashboard WITH (FORCE)", &[])
            .await
    })
    .unwrap();
    let a = api("/api/campaigns");
    assert_eq!(a.status, 503, "{}", a.text());
    assert!(a.json()["error"].as_str().unwrap().contains("database"));
    let page = api("/");
    assert_eq!(page.status, 503);
    assert!(page.text().contains("database cannot be reached"));
    assert_eq!(api("/static/dashboard.css").status, 200, "still serving");
    drop(srv);
    drop(p);
    drop(db);
}

/// BrAPI v2 on the campaign: the study, its plants as observation units and their
/// observations equal the export's; every response valid against the BrAPI specification's
/// OpenAPI document (the project's YAML joined by scripts/brapi-spec.py), checked by
/// schemathesis; BrAPI.js, the Breeding API's JavaScript client, reads the same observations.
fn brapi(base: &str, export: &std::path::Path, p: &phyllo_screen::Platform) {
    let api = |path: &str| get(&format!("{base}/brapi/v2{path}"), &[]);
    let info = api("/serverinfo").json();
    let services: Vec<&str> = info["result"]["calls"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["service"].as_str().unwrap())
        .collect();
    assert!(services.contains(&"observations"), "{services:?}");
    let studies = api("/studies").json();
    let names: Vec<&str> = studies["result"]["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["studyDbId"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"demo"), "{names:?}");
    assert_eq!(studies["metadata"]["pagination"]["totalCount"], names.len());
    assert_eq!(api("/studies/demo").json()["result"]["studyName"], "demo");
    // The export's plants, values and growth rates.
    let exported = phyllo::formats::observations::read(&export.join("observations.csv")).unwrap();
    let growth = phyllo::formats::growth::read(&export.join("growth.csv")).unwrap();
    let plants: std::collections::BTreeSet<&str> = exported
        .iter()
        .map(|o| o.plant_id.as_str())
        .filter(|p| !p.is_empty())
        .collect();
    let units = api("/observationunits?studyDbId=demo").json();
    let units = units["result"]["data"].as_array().unwrap();
    assert_eq!(units.len(), plants.len());
    let unit_of: std::collections::HashMap<String, String> = units
        .iter()
        .map(|u| {
            (
                u["observationUnitName"].as_str().unwrap().to_string(),
                u["observationUnitDbId"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let mut expected: Vec<(String, String, String)> = Vec::new();
    for o in exported.iter().filter(|o| o.is_valid()) {
        for (var, v, digits) in [("A2D_mm2", o.a2d_mm2, 4), ("A3D_mm2", o.a3d_mm2, 4)] {
            if let Some(v) = v {
                expected.push((
                    unit_of[&o.plant_id].clone(),
                    var.into(),
                    format!("{v:.digits$}"),
                ));
            }
        }
    }
    for g in &growth {
        for (var, v) in [
            ("RGR_A2D_percent_per_h", g.rgr_a2d_percent_per_h),
            ("RGR_A3D_percent_per_h", g.rgr_a3d_percent_per_h),
        ] {
            if v.is_finite() {
                expected.push((unit_of[&g.plant_id].clone(), var.into(), format!("{v:.4}")));
            }
        }
    }
    expected.sort();
    assert!(expected.len() > 200, "{} observations", expected.len());
    let listed = api("/observations?studyDbId=demo&pageSize=10000").json();
    let mut got: Vec<(String, String, String)> = listed["result"]["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            (
                o["observationUnitDbId"].as_str().unwrap().to_string(),
                o["observationVariableDbId"].as_str().unwrap().to_string(),
                o["value"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    got.sort();
    let differ: Vec<_> = got
        .iter()
        .zip(&expected)
        .filter(|(a, b)| a != b)
        .take(3)
        .collect();
    assert!(
        got == expected,
        "BrAPI observations differ from the export: {} vs {}; first {differ:?}",
        got.len(),
        expected.len()
    );
    // One observation by its id, a unit by its id, a page, filters, errors.
    let first = &listed["result"]["data"][0];
    let one = api(&format!(
        "/observations/{}",
        first["observationDbId"].as_str().unwrap()
    ))
    .json();
    assert_eq!(&one["result"], first);
    let unit = api(&format!(
        "/observationunits/{}",
        units[0]["observationUnitDbId"].as_str().unwrap()
    ))
    .json();
    assert_eq!(&unit["result"], &units[0]);
    let page =
        api("/observations?studyDbId=demo&pageSize=7&page=2&observationVariableDbId=A3D_mm2")
            .json();
    let m = &page["metadata"]["pagination"];
    let n_a3d = expected.iter().filter(|e| e.1 == "A3D_mm2").count();
    assert_eq!(m["totalCount"], n_a3d);
    assert_eq!(m["totalPages"], n_a3d.div_ceil(7));
    assert_eq!(page["result"]["data"].as_array().unwrap().len(), 7);
    assert_eq!(
        api("/observations?seasonDbId=2009").json()["result"]["data"],
        json!([])
    );
    for (path, code) in [
        ("/observations?page=-1", 400),
        ("/observations?pageSize=0", 400),
        ("/studies?active=perhaps", 400),
        ("/studies/nope", 404),
        ("/observationunits/0", 404),
        ("/observations/9-A3D_mm2-77", 404),
        ("/observations/x", 404),
        ("/variables/height", 404),
    ] {
        let a = api(path);
        assert_eq!(a.status, code, "{path}");
        assert!(
            a.json().as_str().unwrap().starts_with("ERROR - "),
            "{path}: {}",
            a.text()
        );
    }
    assert_eq!(
        api("/variables").json()["result"]["data"]
            .as_array()
            .unwrap()
            .len(),
        6
    );

    // Every response against the BrAPI specification. Its GET /observationunits/{id} lists
    // no 404 (every other single-item GET does), so that operation is checked without the
    // documented-status check; an unknown unit is still 404.
    let spec = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/brapi/brapi-v2-subset.json");
    let st = phyllo_testutil::peer_python()
        .parent()
        .unwrap()
        .join("schemathesis");
    let all = "not_a_server_error,status_code_conformance,content_type_conformance,\
               response_schema_conformance";
    let unit_checks = "not_a_server_error,content_type_conformance,response_schema_conformance";
    for (select, checks) in [("--exclude-path", all), ("--include-path", unit_checks)] {
        let o = Command::new(&st)
            .args([
                "run",
                &s(&spec),
                "--url",
                &format!("{base}/brapi/v2"),
                "--checks",
                checks,
                "--max-examples",
                "25",
                "--seed",
                "1",
                "--workers",
                "1",
                select,
                "/observationunits/{observationUnitDbId}",
            ])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "BrAPI responses fail the specification:\n{}",
            String::from_utf8_lossy(&o.stdout)
        );
    }

    // BrAPI.js reads the same units and observations, 97 per page.
    let client = phyllo_testutil::brapi_client_modules();
    let o = Command::new("node")
        .arg(phyllo_testutil::peer_script("brapi_read.js"))
        .args([&format!("{base}/brapi/v2"), "demo", "97"])
        .env("NODE_PATH", &client)
        .output()
        .unwrap_or_else(|e| panic!("run node: {e} (scripts/peers/brapi-client.sh needs it)"));
    assert!(
        o.status.success(),
        "BrAPI.js failed (scripts/peers/brapi-client.sh installs it into {}):\n{}",
        client.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let read: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(read["units"].as_array().unwrap().len(), plants.len());
    let mut by_client: Vec<(String, String, String)> = read["observations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t[0].as_str().unwrap().to_string(),
                t[1].as_str().unwrap().to_string(),
                t[2].as_str().unwrap().to_string(),
            )
        })
        .collect();
    by_client.sort();
    assert!(by_client == expected, "BrAPI.js read other observations");

    // The server keeps a campaign's measurements between requests; a re-measured disc is
    // seen at the next one.
    let unit = &expected[0].0;
    let path = format!("/observations?observationUnitDbId={unit}&observationVariableDbId=A3D_mm2");
    let before = api(&path).json()["result"]["data"][0]["value"]
        .as_str()
        .unwrap()
        .parse::<f64>()
        .unwrap();
    p.block_on(p.db().exec(
        "UPDATE plant_observation SET a3d_mm2 = a3d_mm2 + 1.0 WHERE id = (SELECT MIN(po.id) FROM \
         plant_observation po JOIN observation o ON o.id = po.observation_id \
         WHERE po.plant_id = $1 AND po.a3d_mm2 IS NOT NULL AND o.status = 'measured')",
        &[unit.parse::<i64>().unwrap().into()],
    ))
    .unwrap();
    let after = api(&path).json()["result"]["data"][0]["value"]
        .as_str()
        .unwrap()
        .parse::<f64>()
        .unwrap();
    assert!((after - before - 1.0).abs() < 1e-3, "{before} → {after}");
}
