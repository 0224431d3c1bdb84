//! The one error type of the screening platform.

use std::path::PathBuf;

/// What can go wrong in the screening platform.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScreenError {
    /// A database URL that phyllo does not know.
    #[error("database URL '{url}': {reason}")]
    Url {
        /// The URL.
        url: String,
        /// What is wrong.
        reason: String,
    },
    /// The database cannot be reached.
    #[error("cannot connect to {url}")]
    Connect {
        /// The URL.
        url: String,
        /// Why.
        #[source]
        source: sqlx::Error,
    },
    /// The database has no phyllo schema, an older one, or a newer one than this binary knows.
    #[error("{0}")]
    Schema(String),
    /// A statement failed.
    #[error("database error")]
    Database(#[from] sqlx::Error),
    /// A workflow of the facade failed (input, settings, image).
    #[error(transparent)]
    Workflow(#[from] phyllo::Error),
    /// A value, name or file given to the platform is not acceptable; nothing was changed.
    #[error("{what}: {reason}")]
    Invalid {
        /// What was given (a campaign name, a rules file and key, a job id).
        what: String,
        /// What is wrong.
        reason: String,
    },
    /// A file or folder of the data root or an input could not be read or written.
    #[error("cannot {action} {}", path.display())]
    Io {
        /// "read", "write", "create".
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A stored blob does not hash to its name (the data root was changed behind phyllo's back).
    #[error("blob {hash} is corrupt: its content hashes to {actual}")]
    Corrupt {
        /// The expected SHA-256.
        hash: String,
        /// What the bytes hash to.
        actual: String,
    },
    /// The object store (S3) refused or failed a request.
    #[error("object store: {what}")]
    Store {
        /// The request and the store.
        what: String,
        /// What the store said.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A JSON document stored by phyllo does not parse.
    #[error("stored {what} does not parse")]
    Json {
        /// What it is.
        what: String,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
}

impl ScreenError {
    /// An [`ScreenError::Invalid`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            what: what.into(),
            reason: reason.into(),
        }
    }

    /// An [`ScreenError::Io`].
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }

    /// Whether retrying may help (the database was unreachable, restarting or busy), as
    /// against a bad input that will fail again. A workflow error caused by a database error
    /// counts by its cause.
    pub fn is_transient(&self) -> bool {
        match self {
            Self::Connect { source, .. } | Self::Database(source) => transient_sqlx(source),
            _ => false,
        }
    }
}

/// sqlx errors that a retry can cure: I/O and pool trouble, and the server's codes for a
/// connection lost, a server shutting down or starting, too many connections, a serialization
/// failure or deadlock (PostgreSQL SQLSTATE classes 08, 57P, 53300, 40001, 40P01), and a busy
/// or locked SQLite file.
fn transient_sqlx(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Io(_)
        | sqlx::Error::PoolTimedOut
        | sqlx::Error::PoolClosed
        | sqlx::Error::WorkerCrashed
        | sqlx::Error::Protocol(_) => true,
        sqlx::Error::Database(d) => {
            let code = d.code().map(|c| c.into_owned()).unwrap_or_default();
            code.starts_with("08")
                || code.starts_with("57P")
                || matches!(code.as_str(), "53300" | "40001" | "40P01")
                // SQLite: SQLITE_BUSY (5), SQLITE_LOCKED (6) and their extended codes.
                || code.parse::<i64>().is_ok_and(|c| matches!(c & 0xff, 5 | 6))
        }
        _ => false,
    }
}

/// Result alias of the platform.
pub type Result<T, E = ScreenError> = std::result::Result<T, E>;
