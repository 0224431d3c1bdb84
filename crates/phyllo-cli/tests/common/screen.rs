//! Helpers of the screening-platform tests: a fresh database per test on either backend, the
//! platform's processes as children, and dumps of what the database holds.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::rc::{Rc, Weak};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

use phyllo_screen::Platform;
use phyllo_screen::db::Val;

use super::{ok, phyllo, s};

/// The two database backends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// One SQLite file.
    Sqlite,
    /// The PostgreSQL server at `$PHYLLO_TEST_PG` (default `postgres://postgres@127.0.0.1:5432`).
    Postgres,
}

/// Tests that restart the PostgreSQL server take this for writing; every other PostgreSQL test
/// of the binary takes it for reading.
static SERVER: RwLock<()> = RwLock::new(());

thread_local! {
    /// This thread's shared hold of [`SERVER`]: a test with two databases holds the lock once,
    /// since a second read would wait behind a writer that waits for the first (a deadlock).
    static SHARED: RefCell<Weak<RwLockReadGuard<'static, ()>>> = const { RefCell::new(Weak::new()) };
}

/// This thread's shared hold of the server, taken when it has none.
fn shared() -> Rc<RwLockReadGuard<'static, ()>> {
    SHARED.with(|held| {
        if let Some(guard) = held.borrow().upgrade() {
            return guard;
        }
        let guard = Rc::new(SERVER.read().unwrap_or_else(|e| e.into_inner()));
        *held.borrow_mut() = Rc::downgrade(&guard);
        guard
    })
}

/// Shared use of the PostgreSQL server (none needed for SQLite).
pub enum Guard {
    /// SQLite.
    None,
    /// Others may use the server too.
    Shared(#[allow(dead_code, reason = "held for its drop")] Rc<RwLockReadGuard<'static, ()>>),
    /// Only this test uses the server.
    Exclusive(#[allow(dead_code, reason = "held for its drop")] RwLockWriteGuard<'static, ()>),
}

/// A test's own database and data root.
pub struct TestDb {
    /// Its URL.
    pub url: String,
    /// The data root.
    pub data: PathBuf,
    /// The scratch folder.
    pub dir: PathBuf,
    /// Where the blobs go: the data root (default) or an S3 location.
    pub location: String,
    /// Environment of the platform's processes (the S3 endpoint and credentials).
    pub env: Vec<(String, String)>,
    _guard: Guard,
}

/// The PostgreSQL server of the tests.
pub fn pg_server() -> String {
    std::env::var("PHYLLO_TEST_PG").unwrap_or_else(|_| "postgres://postgres@127.0.0.1:5432".into())
}

impl TestDb {
    /// A fresh, uninitialised database named after the test, in scratch folder `dir`.
    pub fn fresh(backend: Backend, name: &str, dir: &Path, exclusive: bool) -> Self {
        let guard = match (backend, exclusive) {
            (Backend::Sqlite, _) => Guard::None,
            (Backend::Postgres, false) => Guard::Shared(shared()),
            (Backend::Postgres, true) => {
                Guard::Exclusive(SERVER.write().unwrap_or_else(|e| e.into_inner()))
            }
        };
        let url = match backend {
            Backend::Sqlite => format!("sqlite://{}", dir.join(format!("{name}.db")).display()),
            Backend::Postgres => format!("{}/phyllo_test_{name}", pg_server()),
        };
        phyllo_screen::platform::remove_database(&url).unwrap_or_else(|e| {
            panic!("cannot reset the test database {url}: {e} (is PostgreSQL running?)")
        });
        let data = dir.join(format!("{name}-data"));
        Self {
            url,
            location: s(&data),
            data,
            dir: dir.to_path_buf(),
            env: Vec::new(),
            _guard: guard,
        }
    }

    /// `phyllo screen init` with these platform settings (TOML).
    pub fn init(&self, settings: &str) {
        let path = self
            .dir
            .join(format!("settings-{}.toml", std::process::id()));
        std::fs::write(&path, settings).expect("write the settings");
        ok(&self.run(&[
            "screen",
            "init",
            "--db",
            &self.url,
            "--data",
            &self.location,
            "--settings",
            &s(&path),
        ]));
    }

    /// The platform, opened from the test (with the S3 store of [`TestDb::env`] when the
    /// blobs go to S3).
    pub fn open(&self) -> Platform {
        let store: Option<std::sync::Arc<dyn phyllo_screen::blob::BlobStore>> =
            if self.location.starts_with("s3://") {
                let keys: Vec<(String, &str)> = self
                    .env
                    .iter()
                    .map(|(k, v)| (k.to_lowercase(), v.as_str()))
                    .collect();
                let options: Vec<(&str, &str)> =
                    keys.iter().map(|(k, v)| (k.as_str(), *v)).collect();
                Some(std::sync::Arc::new(
                    phyllo_screen::s3::S3Store::open_with(&self.location, &options)
                        .expect("the test's S3 store"),
                ))
            } else {
                None
            };
        Platform::open_with_store(&self.url, None, 2, store).expect("open the test platform")
    }

    /// `phyllo ARGS…` with the platform's environment, its output.
    pub fn run(&self, args: &[&str]) -> std::process::Output {
        if self.env.is_empty() {
            return phyllo(args);
        }
        Command::new(env!("CARGO_BIN_EXE_phyllo"))
            .args(args)
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .output()
            .expect("run phyllo")
    }

    /// `phyllo screen ARGS… --db URL`, its output.
    pub fn cmd(&self, args: &[&str]) -> std::process::Output {
        let mut all: Vec<&str> = vec!["--json", "screen"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--db", &self.url]);
        self.run(&all)
    }

    /// A `phyllo screen worker` (or `watchdog`) child process; its stderr goes to `log`.
    pub fn spawn(&self, what: &str, extra: &[&str], log: &str) -> Proc {
        let log = std::fs::File::create(self.dir.join(log)).expect("worker log");
        Command::new(env!("CARGO_BIN_EXE_phyllo"))
            .args(["screen", what, "--db", &self.url])
            .args(extra)
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .map(Proc)
            .expect("start a platform process")
    }

    /// One integer of a query.
    pub fn count(&self, p: &Platform, sql: &str, args: &[Val]) -> i64 {
        p.block_on(p.db().rows(sql, args)).expect("query")[0].i(0)
    }
}

/// A platform process of a test, killed when dropped: a test that fails leaves no worker or
/// watchdog running.
pub struct Proc(pub Child);

impl std::ops::Deref for Proc {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Proc {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Waits (bounded) until `cond` holds; panics with `what` after `limit`.
pub fn wait_for(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < limit,
            "timed out after {limit:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits for a child with a bound; kills it and panics when it overruns.
pub fn wait_child(c: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(st) = c.try_wait().expect("wait") {
            return st;
        }
        if t0.elapsed() > limit {
            let _ = c.kill();
            let _ = c.wait();
            panic!("{what} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends a signal to a child.
pub fn signal(c: &Child, sig: &str) {
    let st = Command::new("kill")
        .args([&format!("-{sig}"), &c.id().to_string()])
        .status()
        .expect("kill");
    assert!(st.success(), "kill -{sig} {}", c.id());
}

/// Every stored result, one line each (subject, job type, config hash, body) in a fixed order:
/// two databases with the same results give the same text.
pub fn results_dump(p: &Platform) -> String {
    let rows = p
        .block_on(p.db().rows(
            "SELECT subject, job_type, config_hash, body FROM result ORDER BY subject, job_type, config_hash",
            &[],
        ))
        .expect("results");
    rows.iter()
        .map(|r| format!("{}\t{}\t{}\t{}\n", r.s(0), r.s(1), r.s(2), r.s(3)))
        .collect()
}

/// The files of a `phyllo discs` or `phyllo screen export` folder that both write.
pub const EXPORTED: [&str; 7] = [
    "observations.csv",
    "growth.csv",
    "statistics.json",
    "statistics.md",
    "a2d.svg",
    "a3d.svg",
    "rgr.svg",
];

/// Asserts that two output folders hold the same bytes in each of [`EXPORTED`].
pub fn assert_same_files(a: &Path, b: &Path) {
    for f in EXPORTED {
        let x = std::fs::read(a.join(f)).unwrap_or_else(|e| panic!("{}: {e}", a.join(f).display()));
        let y = std::fs::read(b.join(f)).unwrap_or_else(|e| panic!("{}: {e}", b.join(f).display()));
        assert!(
            x == y,
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// `phyllo discs` on a rendered campaign folder into `dir/discs`.
pub fn discs_reference(dir: &Path, crops: bool) -> PathBuf {
    let out = dir.join("discs");
    let mut args = vec![
        "discs".to_string(),
        s(&dir.join("captures.csv")),
        "--layout".into(),
        s(&dir.join("layout.csv")),
        "--config".into(),
        s(&dir.join("discs.toml")),
        "-o".into(),
        s(&out),
    ];
    if crops {
        args.push("--crops".into());
    }
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&phyllo(&refs));
    out
}

/// A local S3-compatible server (moto in server mode, from the peers' virtual environment) on
/// a free loopback port, with one bucket; stopped when dropped.
pub struct S3Server {
    child: Child,
    /// `http://127.0.0.1:PORT`.
    pub endpoint: String,
}

impl S3Server {
    /// Starts moto and creates `bucket`.
    pub fn start(bucket: &str, log: &Path) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let python = phyllo_testutil::peer_python();
        let child = Command::new(&python)
            .args([
                "-m",
                "moto.server",
                "-H",
                "127.0.0.1",
                "-p",
                &port.to_string(),
            ])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(log).expect("moto log"))
            .spawn()
            .expect("start moto (scripts/peers/setup.sh installs it)");
        let server = Self {
            child,
            endpoint: format!("http://127.0.0.1:{port}"),
        };
        wait_for(Duration::from_secs(60), "moto to listen", || {
            std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()
        });
        let made = Command::new(&python)
            .args([
                "-c",
                &format!(
                    "import boto3; boto3.client('s3', endpoint_url='{}', region_name='us-east-1', \
                     aws_access_key_id='phyllo', aws_secret_access_key='phyllo-secret')\
                     .create_bucket(Bucket='{bucket}')",
                    server.endpoint
                ),
            ])
            .output()
            .expect("run boto3");
        assert!(
            made.status.success(),
            "create bucket: {}",
            String::from_utf8_lossy(&made.stderr)
        );
        server
    }

    /// The environment that points `object_store` at this server.
    pub fn env(&self) -> Vec<(String, String)> {
        [
            ("AWS_ENDPOINT", self.endpoint.as_str()),
            ("AWS_REGION", "us-east-1"),
            ("AWS_ACCESS_KEY_ID", "phyllo"),
            ("AWS_SECRET_ACCESS_KEY", "phyllo-secret"),
            ("AWS_ALLOW_HTTP", "true"),
        ]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
    }
}

impl Drop for S3Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
