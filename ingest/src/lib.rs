//! Readers and validators that bring inspection data into the store (images,
//! `transforms.json`, COLMAP text models, glTF/GLB, PLY, LAS, knowledge documents),
//! the writers that take it back out, and the project's synthetic scenes.
//!
//! Every reader validates what it reads and names the file, the field and the
//! reason when it refuses something.
//!
//! ```
//! use twinvault_ingest::IngestError;
//! let err = IngestError::invalid(std::path::Path::new("a.json"), "frames", "is empty");
//! assert_eq!(err.to_string(), "a.json: frames: is empty");
//! ```

pub mod cameras;
pub mod epoch;
mod error;
pub mod geometry;
pub mod images;
pub mod knowledge;
pub mod reference;
pub mod synth;

pub use epoch::{EpochReport, ingest_epoch};
pub use error::{IngestError, Result};
