//! Bulk data: images and crops stored by content (the SHA-256 of their bytes), their metadata
//! (kind, origin, size, time) in the database's `blob` table. Nothing refers to a path on one
//! machine; a store is a small trait, with a local-filesystem implementation (the data root,
//! shared by the nodes that see it) and an S3-compatible one ([`crate::s3::S3Store`]) for
//! nodes that share no filesystem.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sha2::{Digest, Sha256};

use crate::error::{Result, ScreenError};

/// The SHA-256 of bytes, as lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// Where blobs live.
pub trait BlobStore: Send + Sync {
    /// Stores bytes (idempotent: the same bytes give the same hash and one copy); returns their
    /// hash.
    fn put(&self, bytes: &[u8]) -> Result<String>;
    /// The bytes of `hash`, checked against it.
    fn get(&self, hash: &str) -> Result<Vec<u8>>;
    /// Whether `hash` is stored.
    fn contains(&self, hash: &str) -> bool;
    /// Free space where the blobs are written (bytes), where it can be known.
    fn free_bytes(&self) -> Option<u64>;
    /// A description for logs (`local:/data/phyllo`).
    fn describe(&self) -> String;
}

/// The store at `location`: `s3://BUCKET[/PREFIX]` (configured from the environment, see
/// [`crate::s3`]) or a folder.
pub fn open_store(location: &str) -> Result<Arc<dyn BlobStore>> {
    if location.starts_with("s3://") {
        let store = crate::s3::S3Store::open(location)?;
        store.check()?;
        Ok(Arc::new(store))
    } else {
        Ok(Arc::new(LocalStore::open(Path::new(location))?))
    }
}

/// Where a job writes its files before they are stored: the data root's `tmp/` for a local
/// store (the same filesystem, so nothing is copied twice), the system's temporary folder for
/// an object store.
pub fn scratch_dir(location: &str) -> PathBuf {
    if location.starts_with("s3://") {
        std::env::temp_dir().join("phyllo-screen")
    } else {
        Path::new(location).join("tmp")
    }
}

/// Blobs in a folder: `objects/AB/CDEF…` for hash `ABCDEF…`.
#[derive(Clone, Debug)]
pub struct LocalStore {
    root: PathBuf,
}

pub(crate) fn valid_hash(hash: &str) -> Result<()> {
    if hash.len() == 64 && hash.bytes().all(|b| b.is_ascii_hexdigit()) {
        Ok(())
    } else {
        Err(ScreenError::invalid(
            format!("blob '{hash}'"),
            "not a SHA-256 in hex",
        ))
    }
}

impl LocalStore {
    /// The store in `root` (created when missing).
    pub fn open(root: &Path) -> Result<Self> {
        std::fs::create_dir_all(root.join("objects"))
            .map_err(|e| ScreenError::io("create", root.join("objects"), e))?;
        std::fs::create_dir_all(root.join("tmp"))
            .map_err(|e| ScreenError::io("create", root.join("tmp"), e))?;
        Ok(Self {
            root: root.to_path_buf(),
        })
    }

    /// The data root.
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn path(&self, hash: &str) -> PathBuf {
        self.root.join("objects").join(&hash[..2]).join(&hash[2..])
    }
}

impl BlobStore for LocalStore {
    fn put(&self, bytes: &[u8]) -> Result<String> {
        let hash = sha256_hex(bytes);
        let dest = self.path(&hash);
        if dest.is_file() {
            return Ok(hash);
        }
        let dir = dest.parent().unwrap_or(&self.root);
        std::fs::create_dir_all(dir).map_err(|e| ScreenError::io("create", dir, e))?;
        // Written beside, synced, then renamed: a crash leaves a whole blob or none.
        let tmp = self.root.join("tmp").join(format!(
            "{hash}.{}.{}",
            std::process::id(),
            crate::db::now_us()
        ));
        write_then_rename(&tmp, &dest, bytes)?;
        Ok(hash)
    }

    fn get(&self, hash: &str) -> Result<Vec<u8>> {
        valid_hash(hash)?;
        let p = self.path(hash);
        let bytes = std::fs::read(&p).map_err(|e| ScreenError::io("read", &p, e))?;
        let actual = sha256_hex(&bytes);
        if actual != hash {
            return Err(ScreenError::Corrupt {
                hash: hash.to_string(),
                actual,
            });
        }
        Ok(bytes)
    }

    fn contains(&self, hash: &str) -> bool {
        valid_hash(hash).is_ok() && self.path(hash).is_file()
    }

    fn free_bytes(&self) -> Option<u64> {
        free_bytes(&self.root)
    }

    fn describe(&self) -> String {
        format!("local:{}", self.root.display())
    }
}

/// Writes `bytes` to `tmp`, syncs it and renames it to `dest`: a crash leaves the whole file
/// at `dest` or none (`tmp` must be on the same file system).
pub fn write_then_rename(tmp: &Path, dest: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write as _;
    let mut f = std::fs::File::create(tmp).map_err(|e| ScreenError::io("write", tmp, e))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_all())
        .map_err(|e| ScreenError::io("write", tmp, e))?;
    std::fs::rename(tmp, dest).map_err(|e| ScreenError::io("write", dest, e))
}

/// Free bytes of the filesystem holding `path`, from `df` (POSIX output); `None` where it
/// cannot be told.
pub fn free_bytes(path: &Path) -> Option<u64> {
    let out = std::process::Command::new("df")
        .arg("-Pk")
        .arg(path)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().nth(1)?;
    let kib: u64 = line.split_whitespace().nth(3)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn put_get_and_corruption() {
        let dir = std::env::temp_dir().join(format!("phyllo-blob-{}", std::process::id()));
        let s = LocalStore::open(&dir).unwrap();
        let h = s.put(b"leaf disc").unwrap();
        assert_eq!(h, sha256_hex(b"leaf disc"));
        assert_eq!(s.put(b"leaf disc").unwrap(), h);
        assert_eq!(s.get(&h).unwrap(), b"leaf disc");
        assert!(s.contains(&h) && !s.contains("00"));
        std::fs::write(s.path(&h), b"changed").unwrap();
        assert!(matches!(s.get(&h), Err(ScreenError::Corrupt { .. })));
        assert!(s.get("../../etc/passwd").is_err());
        assert!(s.free_bytes().is_some_and(|b| b > 0));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
