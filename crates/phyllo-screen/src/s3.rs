//! Blobs in an S3-compatible object store (AWS S3, MinIO, Ceph RGW, moto …) through the
//! `object_store` crate, for nodes that share no filesystem. The location is
//! `s3://BUCKET[/PREFIX]`; the endpoint, region and credentials come from the environment as
//! `object_store` reads them (`AWS_ENDPOINT_URL`, `AWS_REGION`, `AWS_ACCESS_KEY_ID`,
//! `AWS_SECRET_ACCESS_KEY`, `AWS_SESSION_TOKEN`, and `AWS_ALLOW_HTTP=true` for a plain-HTTP
//! endpoint on a local network). Keys are `PREFIX/objects/AB/CDEF…` for hash `ABCDEF…`, the
//! layout of the local store, so a data root can be copied into a bucket as it is.

use object_store::aws::{AmazonS3, AmazonS3Builder, AmazonS3ConfigKey};
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, PutPayload};

use crate::blob::{BlobStore, sha256_hex, valid_hash};
use crate::error::{Result, ScreenError};

/// Blobs in a bucket.
pub struct S3Store {
    store: AmazonS3,
    bucket: String,
    prefix: String,
    rt: tokio::runtime::Runtime,
}

impl std::fmt::Debug for S3Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "S3Store({})", self.describe())
    }
}

fn s3_error(what: impl Into<String>, e: object_store::Error) -> ScreenError {
    ScreenError::Store {
        what: what.into(),
        source: Box::new(e),
    }
}

impl S3Store {
    /// The store at `s3://BUCKET[/PREFIX]`, configured from the environment.
    pub fn open(location: &str) -> Result<Self> {
        Self::open_with(location, &[])
    }

    /// The store at `s3://BUCKET[/PREFIX]`, configured from the environment and then from
    /// `options`: `object_store`'s configuration keys (`aws_endpoint`, `aws_region`,
    /// `aws_access_key_id`, `aws_secret_access_key`, `aws_allow_http`, …) with their values.
    pub fn open_with(location: &str, options: &[(&str, &str)]) -> Result<Self> {
        let rest = location.strip_prefix("s3://").ok_or_else(|| {
            ScreenError::invalid(format!("data location '{location}'"), "not s3://BUCKET/…")
        })?;
        let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
        if bucket.is_empty() {
            return Err(ScreenError::invalid(
                format!("data location '{location}'"),
                "names no bucket",
            ));
        }
        let mut builder = AmazonS3Builder::from_env().with_bucket_name(bucket);
        for (key, value) in options {
            let key: AmazonS3ConfigKey = key
                .parse()
                .map_err(|e| s3_error(format!("option '{key}' of the S3 store {location}"), e))?;
            builder = builder.with_config(key, *value);
        }
        let store = builder
            .build()
            .map_err(|e| s3_error(format!("the S3 store {location}"), e))?;
        // The store's own small runtime: the trait is blocking, called from job threads.
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("phyllo-s3")
            .enable_all()
            .build()
            .map_err(|e| ScreenError::io("create", "the S3 store's runtime", e))?;
        Ok(Self {
            store,
            bucket: bucket.to_string(),
            prefix: prefix.trim_matches('/').to_string(),
            rt,
        })
    }

    fn key(&self, hash: &str) -> ObjectPath {
        let tail = format!("objects/{}/{}", &hash[..2], &hash[2..]);
        if self.prefix.is_empty() {
            ObjectPath::from(tail)
        } else {
            ObjectPath::from(format!("{}/{tail}", self.prefix))
        }
    }

    /// Runs a request to completion; refuses to block a thread of an async runtime.
    fn wait<T>(&self, f: impl std::future::Future<Output = T>) -> Result<T> {
        if tokio::runtime::Handle::try_current().is_ok() {
            return Err(ScreenError::invalid(
                "the S3 store",
                "called from an async task (its calls block: use a blocking thread)",
            ));
        }
        Ok(self.rt.block_on(f))
    }

    /// Whether the bucket answers (a listing of at most one key under the prefix).
    pub fn check(&self) -> Result<()> {
        let prefix = (!self.prefix.is_empty()).then(|| ObjectPath::from(self.prefix.as_str()));
        self.wait(self.store.list_with_delimiter(prefix.as_ref()))?
            .map(|_| ())
            .map_err(|e| s3_error(format!("listing {}", self.describe()), e))
    }
}

impl BlobStore for S3Store {
    fn put(&self, bytes: &[u8]) -> Result<String> {
        let hash = sha256_hex(bytes);
        let key = self.key(&hash);
        if self.wait(self.store.head(&key))?.is_ok() {
            return Ok(hash);
        }
        // A PUT is atomic: a crash leaves the whole object or none.
        self.wait(self.store.put(&key, PutPayload::from(bytes.to_vec())))?
            .map_err(|e| s3_error(format!("writing {key} to {}", self.describe()), e))?;
        Ok(hash)
    }

    fn get(&self, hash: &str) -> Result<Vec<u8>> {
        valid_hash(hash)?;
        let key = self.key(hash);
        let bytes = self
            .wait(async {
                match self.store.get(&key).await {
                    Ok(r) => r.bytes().await,
                    Err(e) => Err(e),
                }
            })?
            .map_err(|e| s3_error(format!("reading {key} from {}", self.describe()), e))?;
        let actual = sha256_hex(&bytes);
        if actual != hash {
            return Err(ScreenError::Corrupt {
                hash: hash.to_string(),
                actual,
            });
        }
        Ok(bytes.to_vec())
    }

    fn contains(&self, hash: &str) -> bool {
        valid_hash(hash).is_ok()
            && self
                .wait(self.store.head(&self.key(hash)))
                .is_ok_and(|r| r.is_ok())
    }

    fn free_bytes(&self) -> Option<u64> {
        None
    }

    fn describe(&self) -> String {
        if self.prefix.is_empty() {
            format!("s3://{}", self.bucket)
        } else {
            format!("s3://{}/{}", self.bucket, self.prefix)
        }
    }
}
