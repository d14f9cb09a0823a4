//! Defect segmentation, 3-D quantification, tracking across epochs, rating rules,
//! retrieval of code provisions (LanceDB), and report writing and verification.
//!
//! These arrive with the diagnosis issue; the crate fixes its place in the graph.
//!
//! ```
//! assert!(twinvault_diagnose::DEFECT_CLASSES.contains(&"crack"));
//! ```

/// Defect classes the diagnosis recognises, as reports spell them.
pub const DEFECT_CLASSES: [&str; 5] = [
    "crack",
    "spalling",
    "exposed_rebar",
    "corrosion",
    "efflorescence",
];
