//! Helpers of the workspace's integration tests (a dev-dependency only).
//!
//! - [`data_dir`], [`data`]: the repository's `data/` folder, or `$PHYLLO_DATA_DIR`.
//! - [`peer_python`]: the Python of the peers' virtual environment (`scripts/peers/setup.sh`
//!   creates `target/peers-venv`), or `$PHYLLO_PEER_PYTHON`.

use std::path::PathBuf;

/// The repository root.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The test data folder (`data/`, or `$PHYLLO_DATA_DIR`); panics if it is missing.
pub fn data_dir() -> PathBuf {
    let dir =
        std::env::var_os("PHYLLO_DATA_DIR").map_or_else(|| root().join("data"), PathBuf::from);
    assert!(
        dir.is_dir(),
        "test data folder {} is missing (set PHYLLO_DATA_DIR)",
        dir.display()
    );
    dir
}

/// A file or folder of the test data (no existence check: globs and outputs too).
pub fn data(rel: &str) -> PathBuf {
    data_dir().join(rel)
}

/// The peers' Python; panics with the fix if it is missing.
pub fn peer_python() -> PathBuf {
    let p = std::env::var_os("PHYLLO_PEER_PYTHON").map_or_else(
        || root().join("target/peers-venv/bin/python"),
        PathBuf::from,
    );
    assert!(
        p.exists(),
        "peer Python {} is missing: run scripts/peers/setup.sh (or set PHYLLO_PEER_PYTHON)",
        p.display()
    );
    p
}

/// The `node_modules` folder of BrAPI.js (`scripts/peers/brapi-client.sh` installs it):
/// `$PHYLLO_BRAPI_CLIENT/node_modules`, default `target/brapi-client/node_modules`.
pub fn brapi_client_modules() -> PathBuf {
    std::env::var_os("PHYLLO_BRAPI_CLIENT")
        .map_or_else(|| root().join("target/brapi-client"), PathBuf::from)
        .join("node_modules")
}

/// A script of `scripts/peers/`.
pub fn peer_script(name: &str) -> PathBuf {
    root().join("scripts/peers").join(name)
}
