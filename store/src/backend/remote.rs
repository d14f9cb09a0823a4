//! Objects in any `object_store` store: S3-compatible buckets (feature `s3`), the
//! in-memory store, or a local file tree. The store's API is async; this backend
//! runs it on a runtime of its own so the rest of twinvault stays synchronous and
//! can call it from inside another runtime without nesting.

use std::sync::Arc;
use std::time::SystemTime;

use futures::TryStreamExt;
use object_store::path::Path;
use object_store::{ObjectStore, ObjectStoreExt, PutMode, PutOptions, PutPayload};
use twinvault_schema::ObjectId;

use super::{ObjectBackend, ObjectMeta};
use crate::{Result, StoreError};

pub struct ObjectStoreBackend {
    store: Arc<dyn ObjectStore>,
    prefix: Path,
    runtime: tokio::runtime::Runtime,
    name: String,
}

impl std::fmt::Debug for ObjectStoreBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectStoreBackend")
            .field("name", &self.name)
            .field("prefix", &self.prefix.as_ref())
            .finish()
    }
}

impl ObjectStoreBackend {
    /// Objects under `prefix` of `store`; `name` says where, in messages
    /// (`s3://bucket`, `memory`).
    pub fn new(store: Arc<dyn ObjectStore>, prefix: &str, name: impl Into<String>) -> Result<Self> {
        let name = name.into();
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(|e| StoreError::Backend {
                backend: name.clone(),
                reason: format!("starting its runtime: {e}"),
            })?;
        Ok(Self {
            store,
            prefix: Path::from(prefix),
            runtime,
            name,
        })
    }

    /// An S3-compatible bucket configured from the usual `AWS_*` environment
    /// variables (endpoint, region, credentials).
    #[cfg(feature = "s3")]
    pub fn s3_from_env(bucket: &str, prefix: &str) -> Result<Self> {
        let store = object_store::aws::AmazonS3Builder::from_env()
            .with_bucket_name(bucket)
            .build()
            .map_err(|e| StoreError::Backend {
                backend: format!("s3://{bucket}"),
                reason: e.to_string(),
            })?;
        Self::new(Arc::new(store), prefix, format!("s3://{bucket}"))
    }

    fn path_of(&self, id: &ObjectId) -> Path {
        let hex = id.to_hex();
        self.prefix.clone().join(&hex[..2]).join(&hex[2..])
    }

    fn block_on<T: Send + 'static>(
        &self,
        fut: impl std::future::Future<Output = object_store::Result<T>> + Send + 'static,
    ) -> Result<T> {
        let handle = self.runtime.spawn(fut);
        futures::executor::block_on(handle)
            .map_err(|e| self.error(format!("task failed: {e}")))?
            .map_err(|e| self.error(e.to_string()))
    }

    fn error(&self, reason: String) -> StoreError {
        StoreError::Backend {
            backend: self.name.clone(),
            reason,
        }
    }
}

impl ObjectBackend for ObjectStoreBackend {
    fn put_many(&self, objects: &[(ObjectId, &[u8])]) -> Result<usize> {
        let jobs: Vec<(Path, PutPayload)> = objects
            .iter()
            .map(|(id, bytes)| (self.path_of(id), PutPayload::from(bytes.to_vec())))
            .collect();
        let store = self.store.clone();
        self.block_on(async move {
            let mut written = 0;
            for (path, payload) in jobs {
                let opts = PutOptions {
                    mode: PutMode::Create,
                    ..Default::default()
                };
                match store.put_opts(&path, payload, opts).await {
                    Ok(_) => written += 1,
                    // Content-addressed: an existing object already holds these bytes.
                    Err(object_store::Error::AlreadyExists { .. }) => {}
                    Err(e) => return Err(e),
                }
            }
            Ok(written)
        })
    }

    fn get(&self, id: &ObjectId) -> Result<Option<Vec<u8>>> {
        let (store, path) = (self.store.clone(), self.path_of(id));
        self.block_on(async move {
            match store.get(&path).await {
                Ok(result) => Ok(Some(result.bytes().await?.to_vec())),
                Err(object_store::Error::NotFound { .. }) => Ok(None),
                Err(e) => Err(e),
            }
        })
    }

    fn meta(&self, id: &ObjectId) -> Result<Option<ObjectMeta>> {
        let (store, path) = (self.store.clone(), self.path_of(id));
        self.block_on(async move {
            match store.head(&path).await {
                Ok(meta) => Ok(Some(ObjectMeta {
                    stored_bytes: meta.size,
                    modified: SystemTime::from(meta.last_modified),
                })),
                Err(object_store::Error::NotFound { .. }) => Ok(None),
                Err(e) => Err(e),
            }
        })
    }

    fn delete(&self, id: &ObjectId) -> Result<()> {
        let (store, path) = (self.store.clone(), self.path_of(id));
        self.block_on(async move {
            match store.delete(&path).await {
                Ok(()) | Err(object_store::Error::NotFound { .. }) => Ok(()),
                Err(e) => Err(e),
            }
        })
    }

    fn list(&self) -> Result<Vec<ObjectId>> {
        let (store, prefix) = (self.store.clone(), self.prefix.clone());
        let metas: Vec<object_store::ObjectMeta> =
            self.block_on(async move { store.list(Some(&prefix)).try_collect().await })?;
        let prefix_parts = self.prefix.parts().count();
        Ok(metas
            .iter()
            .filter_map(|m| {
                let parts: Vec<_> = m.location.parts().skip(prefix_parts).collect();
                match parts.as_slice() {
                    [a, b] => format!("{}{}", a.as_ref(), b.as_ref()).parse().ok(),
                    _ => None,
                }
            })
            .collect())
    }

    fn location(&self, id: Option<&ObjectId>) -> String {
        match id {
            Some(id) => format!("{}/{}", self.name, self.path_of(id)),
            None => format!("{}/{}", self.name, self.prefix),
        }
    }
}
