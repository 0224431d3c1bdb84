//! The screening platform end to end, each test on SQLite and on PostgreSQL: a campaign run by
//! workers gives what `phyllo discs` gives on the same captures; a paused worker's late write
//! is rejected; operators' retry and cancel; watchdog warnings by e-mail and webhook; and bad
//! input that is refused with a clear error and changes nothing.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::time::Duration;

use phyllo_screen::blob::{BlobStore, sha256_hex};
use phyllo_screen::s3::S3Store;
use std::process::Command;

mod common;
use common::screen::{
    Backend, S3Server, TestDb, assert_same_files, discs_reference, signal, wait_child, wait_for,
};
use common::wells::{self, HALF};
use common::{ok, s, scratch, stderr};

/// Short leases so that the tests need not wait a minute for a lost one.
const SETTINGS: &str = "lease_s = 0.6\nbackoff_s = 0.05\n";

fn stdout_json(o: &std::process::Output) -> serde_json::Value {
    ok(o);
    serde_json::from_slice(&o.stdout).unwrap()
}

fn campaign_equals_discs(backend: Backend, name: &str, s3: Option<&S3Server>) {
    let dir = scratch(name);
    let rendered = wells::campaign(&dir, HALF, 1, 3);
    let reference = discs_reference(&dir, true);
    let mut db = TestDb::fresh(backend, name, &dir, false);
    if let Some(server) = s3 {
        db.location = format!("s3://phyllo-test/{name}");
        db.env = server.env();
    }
    db.init(SETTINGS);
    let create = |name: &str| {
        db.cmd(&[
            "campaign",
            "create",
            "--name",
            name,
            "--layout",
            &s(&dir.join("layout.csv")),
            "--config",
            &s(&dir.join("discs.toml")),
        ])
    };
    let created = stdout_json(&create("c1"));
    assert_eq!(created["campaign"], "c1");
    let sub = stdout_json(&db.cmd(&["submit", "--campaign", "c1", &s(&dir.join("captures.csv"))]));
    assert_eq!(
        sub["observations"].as_u64(),
        Some(rendered.observations as u64)
    );
    // A second submission of the same table adds nothing.
    let again =
        stdout_json(&db.cmd(&["submit", "--campaign", "c1", &s(&dir.join("captures.csv"))]));
    assert_eq!(again["observations"].as_u64(), Some(0));
    assert_eq!(
        again["duplicates"].as_u64(),
        Some(rendered.observations as u64)
    );
    // Two workers, one running two jobs at a time.
    let mut w1 = db.spawn(
        "worker",
        &["--jobs", "2", "--exit-when-idle", "--node", "n1"],
        "w1.log",
    );
    let mut w2 = db.spawn("worker", &["--exit-when-idle", "--node", "n2"], "w2.log");
    for (w, n) in [(&mut w1, "w1.log"), (&mut w2, "w2.log")] {
        let st = wait_child(w, Duration::from_secs(120), "a worker");
        assert!(
            st.success(),
            "{}",
            std::fs::read_to_string(dir.join(n)).unwrap()
        );
    }
    let out = dir.join("export");
    ok(&db.cmd(&["export", "--campaign", "c1", "-o", &s(&out)]));
    assert_same_files(&reference, &out);
    // Status: every job finished, the observation of the empty well INVALID.
    let st = stdout_json(&db.cmd(&["status", "--campaign", "c1"]));
    let jobs = st["jobs"].as_array().unwrap();
    let count = |t: &str, state: &str| {
        jobs.iter()
            .find(|j| j["job_type"] == t && j["state"] == state)
            .map_or(0, |j| j["count"].as_i64().unwrap())
    };
    let n = rendered.observations as i64;
    assert_eq!(count("register", "done"), n);
    assert_eq!(count("segment", "invalid"), 1);
    assert_eq!(count("segment", "done"), n - 1);
    assert_eq!(count("reconstruct", "done"), n - 1);
    assert_eq!(count("statistics", "done"), 3);
    // RGR: each of the 6 plants, for its second and third observation.
    assert_eq!(count("rgr", "done"), 12);
    assert!(st["backlog"].as_array().unwrap().is_empty(), "{st}");
    // Every result carries the campaign's profile hash; the crops are stored by content and
    // are the bytes `phyllo discs --crops` writes.
    let p = db.open();
    let profile_hash = p
        .block_on(phyllo_screen::campaign::find(p.db(), "c1"))
        .unwrap()
        .profile_hash;
    let other = db.count(
        &p,
        "SELECT COUNT(*) FROM result WHERE config_hash <> $1",
        &[profile_hash.as_str().into()],
    );
    assert_eq!(other, 0, "results without the campaign's config hash");
    let crops = p
        .block_on(p.db().rows(
            "SELECT o.capture, pl.plant_key, po.crop_blob FROM plant_observation po \
             JOIN observation o ON o.id = po.observation_id JOIN plant pl ON pl.id = po.plant_id",
            &[],
        ))
        .unwrap();
    assert_eq!(crops.len(), (n - 1) as usize);
    for r in &crops {
        let file = format!("{}_{}.png", r.s(0), r.s(1).replace(':', "-"));
        let expected = std::fs::read(reference.join("crops").join(&file)).unwrap();
        let stored = p.store().get(&r.s(2)).unwrap();
        assert!(
            stored == expected,
            "crop {file} differs from phyllo discs --crops"
        );
        assert_eq!(sha256_hex(&stored), r.s(2));
    }
    // A second campaign with the same profile stores it once (by hash); results of both
    // trace to the same configuration.
    stdout_json(&create("c2"));
    let configs = db.count(
        &p,
        "SELECT COUNT(*) FROM config WHERE scope = 'profile'",
        &[],
    );
    assert_eq!(configs, 1);
    if s3.is_some() {
        assert!(
            !db.data.exists(),
            "an S3 campaign wrote into a local data root"
        );
        assert!(p.store().describe().starts_with("s3://phyllo-test/"));
    }
}

#[test]
fn sqlite_campaign_equals_phyllo_discs() {
    campaign_equals_discs(Backend::Sqlite, "screen_equal_sqlite", None);
}

#[test]
fn postgres_campaign_equals_phyllo_discs() {
    campaign_equals_discs(Backend::Postgres, "screen_equal_pg", None);
}

/// Nodes that share no filesystem: the blobs in an S3-compatible bucket (moto on loopback),
/// the campaign still equal to `phyllo discs`; a changed object is caught by its hash; a
/// bucket that does not exist is refused at `init`.
#[test]
fn postgres_campaign_with_blobs_in_s3_equals_phyllo_discs() {
    let dir = scratch("screen_s3_server");
    let server = S3Server::start("phyllo-test", &dir.join("moto.log"));
    campaign_equals_discs(Backend::Postgres, "screen_s3_pg", Some(&server));
    // An object changed behind phyllo's back.
    let options: Vec<(String, String)> = server
        .env()
        .into_iter()
        .map(|(k, v)| (k.to_lowercase(), v))
        .collect();
    let options: Vec<(&str, &str)> = options
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    let store = S3Store::open_with("s3://phyllo-test/screen_s3_check", &options).unwrap();
    let hash = store.put(b"a leaf disc crop").unwrap();
    assert!(store.contains(&hash));
    assert_eq!(store.get(&hash).unwrap(), b"a leaf disc crop");
    let other = store.put(b"another crop").unwrap();
    let changed = Command::new(phyllo_testutil::peer_python())
        .args([
            "-c",
            &format!(
                "import boto3; boto3.client('s3', endpoint_url='{}', region_name='us-east-1',                  aws_access_key_id='phyllo', aws_secret_access_key='phyllo-secret')                 .put_object(Bucket='phyllo-test', Key='screen_s3_check/objects/{}/{}', Body=b'changed')",
                server.endpoint,
                &hash[..2],
                &hash[2..]
            ),
        ])
        .output()
        .unwrap();
    assert!(
        changed.status.success(),
        "{}",
        String::from_utf8_lossy(&changed.stderr)
    );
    let e = store.get(&hash).unwrap_err();
    assert!(e.to_string().contains("corrupt"), "{e}");
    assert_eq!(store.get(&other).unwrap(), b"another crop");
    let missing = store.get(&sha256_hex(b"never stored")).unwrap_err();
    assert!(
        format!("{missing:#}").contains("screen_s3_check/objects/"),
        "{missing}"
    );
    // A bucket that does not exist: init fails, naming it, and creates nothing.
    let mut db = TestDb::fresh(Backend::Sqlite, "screen_s3_nobucket", &dir, false);
    db.location = "s3://no-such-bucket/x".into();
    db.env = server.env();
    let out = db.run(&["screen", "init", "--db", &db.url, "--data", &db.location]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("s3://no-such-bucket/x"),
        "{}",
        stderr(&out)
    );
    assert!(!std::path::Path::new(db.url.trim_start_matches("sqlite://")).exists());
}

/// A worker paused (SIGSTOP) past its lease loses its job to the watchdog and another worker;
/// resumed, its late result is rejected and logged, and the job's one result is the second
/// attempt's.
fn paused_worker(backend: Backend, name: &str) {
    let dir = scratch(name);
    let db = TestDb::fresh(backend, name, &dir, false);
    db.init(SETTINGS);
    let p = db.open();
    // One CPU-bound job of about a second.
    p.block_on(async {
        let mut tx = p.db().begin().await?;
        phyllo_screen::queue::insert(
            &mut tx,
            &phyllo_screen::queue::NewJob {
                campaign_id: None,
                observation_id: None,
                job_type: "cpubound".into(),
                priority: 0,
                dedupe_key: Some("paused".into()),
                input: serde_json::json!({ "rounds": 1500 }),
                config_hash: None,
                max_attempts: 3,
            },
        )
        .await?;
        tx.commit().await
    })
    .unwrap();
    let mut a = db.spawn("worker", &["--node", "paused", "--exit-when-idle"], "a.log");
    wait_for(Duration::from_secs(30), "the job to be claimed", || {
        db.count(
            &p,
            "SELECT COUNT(*) FROM job WHERE state = 'running' AND owner = 'paused'",
            &[],
        ) == 1
    });
    signal(&a, "STOP");
    // Past the lease: the watchdog re-queues the job.
    std::thread::sleep(Duration::from_millis(900));
    let tick = stdout_json(&db.cmd(&["watchdog", "--once"]));
    assert_eq!(tick["rescued"].as_array().unwrap().len(), 1, "{tick}");
    let mut b = db.spawn("worker", &["--node", "second", "--exit-when-idle"], "b.log");
    assert!(wait_child(&mut b, Duration::from_secs(60), "the second worker").success());
    signal(&a, "CONT");
    assert!(wait_child(&mut a, Duration::from_secs(60), "the paused worker").success());
    let attempt = db.count(
        &p,
        "SELECT attempt FROM job WHERE dedupe_key = 'paused' AND state = 'done'",
        &[],
    );
    assert_eq!(attempt, 2);
    assert_eq!(db.count(&p, "SELECT COUNT(*) FROM result", &[]), 1);
    let owner = db.count(
        &p,
        "SELECT COUNT(*) FROM job j JOIN result r ON r.job_id = j.id WHERE j.dedupe_key = 'paused'",
        &[],
    );
    assert_eq!(owner, 1);
    let rejected = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE source = 'paused' AND message LIKE '%attempt 1%discarded%'",
        &[],
    );
    assert_eq!(rejected, 1, "the late write was not logged as rejected");
    let a_log = std::fs::read_to_string(dir.join("a.log")).unwrap();
    assert!(a_log.contains("discarded"), "{a_log}");
}

#[test]
fn sqlite_paused_worker_has_its_late_write_rejected() {
    paused_worker(Backend::Sqlite, "screen_paused_sqlite");
}

#[test]
fn postgres_paused_worker_has_its_late_write_rejected() {
    paused_worker(Backend::Postgres, "screen_paused_pg");
}

/// The heartbeat follows the job's progress hook: a job that keeps reporting progress keeps
/// its lease however long it runs; a job silent for `stall_s` (hung) stops being renewed, the
/// watchdog re-queues it, another slot reruns it, and the hung attempt's late write is
/// rejected when it wakes.
fn hung_job(backend: Backend, name: &str) {
    let dir = scratch(name);
    let db = TestDb::fresh(backend, name, &dir, false);
    db.init(
        "lease_s = 1
stall_s = 0.3
backoff_s = 0.01
",
    );
    let p = db.open();
    let job = |key: &str, input: serde_json::Value| phyllo_screen::queue::NewJob {
        campaign_id: None,
        observation_id: None,
        job_type: "cpubound".into(),
        priority: if key == "busy" { 1 } else { 0 },
        dedupe_key: Some(key.into()),
        input,
        config_hash: None,
        max_attempts: 3,
    };
    p.block_on(async {
        let mut tx = p.db().begin().await?;
        // Several leases long, reporting progress every round.
        phyllo_screen::queue::insert(
            &mut tx,
            &job("busy", serde_json::json!({ "rounds": 60000 })),
        )
        .await?;
        // Hangs on its first attempt for four leases, silent.
        phyllo_screen::queue::insert(
            &mut tx,
            &job(
                "hung",
                serde_json::json!({ "rounds": 10, "stall_attempts": 1, "stall_for_s": 4 }),
            ),
        )
        .await?;
        tx.commit().await
    })
    .unwrap();
    let mut watchdog = db.spawn("watchdog", &["--interval-s", "0.1"], "watchdog.log");
    let mut w = db.spawn(
        "worker",
        &["--node", "w", "--jobs", "2", "--exit-when-idle"],
        "w.log",
    );
    assert!(wait_child(&mut w, Duration::from_secs(60), "the worker").success());
    signal(&watchdog, "TERM");
    assert!(wait_child(&mut watchdog, Duration::from_secs(30), "the watchdog").success());
    let row = |key: &str| {
        let r = p
            .block_on(p.db().rows(
                "SELECT state, attempt, rescues FROM job WHERE dedupe_key = $1",
                &[key.into()],
            ))
            .unwrap();
        (r[0].s(0), r[0].i(1), r[0].i(2))
    };
    let busy = row("busy");
    assert_eq!(
        busy,
        ("done".to_string(), 1, 0),
        "the busy job lost its lease"
    );
    let busy_us = db.count(
        &p,
        "SELECT finished_us - started_us FROM job WHERE dedupe_key = 'busy'",
        &[],
    );
    assert!(
        busy_us > 1_200_000,
        "the busy job ran only {busy_us} µs, not past its first lease"
    );
    let hung = row("hung");
    assert_eq!(
        hung,
        ("done".to_string(), 2, 1),
        "the hung job was not rescued once"
    );
    assert_eq!(db.count(&p, "SELECT COUNT(*) FROM result", &[]), 2);
    let silent = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE message LIKE '%attempt 1: no progress for%'",
        &[],
    );
    assert_eq!(silent, 1, "the hang was not logged once");
    let rejected = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE source = 'w' AND message LIKE '%attempt 1%discarded%'",
        &[],
    );
    assert_eq!(
        rejected, 1,
        "the hung attempt's late write was not rejected"
    );
}

#[test]
fn sqlite_hung_job_loses_its_lease_a_busy_one_keeps_it() {
    hung_job(Backend::Sqlite, "screen_hung_sqlite");
}

#[test]
fn postgres_hung_job_loses_its_lease_a_busy_one_keeps_it() {
    hung_job(Backend::Postgres, "screen_hung_pg");
}

/// Operators' retry and cancel, and a job type that keeps failing: retried with backoff,
/// then dead, then back by `retry`.
fn retry_and_cancel(backend: Backend, name: &str) {
    let dir = scratch(name);
    let db = TestDb::fresh(backend, name, &dir, false);
    db.init("lease_s = 5\nbackoff_s = 0.01\nmax_attempts = 3\n");
    let p = db.open();
    let ids: Vec<i64> = p
        .block_on(async {
            let mut tx = p.db().begin().await?;
            let mut ids = Vec::new();
            for k in 0..3 {
                let id = phyllo_screen::queue::insert(
                    &mut tx,
                    &phyllo_screen::queue::NewJob {
                        campaign_id: None,
                        observation_id: None,
                        job_type: "empty".into(),
                        priority: 0,
                        dedupe_key: Some(format!("op{k}")),
                        // The first fails every attempt.
                        input: serde_json::json!({ "fail_attempts": if k == 0 { 99 } else { 0 } }),
                        config_hash: None,
                        max_attempts: 3,
                    },
                )
                .await?;
                ids.push(id.unwrap());
            }
            tx.commit().await?;
            Ok::<_, phyllo_screen::ScreenError>(ids)
        })
        .unwrap();
    let cancelled = stdout_json(&db.cmd(&["cancel", &ids[2].to_string()]));
    assert_eq!(cancelled["cancelled"], serde_json::json!([ids[2]]));
    let mut w = db.spawn("worker", &["--exit-when-idle"], "w.log");
    assert!(wait_child(&mut w, Duration::from_secs(60), "the worker").success());
    let state = |id: i64| {
        p.block_on(p.db().rows(
            "SELECT state, failures FROM job WHERE id = $1",
            &[id.into()],
        ))
        .unwrap()[0]
            .clone()
    };
    assert_eq!(state(ids[0]).s(0), "dead");
    assert_eq!(state(ids[0]).i(1), 3);
    assert_eq!(state(ids[1]).s(0), "done");
    assert_eq!(state(ids[2]).s(0), "cancelled");
    let errors = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE level = 'error' AND job_id = $1",
        &[ids[0].into()],
    );
    assert_eq!(errors, 3);
    // A finished job cannot be cancelled; dead and cancelled ones can be retried.
    let o = stdout_json(&db.cmd(&["cancel", &ids[1].to_string()]));
    assert_eq!(o["unchanged"], serde_json::json!([ids[1]]));
    let o = stdout_json(&db.cmd(&["retry", &ids[0].to_string(), &ids[2].to_string()]));
    assert_eq!(o["re-queued"], serde_json::json!([ids[0], ids[2]]));
    assert_eq!(state(ids[0]).s(0), "new");
    assert_eq!(state(ids[0]).i(1), 0);
    let o = db.cmd(&["retry", "999999"]);
    assert_eq!(stdout_json(&o)["unchanged"], serde_json::json!([999_999]));
}

#[test]
fn sqlite_retry_cancel_and_dead_jobs() {
    retry_and_cancel(Backend::Sqlite, "screen_retry_sqlite");
}

#[test]
fn postgres_retry_cancel_and_dead_jobs() {
    retry_and_cancel(Backend::Postgres, "screen_retry_pg");
}

/// A one-connection SMTP sink: answers a client's commands, returns the message text.
fn smtp_sink(listener: TcpListener) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(20)))
            .unwrap();
        let mut w = stream.try_clone().unwrap();
        let mut r = BufReader::new(stream);
        w.write_all(b"220 sink ESMTP\r\n").unwrap();
        let mut text = String::new();
        let mut in_data = false;
        let mut line = String::new();
        loop {
            line.clear();
            if r.read_line(&mut line).unwrap() == 0 {
                break;
            }
            if in_data {
                if line == ".\r\n" {
                    in_data = false;
                    w.write_all(b"250 queued\r\n").unwrap();
                } else {
                    text.push_str(&line);
                }
                continue;
            }
            let cmd = line.to_ascii_uppercase();
            if cmd.starts_with("DATA") {
                in_data = true;
                w.write_all(b"354 go ahead\r\n").unwrap();
            } else if cmd.starts_with("QUIT") {
                w.write_all(b"221 bye\r\n").unwrap();
                break;
            } else {
                text.push_str(&line);
                w.write_all(b"250 ok\r\n").unwrap();
            }
        }
        text
    })
}

/// A one-request HTTP sink: returns the request.
fn http_sink(listener: TcpListener) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(20)))
            .unwrap();
        let mut buf = Vec::new();
        let mut chunk = [0u8; 4096];
        loop {
            let n = stream.read(&mut chunk).unwrap();
            buf.extend_from_slice(&chunk[..n]);
            let text = String::from_utf8_lossy(&buf).into_owned();
            if let Some(head_end) = text.find("\r\n\r\n") {
                let len: usize = text[..head_end]
                    .lines()
                    .find_map(|l| {
                        l.to_ascii_lowercase()
                            .strip_prefix("content-length:")
                            .map(|v| v.trim().parse().unwrap())
                    })
                    .unwrap_or(0);
                if buf.len() >= head_end + 4 + len {
                    break;
                }
            }
            if n == 0 {
                break;
            }
        }
        stream
            .write_all(b"HTTP/1.1 204 No Content\r\nContent-Length: 0\r\n\r\n")
            .unwrap();
        String::from_utf8_lossy(&buf).into_owned()
    })
}

/// The watchdog's warnings (a backlog, a silent node) reach the logging table, stderr, an
/// SMTP server and a webhook, once per condition.
fn watchdog_warns(backend: Backend, name: &str) {
    let dir = scratch(name);
    let db = TestDb::fresh(backend, name, &dir, false);
    let smtp = TcpListener::bind("127.0.0.1:0").unwrap();
    let http = TcpListener::bind("127.0.0.1:0").unwrap();
    let settings = format!(
        "backlog_warn = 2\nheartbeat_warn_s = 0.5\nnotify_smtp = \"{}\"\nnotify_from = \"screen@lab\"\n\
         notify_to = \"curator@lab\"\nnotify_webhook = \"http://{}/hook\"\n",
        smtp.local_addr().unwrap(),
        http.local_addr().unwrap()
    );
    let (mail, hook) = (smtp_sink(smtp), http_sink(http));
    db.init(&settings);
    let p = db.open();
    p.block_on(async {
        let mut tx = p.db().begin().await?;
        for k in 0..3 {
            phyllo_screen::queue::insert(
                &mut tx,
                &phyllo_screen::queue::NewJob {
                    campaign_id: None,
                    observation_id: None,
                    job_type: "empty".into(),
                    priority: 0,
                    dedupe_key: Some(format!("b{k}")),
                    input: serde_json::json!({}),
                    config_hash: None,
                    max_attempts: 3,
                },
            )
            .await?;
        }
        // A node that registered and fell silent.
        tx.exec(
            "INSERT INTO nodes (name, host, pid, state, started_us, heartbeat_us, jobs_done) \
             VALUES ('silent', 'h', 1, 'running', 0, 0, 0)",
            &[],
        )
        .await?;
        tx.commit().await
    })
    .unwrap();
    let o = db.cmd(&["watchdog", "--once"]);
    let tick = stdout_json(&o);
    let warnings = tick["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 2, "{tick}");
    let err = stderr(&o);
    assert!(
        err.contains("backlog: 3 jobs of type empty") && err.contains("node silent"),
        "{err}"
    );
    let mail = mail.join().unwrap();
    assert!(
        mail.contains("MAIL FROM:<screen@lab>") && mail.contains("RCPT TO:<curator@lab>"),
        "{mail}"
    );
    assert!(mail.contains("backlog: 3 jobs of type empty"), "{mail}");
    let hook = hook.join().unwrap();
    assert!(hook.starts_with("POST /hook HTTP/1.1"), "{hook}");
    let body: serde_json::Value =
        serde_json::from_str(hook.split("\r\n\r\n").nth(1).unwrap()).unwrap();
    assert_eq!(body["warnings"].as_array().unwrap().len(), 2);
    // The same conditions a round later: still reported, not logged or sent again (the sinks
    // are gone, so a send would be logged as an error).
    let tick = stdout_json(&db.cmd(&["watchdog", "--once"]));
    assert_eq!(tick["warnings"].as_array().unwrap().len(), 1, "{tick}");
    let logged = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE source = 'watchdog'",
        &[],
    );
    assert_eq!(logged, 2);
    let node = p
        .block_on(
            p.db()
                .rows("SELECT state FROM nodes WHERE name = 'silent'", &[]),
        )
        .unwrap();
    assert_eq!(node[0].s(0), "lost");
}

#[test]
fn sqlite_watchdog_warns_by_mail_and_webhook() {
    watchdog_warns(Backend::Sqlite, "screen_warn_sqlite");
}

#[test]
fn postgres_watchdog_warns_by_mail_and_webhook() {
    watchdog_warns(Backend::Postgres, "screen_warn_pg");
}

/// Bad input: a clear error naming what is wrong, and nothing changed.
fn bad_input(backend: Backend, name: &str) {
    let dir = scratch(name);
    wells::campaign(&dir, HALF, 1, 1);
    let db = TestDb::fresh(backend, name, &dir, false);
    // Before init: no schema.
    let o = db.cmd(&["status"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("phyllo screen init"), "{e}");
    db.init(SETTINGS);
    let layout = s(&dir.join("layout.csv"));
    let profile = s(&dir.join("discs.toml"));
    ok(&db.cmd(&[
        "campaign", "create", "--name", "c1", "--layout", &layout, "--config", &profile,
    ]));
    let p = db.open();
    let snapshot = || {
        [
            "SELECT COUNT(*) FROM campaign",
            "SELECT COUNT(*) FROM observation",
            "SELECT COUNT(*) FROM job",
            "SELECT COUNT(*) FROM rules",
            "SELECT COUNT(*) FROM config",
        ]
        .map(|q| db.count(&p, q, &[]))
    };
    let before = snapshot();
    let refused = |args: &[&str], needles: &[&str]| {
        let o = db.cmd(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let e = stderr(&o);
        for n in needles {
            assert!(e.contains(n), "{args:?}: {n:?} not in: {e}");
        }
        assert!(!e.contains("panicked"), "{e}");
        assert_eq!(snapshot(), before, "{args:?} changed the database");
    };
    // A name that exists.
    refused(
        &[
            "campaign", "create", "--name", "c1", "--layout", &layout, "--config", &profile,
        ],
        &["c1", "exists"],
    );
    // A config value outside its specification.
    let bad_profile = dir.join("bad.toml");
    std::fs::write(
        &bad_profile,
        format!(
            "{}rgr_running_mean_h = -3\n",
            HALF.profile().replace("rgr_running_mean_h = 0\n", "")
        ),
    )
    .unwrap();
    refused(
        &[
            "campaign",
            "create",
            "--name",
            "c2",
            "--layout",
            &layout,
            "--config",
            &s(&bad_profile),
        ],
        &["bad.toml", "rgr_running_mean_h", "-3"],
    );
    // Rules naming an unknown job type, and an unknown code rule.
    let rules = dir.join("rules.toml");
    std::fs::write(
        &rules,
        "[[rule]]\non = \"register\"\nstate = \"done\"\ncreate = \"segmnet\"\n",
    )
    .unwrap();
    refused(
        &[
            "campaign",
            "create",
            "--name",
            "c2",
            "--layout",
            &layout,
            "--rules",
            &s(&rules),
        ],
        &["rules.toml", "segmnet"],
    );
    std::fs::write(
        &rules,
        "[[rule]]\non = \"reconstruct\"\nstate = \"done\"\ncode = \"cycle_stats\"\n",
    )
    .unwrap();
    refused(
        &[
            "campaign",
            "create",
            "--name",
            "c2",
            "--layout",
            &layout,
            "--rules",
            &s(&rules),
        ],
        &["rules.toml", "cycle_stats"],
    );
    // A captures row whose image is missing (the second of two rows: nothing is stored).
    let caps = std::fs::read_to_string(dir.join("captures.csv")).unwrap();
    let mut lines: Vec<String> = caps.lines().take(3).map(String::from).collect();
    lines[2] = lines[2].replace("w1_t0_2.png", "missing_2.png");
    std::fs::write(dir.join("bad_captures.csv"), lines.join("\n") + "\n").unwrap();
    refused(
        &[
            "submit",
            "--campaign",
            "c1",
            &s(&dir.join("bad_captures.csv")),
        ],
        &["missing_2.png", "line 3"],
    );
    // A captures row of a well not in the layout.
    std::fs::write(
        dir.join("bad_well.csv"),
        format!("{}\n{}\n", lines[0], lines[1].replace("P1,A0", "P9,A0")),
    )
    .unwrap();
    refused(
        &["submit", "--campaign", "c1", &s(&dir.join("bad_well.csv"))],
        &["P9", "A0"],
    );
    // An unknown campaign, an unknown job type for a worker.
    refused(
        &[
            "submit",
            "--campaign",
            "nope",
            &s(&dir.join("captures.csv")),
        ],
        &["nope"],
    );
    refused(&["worker", "--types", "segmnet"], &["segmnet"]);
    // A database whose schema is newer than this binary.
    p.block_on(p.db().exec(
        "INSERT INTO schema_version (version, applied_us) VALUES (99, 0)",
        &[],
    ))
    .unwrap();
    let o = db.cmd(&["status"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("99") && e.contains("newer"), "{e}");
    // An unreachable database.
    let unreachable = match backend {
        Backend::Sqlite => format!("sqlite://{}", dir.join("no/such/dir/x.db").display()),
        Backend::Postgres => "postgres://postgres@127.0.0.1:1/x".to_string(),
    };
    let o = common::phyllo(&["screen", "status", "--db", &unreachable]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("cannot connect") && e.contains(&unreachable),
        "{e}"
    );
    let o = common::phyllo(&["screen", "status", "--db", "mysql://x"]);
    assert!(
        stderr(&o).contains("sqlite://PATH or postgres://"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn sqlite_bad_input_changes_nothing() {
    bad_input(Backend::Sqlite, "screen_bad_sqlite");
}

#[test]
fn postgres_bad_input_changes_nothing() {
    bad_input(Backend::Postgres, "screen_bad_pg");
}

/// Several nodes on one machine: `phyllo bench screen --netns` runs each worker in a network
/// namespace of its own that reaches PostgreSQL over a veth link; every job is done once and
/// the namespaces are gone afterwards. Needs root (CI runs as root); skipped, saying so,
/// without it.
#[test]
#[allow(clippy::print_stderr, reason = "says why the test is skipped")]
fn postgres_workers_in_network_namespaces_drain_the_queue() {
    let uid = Command::new("id").arg("-u").output().unwrap();
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        eprintln!("skipped: network namespaces need root");
        return;
    }
    let dir = scratch("screen_netns");
    let db = TestDb::fresh(Backend::Postgres, "screen_netns", &dir, false);
    db.init(SETTINGS);
    let out = db.run(&[
        "--json",
        "bench",
        "screen",
        "--db",
        &db.url,
        "--type",
        "empty",
        "--jobs",
        "60",
        "--workers",
        "2",
        "--netns",
    ]);
    ok(&out);
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(line["netns"], true, "{line}");
    assert_eq!(line["jobs"], 60, "{line}");
    assert_eq!(line["workers"], 2, "{line}");
    let p = db.open();
    let done = db.count(
        &p,
        "SELECT COUNT(*) FROM job WHERE job_type = 'empty' AND state = 'done' AND attempt = 1",
        &[],
    );
    assert_eq!(done, 60, "every job done once");
    let nodes = db.count(
        &p,
        "SELECT COUNT(*) FROM nodes WHERE name LIKE 'bench-empty-2-%' AND jobs_done > 0",
        &[],
    );
    assert_eq!(nodes, 2, "both nodes worked");
    let left = Command::new("ip").args(["netns", "list"]).output().unwrap();
    assert!(
        !String::from_utf8_lossy(&left.stdout).contains("phyllo-node-"),
        "namespaces left behind"
    );
}
