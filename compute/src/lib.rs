//! Pure algorithms of the twin pipeline (`freq`, `field`, `mesh`, `localize`,
//! `change`, `fusion`, `metrics`) and the jobs that bind them to the store.
//!
//! Algorithms take and return in-memory types and never touch the store; jobs
//! load records, call them and commit a version. The algorithms arrive with the
//! reconstruction and update issues.
//!
//! ```
//! assert_eq!(twinvault_compute::CODE_VERSION, env!("CARGO_PKG_VERSION"));
//! ```

mod error;
pub mod field;
pub mod freq;
pub mod inputs;
pub mod jobs;
pub mod mesh;
pub mod metrics;
pub mod reconstruct;
pub mod stereo;

/// Recorded in every job's `code_version`, so a version says what produced it.
pub const CODE_VERSION: &str = env!("CARGO_PKG_VERSION");

pub use error::{ComputeError, Result};
