//! Crash tests of the screening platform, each on SQLite and on PostgreSQL: workers killed
//! with SIGKILL mid-job 500 times lose no observation and duplicate no result; the workers and
//! the watchdog killed and restarted three times during a 1000-observation campaign give
//! results byte-identical to an uninterrupted run; and (PostgreSQL) the database server
//! restarted during a run leaves no job stranded. Each prints its counts.

#![allow(
    clippy::unwrap_used,
    clippy::print_stderr,
    reason = "test code: a failed unwrap is a failed test; the counts go to the test's output"
)]

use std::time::{Duration, Instant};

mod common;
use common::screen::{
    Backend, Proc, TestDb, assert_same_files, discs_reference, results_dump, signal, wait_child,
    wait_for,
};
use common::wells::{self, HALF};
use common::{ok, s, scratch};

/// A seeded xorshift: the kill times of a run are reproducible.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0 % n
    }
}

/// A rendered campaign created and submitted in `db`.
fn submitted(db: &TestDb, plates: usize, cycles: usize) -> usize {
    let r = wells::campaign(&db.dir, HALF, plates, cycles);
    ok(&db.cmd(&[
        "campaign",
        "create",
        "--name",
        "c",
        "--layout",
        &s(&db.dir.join("layout.csv")),
        "--config",
        &s(&db.dir.join("discs.toml")),
    ]));
    ok(&db.cmd(&[
        "submit",
        "--campaign",
        "c",
        &s(&db.dir.join("captures.csv")),
    ]));
    r.observations
}

/// Asserts the end state of a finished campaign: every observation measured or INVALID, every
/// job done or INVALID, one result per finished job; returns (rescued, rejected) from the log.
fn assert_complete(db: &TestDb, observations: usize) -> (i64, i64) {
    let p = db.open();
    let finished = db.count(
        &p,
        "SELECT COUNT(*) FROM observation WHERE status IN ('measured', 'invalid')",
        &[],
    );
    assert_eq!(finished, observations as i64, "observations lost");
    let unfinished = p
        .block_on(p.db().rows(
            "SELECT id, job_type, state, error FROM job WHERE state NOT IN ('done', 'invalid')",
            &[],
        ))
        .unwrap();
    assert!(
        unfinished.is_empty(),
        "{} jobs unfinished, first {:?}",
        unfinished.len(),
        unfinished[0]
    );
    let jobs = db.count(&p, "SELECT COUNT(*) FROM job", &[]);
    let results = db.count(&p, "SELECT COUNT(*) FROM result", &[]);
    assert_eq!(
        results, jobs,
        "results and finished jobs differ (a duplicate or a lost result)"
    );
    let per_step = db.count(
        &p,
        "SELECT COUNT(*) FROM (SELECT observation_id, job_type FROM job WHERE observation_id IS NOT NULL \
         AND job_type IN ('register', 'segment', 'reconstruct') GROUP BY observation_id, job_type HAVING COUNT(*) > 1) d",
        &[],
    );
    assert_eq!(per_step, 0, "an observation has a step twice");
    let rescued = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE message LIKE '%lease expired, re-queued%'",
        &[],
    );
    let rejected = db.count(
        &p,
        "SELECT COUNT(*) FROM logging WHERE message LIKE '%discarded%'",
        &[],
    );
    (rescued, rejected)
}

fn export(db: &TestDb, name: &str) -> std::path::PathBuf {
    let out = db.dir.join(name);
    ok(&db.cmd(&["export", "--campaign", "c", "-o", &s(&out)]));
    out
}

fn sigkill_500(backend: Backend, name: &str) {
    let dir = scratch(name);
    let db = TestDb::fresh(backend, name, &dir, false);
    db.init("lease_s = 0.3\nbackoff_s = 0.01\nmax_rescues = 10000\n");
    let observations = submitted(&db, 18, 3);
    let reference = discs_reference(&dir, false);
    let p = db.open();
    let mut watchdog = db.spawn("watchdog", &["--interval-s", "0.1"], "watchdog.log");
    let mut rng = Rng(0x5eed_2009);
    let (mut kills, mut lives, mut at_once) = (0, 0, 0);
    let t0 = Instant::now();
    while kills < 500 {
        assert!(
            t0.elapsed() < Duration::from_secs(400),
            "only {kills} kills in 400 s"
        );
        // The kill comes at a random point in the job, up to 30 ms in; once a quarter of the
        // observations is left, at once, so that the campaign outlasts the 500 kills however
        // fast the jobs run (a life of 30 ms may finish short jobs before it is killed).
        let unfinished = db.count(
            &p,
            "SELECT COUNT(*) FROM observation WHERE status NOT IN ('measured', 'invalid')",
            &[],
        ) as usize;
        let late = unfinished * 4 < observations;
        let node = format!("k{lives}");
        lives += 1;
        let mut w = db.spawn("worker", &["--node", &node], "worker.log");
        let holding = |p: &phyllo_screen::Platform| {
            db.count(
                p,
                "SELECT COUNT(*) FROM job WHERE state = 'running' AND owner = $1",
                &[node.as_str().into()],
            )
        };
        let started = Instant::now();
        while holding(&p) == 0 && started.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(2));
        }
        let pause_ms = rng.below(30);
        std::thread::sleep(Duration::from_millis(if late { 0 } else { pause_ms }));
        w.kill().unwrap();
        w.wait().unwrap();
        // Mid-job: the killed worker still held a job.
        if holding(&p) > 0 {
            kills += 1;
            at_once += usize::from(late);
        }
        let left = db.count(
            &p,
            "SELECT COUNT(*) FROM job WHERE state NOT IN ('done', 'invalid')",
            &[],
        );
        assert!(
            left > 0,
            "the campaign finished after {kills} kills: make it larger"
        );
    }
    let finishers: Vec<Proc> = (0..2)
        .map(|k| {
            db.spawn(
                "worker",
                &["--exit-when-idle", "--node", &format!("finisher{k}")],
                &format!("finisher{k}.log"),
            )
        })
        .collect();
    for mut f in finishers {
        assert!(wait_child(&mut f, Duration::from_secs(300), "a finishing worker").success());
    }
    signal(&watchdog, "TERM");
    assert!(wait_child(&mut watchdog, Duration::from_secs(30), "the watchdog").success());
    let (rescued, rejected) = assert_complete(&db, observations);
    assert_same_files(&reference, &export(&db, "export"));
    eprintln!(
        "{name}: {kills} SIGKILLs mid-job ({at_once} as soon as the job was claimed) in {lives} \
         worker lives over {observations} observations; \
         {rescued} leases rescued, {rejected} late writes rejected; nothing lost or duplicated; \
         export equals phyllo discs ({:.0} s)",
        t0.elapsed().as_secs_f64()
    );
}

#[test]
fn sqlite_sigkill_mid_job_500_times_loses_nothing() {
    sigkill_500(Backend::Sqlite, "screen_kill_sqlite");
}

#[test]
fn postgres_sigkill_mid_job_500_times_loses_nothing() {
    sigkill_500(Backend::Postgres, "screen_kill_pg");
}

/// The platform's processes of one machine: a watchdog and two workers.
fn start(db: &TestDb, round: usize) -> Vec<Proc> {
    vec![
        db.spawn(
            "watchdog",
            &["--interval-s", "0.2"],
            &format!("watchdog{round}.log"),
        ),
        db.spawn(
            "worker",
            &["--exit-when-idle", "--node", &format!("a{round}")],
            &format!("a{round}.log"),
        ),
        db.spawn(
            "worker",
            &["--exit-when-idle", "--node", &format!("b{round}")],
            &format!("b{round}.log"),
        ),
    ]
}

fn restarted_three_times(backend: Backend, name: &str) {
    let dir = scratch(name);
    let settings = "lease_s = 1\nbackoff_s = 0.01\n";
    // The uninterrupted run.
    let calm = TestDb::fresh(backend, &format!("{name}_calm"), &dir, false);
    calm.init(settings);
    let observations = submitted(&calm, 53, 3);
    assert!(observations >= 1000);
    let t0 = Instant::now();
    let mut calm_procs = start(&calm, 0);
    for c in calm_procs.iter_mut().skip(1) {
        assert!(wait_child(c, Duration::from_secs(600), "a worker").success());
    }
    let calm_s = t0.elapsed().as_secs_f64();
    signal(&calm_procs[0], "TERM");
    assert!(wait_child(&mut calm_procs[0], Duration::from_secs(30), "the watchdog").success());
    // The same campaign with every process killed and restarted three times.
    let db = TestDb::fresh(backend, name, &dir, false);
    db.init(settings);
    assert_eq!(submitted(&db, 53, 3), observations);
    let p = db.open();
    let measured = |p: &phyllo_screen::Platform| {
        db.count(
            p,
            "SELECT COUNT(*) FROM observation WHERE status IN ('measured', 'invalid')",
            &[],
        ) as usize
    };
    let mut procs = start(&db, 0);
    for round in 1..=3 {
        wait_for(
            Duration::from_secs(600),
            "a quarter more of the observations",
            || measured(&p) >= round * observations / 4,
        );
        for c in &mut procs {
            c.kill().unwrap();
            c.wait().unwrap();
        }
        procs = start(&db, round);
    }
    for c in procs.iter_mut().skip(1) {
        assert!(wait_child(c, Duration::from_secs(600), "a worker").success());
    }
    signal(&procs[0], "TERM");
    assert!(wait_child(&mut procs[0], Duration::from_secs(30), "the watchdog").success());
    let (rescued, rejected) = assert_complete(&db, observations);
    assert_complete(&calm, observations);
    assert_same_files(&export(&calm, "calm_export"), &export(&db, "export"));
    let (a, b) = (results_dump(&calm.open()), results_dump(&p));
    assert!(a == b, "stored results differ from the uninterrupted run's");
    eprintln!(
        "{name}: {observations} observations, watchdog and 2 workers killed and restarted 3 times: \
         {rescued} leases rescued, {rejected} late writes rejected; {} result rows byte-identical to \
         the uninterrupted run ({calm_s:.0} s uninterrupted)",
        a.lines().count()
    );
}

#[test]
fn sqlite_killed_and_restarted_three_times_gives_identical_results() {
    restarted_three_times(Backend::Sqlite, "screen_restart_sqlite");
}

#[test]
fn postgres_killed_and_restarted_three_times_gives_identical_results() {
    restarted_three_times(Backend::Postgres, "screen_restart_pg");
}

/// The command that restarts the test's PostgreSQL server: `$PHYLLO_TEST_PG_RESTART`, or the
/// local cluster's `pg_ctlcluster … restart`.
fn restart_server() {
    let cmd = std::env::var("PHYLLO_TEST_PG_RESTART").unwrap_or_else(|_| {
        let version = std::fs::read_dir("/etc/postgresql")
            .ok()
            .and_then(|mut d| d.next())
            .and_then(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .unwrap_or_else(|| "15".into());
        format!("pg_ctlcluster --skip-systemctl-redirect {version} main restart")
    });
    let st = std::process::Command::new("sh")
        .args(["-c", &cmd])
        .status()
        .unwrap();
    assert!(
        st.success(),
        "`{cmd}` failed (set PHYLLO_TEST_PG_RESTART to the command that restarts the server)"
    );
}

#[test]
fn postgres_server_restart_strands_no_job() {
    let name = "screen_pg_restart";
    let dir = scratch(name);
    let db = TestDb::fresh(Backend::Postgres, name, &dir, true);
    db.init("lease_s = 2\nbackoff_s = 0.01\n");
    let observations = submitted(&db, 6, 3);
    let reference = discs_reference(&dir, false);
    let p = db.open();
    let mut procs = start(&db, 0);
    wait_for(
        Duration::from_secs(300),
        "a third of the observations",
        || {
            db.count(
                &p,
                "SELECT COUNT(*) FROM observation WHERE status IN ('measured', 'invalid')",
                &[],
            ) as usize
                >= observations / 3
        },
    );
    restart_server();
    for c in procs.iter_mut().skip(1) {
        assert!(wait_child(c, Duration::from_secs(300), "a worker").success());
    }
    signal(&procs[0], "TERM");
    assert!(wait_child(&mut procs[0], Duration::from_secs(30), "the watchdog").success());
    drop(p);
    let (rescued, rejected) = assert_complete(&db, observations);
    assert_same_files(&reference, &export(&db, "export"));
    let logs: String = ["a0.log", "b0.log", "watchdog0.log"]
        .iter()
        .map(|f| std::fs::read_to_string(dir.join(f)).unwrap())
        .collect();
    let retries = logs.matches("retrying").count() + logs.matches("unreachable").count();
    assert!(retries > 0, "no process saw the restart: {logs}");
    eprintln!(
        "{name}: server restarted with {observations} observations a third done: {retries} reconnect \
         retries logged, {rescued} leases rescued, {rejected} late writes rejected; no job stranded"
    );
}
