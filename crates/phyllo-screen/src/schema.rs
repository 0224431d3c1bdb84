//! Versioned migrations, one SQL file per version and backend (`migrations/sqlite`,
//! `migrations/postgres`: the same tables, columns and constraints), applied by
//! `phyllo screen init` and checked at every start: a database without the schema, with an
//! older one or with a newer one than this binary knows is a clear error.

use crate::db::{Backend, Db, Val, now_us};
use crate::error::{Result, ScreenError};

/// (version, SQLite, PostgreSQL) of every migration, in order.
const MIGRATIONS: &[(i64, &str, &str)] = &[
    (
        1,
        include_str!("../migrations/sqlite/0001_init.sql"),
        include_str!("../migrations/postgres/0001_init.sql"),
    ),
    (
        2,
        include_str!("../migrations/sqlite/0002_dashboard.sql"),
        include_str!("../migrations/postgres/0002_dashboard.sql"),
    ),
];

/// The schema version this binary writes and reads.
pub const SCHEMA_VERSION: i64 = 2;

async fn has_version_table(db: &Db) -> Result<bool> {
    let sql = match db.backend() {
        Backend::Sqlite => {
            "SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'"
        }
        Backend::Postgres => {
            "SELECT COUNT(*) FROM information_schema.tables WHERE table_schema = current_schema() AND table_name = 'schema_version'"
        }
    };
    Ok(db.rows(sql, &[]).await?.first().is_some_and(|r| r.i(0) > 0))
}

/// The database's schema version; `None` without a phyllo schema.
pub async fn version(db: &Db) -> Result<Option<i64>> {
    if !has_version_table(db).await? {
        return Ok(None);
    }
    let rows = db
        .rows("SELECT MAX(version) FROM schema_version", &[])
        .await?;
    Ok(rows.first().and_then(|r| r.oi(0)))
}

/// Applies the migrations the database lacks; returns the versions applied.
pub async fn migrate(db: &Db) -> Result<Vec<i64>> {
    if !has_version_table(db).await? {
        db.script(
            "CREATE TABLE schema_version (version BIGINT NOT NULL, applied_us BIGINT NOT NULL)",
        )
        .await?;
    }
    let current = version(db).await?.unwrap_or(0);
    if current > SCHEMA_VERSION {
        return Err(too_new(current));
    }
    let mut applied = Vec::new();
    for &(v, sqlite, postgres) in MIGRATIONS {
        if v <= current {
            continue;
        }
        let mut tx = db.begin().await?;
        tx.script(match db.backend() {
            Backend::Sqlite => sqlite,
            Backend::Postgres => postgres,
        })
        .await?;
        tx.exec(
            "INSERT INTO schema_version (version, applied_us) VALUES ($1, $2)",
            &[Val::from(v), Val::from(now_us())],
        )
        .await?;
        tx.commit().await?;
        applied.push(v);
    }
    Ok(applied)
}

fn too_new(found: i64) -> ScreenError {
    ScreenError::Schema(format!(
        "the database has schema version {found}, newer than this phyllo knows ({SCHEMA_VERSION}): \
         use a newer phyllo"
    ))
}

/// Checks that the database holds this binary's schema.
pub async fn check(db: &Db) -> Result<()> {
    match version(db).await? {
        None => Err(ScreenError::Schema(
            "the database has no phyllo schema: run `phyllo screen init` first".into(),
        )),
        Some(v) if v > SCHEMA_VERSION => Err(too_new(v)),
        Some(v) if v < SCHEMA_VERSION => Err(ScreenError::Schema(format!(
            "the database has schema version {v}, older than this phyllo's {SCHEMA_VERSION}: \
             run `phyllo screen init` to migrate it"
        ))),
        Some(_) => Ok(()),
    }
}
