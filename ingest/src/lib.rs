//! Readers and validators that bring inspection data into the store: images,
//! `transforms.json`, COLMAP text models, glTF/GLB, PLY, LAS and knowledge documents.
//!
//! The readers arrive with the ingest issue; this crate fixes their place in the
//! dependency graph (schema, store) so later work does not move code between crates.
//!
//! ```
//! assert!(twinvault_ingest::SUPPORTED_EPOCH_FORMATS.contains(&"transforms.json"));
//! ```

/// Camera-model formats an epoch folder may hold, as the CLI names them.
pub const SUPPORTED_EPOCH_FORMATS: [&str; 2] = ["transforms.json", "colmap-text"];
