//! Jobs: the thin layer that loads records from the store, calls the pure
//! algorithms and commits a version (or writes files), replayable from the
//! inputs and parameters the version records.

pub mod epoch;
pub mod reconstruct;
pub mod registration;
pub mod render;
pub mod stored;
pub mod update;

pub use reconstruct::{JobReport, MetricValue, ReconstructJob, run_reconstruct};
pub use registration::{RegisteredVersion, VersionChoice};
pub use render::{depth_png_mm, load_version_field, render_version};
pub use stored::{read_field, write_field};
pub use update::{UpdateJob, UpdateOptions, UpdateReport, run_update};
