//! The database, two backends behind one small interface: SQLite (one file in WAL mode, the
//! embedded default) and PostgreSQL (15 or newer, for several machines). Statements are written
//! once with `$1`-style parameters, which both accept; where the SQL must differ (claiming
//! jobs, auto-increment keys) the caller asks [`Db::backend`].
//!
//! Every write that reads first runs in a transaction that takes the write lock up front
//! (`BEGIN IMMEDIATE` on SQLite; row locks on PostgreSQL), so that two processes never act on
//! the same stale read.

use std::str::FromStr;
use std::time::Duration;

use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions, PgRow};
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteRow,
    SqliteSynchronous,
};
use sqlx::{Postgres, Row as _, Sqlite, Transaction};

use crate::error::{Result, ScreenError};

/// Which database a URL names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// `sqlite://PATH` (created by `phyllo screen init`).
    Sqlite,
    /// `postgres://…` or `postgresql://…`.
    Postgres,
}

/// A statement parameter or a column value.
#[derive(Clone, Debug, PartialEq)]
pub enum Val {
    /// An integer (or NULL).
    I(Option<i64>),
    /// A float (or NULL).
    F(Option<f64>),
    /// Text (or NULL).
    T(Option<String>),
}

impl From<i64> for Val {
    fn from(v: i64) -> Self {
        Self::I(Some(v))
    }
}
impl From<Option<i64>> for Val {
    fn from(v: Option<i64>) -> Self {
        Self::I(v)
    }
}
impl From<f64> for Val {
    fn from(v: f64) -> Self {
        Self::F(Some(v))
    }
}
impl From<Option<f64>> for Val {
    fn from(v: Option<f64>) -> Self {
        Self::F(v)
    }
}
impl From<&str> for Val {
    fn from(v: &str) -> Self {
        Self::T(Some(v.to_string()))
    }
}
impl From<String> for Val {
    fn from(v: String) -> Self {
        Self::T(Some(v))
    }
}
impl From<&String> for Val {
    fn from(v: &String) -> Self {
        Self::T(Some(v.clone()))
    }
}
impl From<Option<String>> for Val {
    fn from(v: Option<String>) -> Self {
        Self::T(v)
    }
}
impl From<Option<&str>> for Val {
    fn from(v: Option<&str>) -> Self {
        Self::T(v.map(str::to_string))
    }
}

/// A row of a result, its columns in `SELECT` order.
#[derive(Clone, Debug, PartialEq)]
pub struct Row(pub Vec<Val>);

impl Row {
    fn val(&self, k: usize) -> &Val {
        self.0.get(k).unwrap_or(&Val::I(None))
    }

    /// Column `k` as an integer, where it holds one.
    pub fn oi(&self, k: usize) -> Option<i64> {
        match self.val(k) {
            Val::I(v) => *v,
            Val::F(v) => v.map(|f| f as i64),
            Val::T(v) => v.as_deref().and_then(|t| t.parse().ok()),
        }
    }

    /// Column `k` as an integer (0 for NULL).
    pub fn i(&self, k: usize) -> i64 {
        self.oi(k).unwrap_or(0)
    }

    /// Column `k` as a float, where it holds a number.
    pub fn of(&self, k: usize) -> Option<f64> {
        match self.val(k) {
            Val::I(v) => v.map(|i| i as f64),
            Val::F(v) => *v,
            Val::T(v) => v.as_deref().and_then(|t| t.parse().ok()),
        }
    }

    /// Column `k` as a float (NaN for NULL).
    pub fn f(&self, k: usize) -> f64 {
        self.of(k).unwrap_or(f64::NAN)
    }

    /// Column `k` as text, where it is not NULL.
    pub fn os(&self, k: usize) -> Option<String> {
        match self.val(k) {
            Val::I(v) => v.map(|i| i.to_string()),
            Val::F(v) => v.map(|f| f.to_string()),
            Val::T(v) => v.clone(),
        }
    }

    /// Column `k` as text ("" for NULL).
    pub fn s(&self, k: usize) -> String {
        self.os(k).unwrap_or_default()
    }
}

fn sqlite_row(r: &SqliteRow) -> Row {
    Row((0..r.len())
        .map(|k| {
            if let Ok(v) = r.try_get::<Option<i64>, _>(k) {
                Val::I(v)
            } else if let Ok(v) = r.try_get::<Option<f64>, _>(k) {
                Val::F(v)
            } else {
                Val::T(r.try_get::<Option<String>, _>(k).ok().flatten())
            }
        })
        .collect())
}

fn pg_row(r: &PgRow) -> Row {
    Row((0..r.len())
        .map(|k| {
            if let Ok(v) = r.try_get::<Option<i64>, _>(k) {
                Val::I(v)
            } else if let Ok(v) = r.try_get::<Option<i32>, _>(k) {
                Val::I(v.map(i64::from))
            } else if let Ok(v) = r.try_get::<Option<f64>, _>(k) {
                Val::F(v)
            } else if let Ok(v) = r.try_get::<Option<bool>, _>(k) {
                Val::I(v.map(i64::from))
            } else {
                Val::T(r.try_get::<Option<String>, _>(k).ok().flatten())
            }
        })
        .collect())
}

macro_rules! bind_all {
    ($q:expr, $args:expr) => {{
        let mut q = $q;
        for a in $args {
            q = match a {
                Val::I(v) => q.bind(*v),
                Val::F(v) => q.bind(*v),
                Val::T(v) => q.bind(v.clone()),
            };
        }
        q
    }};
}

/// A connection pool of either backend.
#[derive(Clone, Debug)]
pub enum Db {
    /// SQLite.
    Sqlite(SqlitePool),
    /// PostgreSQL.
    Postgres(PgPool),
}

/// A transaction of either backend; dropped without [`Tx::commit`] it rolls back.
pub enum Tx {
    /// SQLite (`BEGIN IMMEDIATE`).
    Sqlite(Transaction<'static, Sqlite>),
    /// PostgreSQL.
    Postgres(Transaction<'static, Postgres>),
}

/// The backend a URL names.
pub fn backend_of(url: &str) -> Result<Backend> {
    if url.starts_with("sqlite:") {
        Ok(Backend::Sqlite)
    } else if url.starts_with("postgres://") || url.starts_with("postgresql://") {
        Ok(Backend::Postgres)
    } else {
        Err(ScreenError::Url {
            url: url.to_string(),
            reason: "expected sqlite://PATH or postgres://USER@HOST/DATABASE".into(),
        })
    }
}

/// The maintenance database of the PostgreSQL server of `url`, and the name of `url`'s own.
fn pg_admin(url: &str) -> Result<(PgConnectOptions, String)> {
    let opts = PgConnectOptions::from_str(url).map_err(|e| ScreenError::Connect {
        url: url.to_string(),
        source: e,
    })?;
    let name = opts.get_database().unwrap_or("").to_string();
    if name.is_empty() || name.contains('"') {
        return Err(ScreenError::Url {
            url: url.to_string(),
            reason: "name the database: postgres://USER@HOST/DATABASE".into(),
        });
    }
    Ok((opts.database("postgres"), name))
}

/// Creates the database of `url` when it does not exist (PostgreSQL: `CREATE DATABASE` on the
/// same server; SQLite: the file is made on connecting). True when it was created.
pub async fn create_database(url: &str) -> Result<bool> {
    if backend_of(url)? == Backend::Sqlite {
        return Ok(false);
    }
    let (admin, name) = pg_admin(url)?;
    let err = |e: sqlx::Error| ScreenError::Connect {
        url: url.to_string(),
        source: e,
    };
    let pool = PgPoolOptions::new()
        .max_connections(1)
        .acquire_timeout(Duration::from_secs(10))
        .connect_with(admin)
        .await
        .map_err(err)?;
    let exists = sqlx::query("SELECT 1 FROM pg_database WHERE datname = $1")
        .bind(&name)
        .fetch_optional(&pool)
        .await?
        .is_some();
    if !exists {
        sqlx::query(&format!("CREATE DATABASE \"{name}\""))
            .execute(&pool)
            .await?;
    }
    pool.close().await;
    Ok(!exists)
}

/// Deletes the database of `url` and everything in it (PostgreSQL: `DROP DATABASE … WITH
/// (FORCE)`; SQLite: the file and its WAL). For tests and benchmarks; nothing else calls it.
pub async fn drop_database(url: &str) -> Result<()> {
    match backend_of(url)? {
        Backend::Sqlite => {
            let path = url.trim_start_matches("sqlite://");
            for suffix in ["", "-wal", "-shm"] {
                let p = format!("{path}{suffix}");
                match std::fs::remove_file(&p) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(ScreenError::io("delete", p, e)),
                }
            }
            Ok(())
        }
        Backend::Postgres => {
            let (admin, name) = pg_admin(url)?;
            let pool = PgPoolOptions::new()
                .max_connections(1)
                .acquire_timeout(Duration::from_secs(10))
                .connect_with(admin)
                .await
                .map_err(|e| ScreenError::Connect {
                    url: url.to_string(),
                    source: e,
                })?;
            sqlx::query(&format!("DROP DATABASE IF EXISTS \"{name}\" WITH (FORCE)"))
                .execute(&pool)
                .await?;
            pool.close().await;
            Ok(())
        }
    }
}

impl Db {
    /// Connects; `create` makes a missing SQLite file (only `phyllo screen init` does).
    pub async fn connect(url: &str, create: bool, connections: u32) -> Result<Self> {
        let err = |e: sqlx::Error| ScreenError::Connect {
            url: url.to_string(),
            source: e,
        };
        match backend_of(url)? {
            Backend::Sqlite => {
                let opts = SqliteConnectOptions::from_str(url)
                    .map_err(err)?
                    .create_if_missing(create)
                    .journal_mode(SqliteJournalMode::Wal)
                    // WAL with NORMAL loses nothing on a process crash (only the last commits
                    // on a power cut); FULL would sync every commit.
                    .synchronous(SqliteSynchronous::Normal)
                    .busy_timeout(Duration::from_secs(60))
                    .foreign_keys(true);
                let pool = SqlitePoolOptions::new()
                    .max_connections(connections.max(1))
                    .acquire_timeout(Duration::from_secs(60))
                    // A failed statement is retried anyway; a ping before each would double
                    // the round trips.
                    .test_before_acquire(false)
                    .connect_with(opts)
                    .await
                    .map_err(err)?;
                Ok(Self::Sqlite(pool))
            }
            Backend::Postgres => {
                // Generic plans: every statement here looks rows up by key or walks an index
                // in order, whatever its parameters, and a custom plan per execution costs more
                // than the execution (the claim: about 1 ms of planning per job).
                let opts = PgConnectOptions::from_str(url)
                    .map_err(err)?
                    .options([("plan_cache_mode", "force_generic_plan")]);
                let pool = PgPoolOptions::new()
                    .max_connections(connections.max(1))
                    .acquire_timeout(Duration::from_secs(10))
                    .test_before_acquire(false)
                    .connect_with(opts)
                    .await
                    .map_err(err)?;
                Ok(Self::Postgres(pool))
            }
        }
    }

    /// The backend.
    pub fn backend(&self) -> Backend {
        match self {
            Self::Sqlite(_) => Backend::Sqlite,
            Self::Postgres(_) => Backend::Postgres,
        }
    }

    /// Refreshes the planner's statistics of `tables` after a bulk insert (PostgreSQL: until
    /// autovacuum's next ANALYZE, a table that grew from a few rows to thousands is planned as
    /// if it still had a few, and a claim sorts every waiting job instead of reading the first
    /// from the `job_waiting` index). SQLite plans from its indexes alone: nothing to do.
    pub async fn analyze(&self, tables: &[&str]) -> Result<()> {
        if self.backend() == Backend::Postgres && !tables.is_empty() {
            self.exec(&format!("ANALYZE {}", tables.join(", ")), &[])
                .await?;
        }
        Ok(())
    }

    /// Runs a statement; the rows it changed.
    pub async fn exec(&self, sql: &str, args: &[Val]) -> Result<u64> {
        Ok(match self {
            Self::Sqlite(p) => bind_all!(sqlx::query(sql), args)
                .execute(p)
                .await?
                .rows_affected(),
            Self::Postgres(p) => bind_all!(sqlx::query(sql), args)
                .execute(p)
                .await?
                .rows_affected(),
        })
    }

    /// Runs a query; its rows.
    pub async fn rows(&self, sql: &str, args: &[Val]) -> Result<Vec<Row>> {
        Ok(match self {
            Self::Sqlite(p) => bind_all!(sqlx::query(sql), args)
                .fetch_all(p)
                .await?
                .iter()
                .map(sqlite_row)
                .collect(),
            Self::Postgres(p) => bind_all!(sqlx::query(sql), args)
                .fetch_all(p)
                .await?
                .iter()
                .map(pg_row)
                .collect(),
        })
    }

    /// Runs statements separated by `;` (a migration).
    pub async fn script(&self, sql: &str) -> Result<()> {
        match self {
            Self::Sqlite(p) => {
                sqlx::raw_sql(sql).execute(p).await?;
            }
            Self::Postgres(p) => {
                sqlx::raw_sql(sql).execute(p).await?;
            }
        }
        Ok(())
    }

    /// Begins a write transaction.
    pub async fn begin(&self) -> Result<Tx> {
        Ok(match self {
            Self::Sqlite(p) => Tx::Sqlite(p.begin_with("BEGIN IMMEDIATE").await?),
            Self::Postgres(p) => Tx::Postgres(p.begin().await?),
        })
    }

    /// Closes the pool.
    pub async fn close(&self) {
        match self {
            Self::Sqlite(p) => p.close().await,
            Self::Postgres(p) => p.close().await,
        }
    }
}

impl Tx {
    /// Runs a statement; the rows it changed.
    pub async fn exec(&mut self, sql: &str, args: &[Val]) -> Result<u64> {
        Ok(match self {
            Self::Sqlite(t) => bind_all!(sqlx::query(sql), args)
                .execute(&mut **t)
                .await?
                .rows_affected(),
            Self::Postgres(t) => bind_all!(sqlx::query(sql), args)
                .execute(&mut **t)
                .await?
                .rows_affected(),
        })
    }

    /// Runs a query; its rows.
    pub async fn rows(&mut self, sql: &str, args: &[Val]) -> Result<Vec<Row>> {
        Ok(match self {
            Self::Sqlite(t) => bind_all!(sqlx::query(sql), args)
                .fetch_all(&mut **t)
                .await?
                .iter()
                .map(sqlite_row)
                .collect(),
            Self::Postgres(t) => bind_all!(sqlx::query(sql), args)
                .fetch_all(&mut **t)
                .await?
                .iter()
                .map(pg_row)
                .collect(),
        })
    }

    /// Runs statements separated by `;`.
    pub async fn script(&mut self, sql: &str) -> Result<()> {
        match self {
            Self::Sqlite(t) => {
                sqlx::raw_sql(sql).execute(&mut **t).await?;
            }
            Self::Postgres(t) => {
                sqlx::raw_sql(sql).execute(&mut **t).await?;
            }
        }
        Ok(())
    }

    /// The backend.
    pub fn backend(&self) -> Backend {
        match self {
            Self::Sqlite(_) => Backend::Sqlite,
            Self::Postgres(_) => Backend::Postgres,
        }
    }

    /// Commits.
    pub async fn commit(self) -> Result<()> {
        match self {
            Self::Sqlite(t) => t.commit().await?,
            Self::Postgres(t) => t.commit().await?,
        }
        Ok(())
    }
}

/// Microseconds since the Unix epoch (the platform's one clock; all processes of one platform
/// should run NTP).
pub fn now_us() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}
