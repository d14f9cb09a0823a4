//! The twinvault store: content-addressed objects (BLAKE3, zstd, verified on every
//! read) under a sled index of assets, epochs, versions, refs, defect tracks and a
//! hash-chained audit log; history queries, `fsck`, `gc` and Parquet export.
//!
//! ```
//! use twinvault_schema::record::{AssetKind, TwinVersion};
//! use twinvault_store::{NewVersion, Store};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let store = Store::init(dir.path()).unwrap();
//! store.create_asset("river-bridge", AssetKind::Bridge, "River bridge", "authority").unwrap();
//! let first = store
//!     .commit(NewVersion {
//!         asset: "river-bridge",
//!         version: TwinVersion { valid_time: 1_800_000_000, message: "as built".into(), ..Default::default() },
//!         branch: Some("main"),
//!         defects: None,
//!         actor: "authority",
//!     })
//!     .unwrap();
//! assert_eq!(store.resolve("river-bridge", "main").unwrap(), first.id);
//! assert_eq!(store.as_of("river-bridge", 1_900_000_000).unwrap().unwrap().0, first.id);
//! assert!(store.fsck().unwrap().is_clean());
//! ```

mod audit;
pub mod backend;
pub mod bricks;
mod commit;
mod concessions;
mod error;
mod export;
mod fsck;
mod gc;
mod graph;
mod history;
mod jobs;
mod keys;
mod knowledge;
mod objects;
mod parallel;
mod pending;
mod store;
pub mod tiles;
pub mod tokens;
mod tracks;

pub use commit::{Committed, NewVersion};
pub use error::{Result, StoreError};
pub use export::ExportedTable;
pub use fsck::FsckReport;
pub use gc::{GcPolicy, GcReport};
pub use history::VersionDiff;
pub use jobs::{AssetCheck, JOB_ID_LEN, job_is_final};
pub use keys::RefKind;
pub use objects::{Objects, WriteStats};
pub use store::{RefEntry, STORE_FORMAT, Store, asset_id_for};
pub use tokens::{Role, TokenCheck, TokenInfo};
