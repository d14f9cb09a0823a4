//! The one error type of compute's jobs: what a job met, naming the record,
//! the field and the reason, as it reaches an operator's terminal.

use twinvault_schema::SchemaError;
use twinvault_store::StoreError;

use crate::field::TrainError;

/// Everything a job can refuse or fail at; nothing is stored when one is returned.
#[derive(Debug, thiserror::Error)]
pub enum ComputeError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Schema(#[from] SchemaError),
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
    #[error("reconstructing epoch {epoch} of {asset:?}")]
    Train {
        asset: String,
        epoch: String,
        #[source]
        source: TrainError,
    },
    #[error(
        "could not register epoch {epoch} against the twin ({registered} of {images} images registered, too few), e.g. image {image}; nothing was stored"
    )]
    NotRegistered {
        epoch: String,
        image: String,
        registered: usize,
        images: usize,
        #[source]
        source: crate::localize::LocalizeError,
    },
    #[error("updating {asset:?} with epoch {epoch}")]
    Update {
        asset: String,
        epoch: String,
        #[source]
        source: TrainError,
    },
    #[error(
        "asset {0:?} has no reference geometry (mesh or point cloud) to take the reconstruction bounds from: give --bounds x0,y0,z0,x1,y1,z1"
    )]
    NoBounds(String),
    #[error("{0} holds non-finite values; nothing was stored")]
    NonFinite(String),
    #[error("the job was cancelled; nothing was stored")]
    Cancelled,
    #[error(
        "no GPU adapter found ({tried}); to run without a GPU install Mesa's lavapipe CPU Vulkan driver (Debian: apt-get install mesa-vulkan-drivers, as tools/setup.sh does)"
    )]
    NoGpuAdapter { tried: String },
    #[error("GPU: {0}")]
    Gpu(String),
}

impl ComputeError {
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            what: what.into(),
            reason: reason.into(),
        }
    }
}

/// The result of a job.
pub type Result<T, E = ComputeError> = std::result::Result<T, E>;
