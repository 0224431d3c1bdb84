//! One connection to the platform: the database, the blob store, the platform settings, and
//! the async runtime their I/O runs on. Its methods are blocking, so the command, the tests
//! and the workers' job threads call them directly.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::blob::{self, BlobStore};
use crate::db::{Db, Val, now_us};
use crate::error::{Result, ScreenError};
use crate::queue::RetryPolicy;

/// The platform's settings (`config_spec` scope `platform`), stored in `core_state` by
/// `phyllo screen init`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlatformSettings {
    /// A running job's lease (s); renewed by heartbeat every third of it while the job
    /// reports progress. Default 60.
    pub lease_s: f64,
    /// A job that has not called its progress hook for this long (s) is taken as hung: its
    /// lease is no longer renewed, so the watchdog re-queues it. Default 600.
    pub stall_s: f64,
    /// Failed runs of a job before it is dead. Default 5.
    pub max_attempts: i64,
    /// Lost leases (killed or stuck workers) of a job before it is dead. Default 100.
    pub max_rescues: i64,
    /// First retry delay (s), doubled per failure. Default 2.
    pub backoff_s: f64,
    /// Waiting jobs of one type above which the watchdog warns. Default 1000.
    pub backlog_warn: i64,
    /// Node heartbeat age (s) above which the watchdog warns. Default 120.
    pub heartbeat_warn_s: f64,
    /// Free space of the data root (MiB) below which the watchdog warns. Default 1024.
    pub min_free_mb: f64,
    /// Warnings also go to this URL as a JSON POST (`http://…`), when set.
    pub notify_webhook: Option<String>,
    /// Warnings also go by e-mail through this SMTP server (`host:port`), when set.
    pub notify_smtp: Option<String>,
    /// The sender of warning e-mails.
    pub notify_from: Option<String>,
    /// The recipient of warning e-mails.
    pub notify_to: Option<String>,
}

impl Default for PlatformSettings {
    fn default() -> Self {
        Self {
            lease_s: 60.0,
            stall_s: 600.0,
            max_attempts: 5,
            max_rescues: 100,
            backoff_s: 2.0,
            backlog_warn: 1000,
            heartbeat_warn_s: 120.0,
            min_free_mb: 1024.0,
            notify_webhook: None,
            notify_smtp: None,
            notify_from: None,
            notify_to: None,
        }
    }
}

impl PlatformSettings {
    /// Parses a settings file (TOML) and checks it against the specification.
    pub fn parse(text: &str, source: &str) -> Result<Self> {
        let s: Self = toml::from_str(text)
            .map_err(|e| ScreenError::invalid(source.to_string(), e.to_string()))?;
        let json = serde_json::to_value(&s).map_err(|e| ScreenError::Json {
            what: "platform settings".into(),
            source: e,
        })?;
        crate::spec::check("platform", &json, source)?;
        Ok(s)
    }

    /// The lease (µs).
    pub fn lease_us(&self) -> i64 {
        (self.lease_s * 1e6) as i64
    }

    /// The retry policy.
    pub fn retry(&self) -> RetryPolicy {
        RetryPolicy {
            backoff_us: (self.backoff_s * 1e6) as i64,
            max_rescues: self.max_rescues,
        }
    }
}

/// A connection to the platform.
pub struct Platform {
    rt: tokio::runtime::Runtime,
    db: Db,
    store: Arc<dyn BlobStore>,
    settings: PlatformSettings,
    data: String,
    url: String,
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| ScreenError::io("create", "the async runtime", e))
}

async fn core(db: &Db, key: &str) -> Result<Option<String>> {
    Ok(db
        .rows("SELECT value FROM core_state WHERE key = $1", &[key.into()])
        .await?
        .first()
        .map(|r| r.s(0)))
}

/// Sets a `core_state` value.
pub async fn set_core(db: &Db, key: &str, value: &str) -> Result<()> {
    let mut tx = db.begin().await?;
    tx.exec("DELETE FROM core_state WHERE key = $1", &[key.into()])
        .await?;
    tx.exec(
        "INSERT INTO core_state (key, value) VALUES ($1, $2)",
        &[key.into(), value.into()],
    )
    .await?;
    tx.commit().await
}

impl Platform {
    /// Creates or migrates the database at `url`, writes the parameter specification, and
    /// records the data location (a folder or `s3://BUCKET/PREFIX`) and the settings (kept
    /// when not given again).
    pub fn init(url: &str, data: &str, settings: Option<&PlatformSettings>) -> Result<Self> {
        let store = blob::open_store(data)?;
        let rt = runtime()?;
        let (db, settings) = rt.block_on(async {
            crate::db::create_database(url).await?;
            let db = Db::connect(url, true, 2).await?;
            crate::schema::migrate(&db).await?;
            let mut tx = db.begin().await?;
            crate::spec::store(&mut tx).await?;
            tx.commit().await?;
            set_core(&db, "data_root", data).await?;
            let settings = match settings {
                Some(s) => s.clone(),
                None => match core(&db, "settings").await? {
                    Some(text) => serde_json::from_str(&text).unwrap_or_default(),
                    None => PlatformSettings::default(),
                },
            };
            let text = serde_json::to_string(&settings).map_err(|e| ScreenError::Json {
                what: "platform settings".into(),
                source: e,
            })?;
            set_core(&db, "settings", &text).await?;
            if core(&db, "processing").await?.is_none() {
                set_core(&db, "processing", "active").await?;
            }
            Ok::<_, ScreenError>((db, settings))
        })?;
        Ok(Self {
            rt,
            db,
            store,
            settings,
            data: data.to_string(),
            url: url.to_string(),
        })
    }

    /// Opens an initialised platform; checks its schema. `data` overrides the recorded data
    /// location (a node that mounts the shared data elsewhere).
    pub fn open(url: &str, data: Option<&str>, connections: u32) -> Result<Self> {
        Self::open_with_store(url, data, connections, None)
    }

    /// [`Platform::open`] with a blob store built by the caller (an S3 store configured in
    /// code, say) instead of the one the data location names.
    pub fn open_with_store(
        url: &str,
        data: Option<&str>,
        connections: u32,
        store: Option<Arc<dyn BlobStore>>,
    ) -> Result<Self> {
        let rt = runtime()?;
        let (db, settings, root) = rt.block_on(async {
            let db = Db::connect(url, false, connections)
                .await
                .map_err(|e| not_initialised(url, e))?;
            crate::schema::check(&db).await?;
            let settings: PlatformSettings = match core(&db, "settings").await? {
                Some(text) => serde_json::from_str(&text).map_err(|e| ScreenError::Json {
                    what: "platform settings".into(),
                    source: e,
                })?,
                None => PlatformSettings::default(),
            };
            let root = match data {
                Some(d) => d.to_string(),
                None => core(&db, "data_root").await?.ok_or_else(|| {
                    ScreenError::Schema(
                        "the database has no data root: run `phyllo screen init`".into(),
                    )
                })?,
            };
            Ok::<_, ScreenError>((db, settings, root))
        })?;
        let store = match store {
            Some(s) => s,
            None => blob::open_store(&root)?,
        };
        Ok(Self {
            rt,
            db,
            store,
            settings,
            data: root,
            url: url.to_string(),
        })
    }

    /// Runs a future on the platform's runtime (from a thread that is not in it).
    pub fn block_on<F: std::future::Future>(&self, f: F) -> F::Output {
        self.rt.block_on(f)
    }

    /// Runs a task in the background on the platform's runtime.
    pub fn spawn<F>(&self, f: F)
    where
        F: std::future::Future<Output = ()> + Send + 'static,
    {
        self.rt.spawn(f);
    }

    /// The database.
    pub fn db(&self) -> &Db {
        &self.db
    }

    /// The blob store.
    pub fn store(&self) -> &dyn BlobStore {
        &*self.store
    }

    /// The blob store, shared (the dashboard's handlers hold it).
    pub fn store_arc(&self) -> Arc<dyn BlobStore> {
        self.store.clone()
    }

    /// The settings.
    pub fn settings(&self) -> &PlatformSettings {
        &self.settings
    }

    /// The data location: a folder, or `s3://BUCKET/PREFIX`.
    pub fn data(&self) -> &str {
        &self.data
    }

    /// Where jobs write their files before they are stored ([`blob::scratch_dir`]).
    pub fn scratch(&self) -> PathBuf {
        blob::scratch_dir(&self.data)
    }

    /// The database URL.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// A `core_state` value.
    pub fn core(&self, key: &str) -> Result<Option<String>> {
        self.block_on(core(&self.db, key))
    }

    /// Writes a line into the `logging` table (and to the process's log).
    pub fn log(&self, level: &str, source: &str, job: Option<i64>, message: &str) -> Result<()> {
        match level {
            "error" => tracing::error!(source, job, "{message}"),
            "warn" => tracing::warn!(source, job, "{message}"),
            _ => tracing::info!(source, job, "{message}"),
        }
        self.block_on(self.db.exec(
            "INSERT INTO logging (time_us, level, source, job_id, message) VALUES ($1, $2, $3, $4, $5)",
            &[
                now_us().into(),
                level.into(),
                source.into(),
                Val::from(job),
                message.into(),
            ],
        ))?;
        Ok(())
    }
}

/// A connection error that means "no database there yet" becomes the hint to run `init`.
fn not_initialised(url: &str, e: ScreenError) -> ScreenError {
    let sqlite = url.strip_prefix("sqlite://").map(Path::new);
    let missing = match (&e, sqlite) {
        (ScreenError::Connect { .. }, Some(path)) => {
            path.parent().is_some_and(Path::is_dir) && !path.exists()
        }
        (
            ScreenError::Connect {
                source: sqlx::Error::Database(d),
                ..
            },
            None,
        ) => d.code().as_deref() == Some("3D000"),
        _ => false,
    };
    if missing {
        ScreenError::Schema(format!(
            "there is no database at {url}: create it with `phyllo screen init --db {url} --data DATA_ROOT`"
        ))
    } else {
        e
    }
}

/// Deletes the database at `url` and everything in it (tests and benchmarks start from
/// nothing with it; the data root is left alone).
pub fn remove_database(url: &str) -> Result<()> {
    runtime()?.block_on(crate::db::drop_database(url))
}
