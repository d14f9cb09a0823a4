//! Defect segmentation, 3-D quantification, tracking across epochs, rating rules,
//! retrieval of code provisions, and report writing and verification.
//!
//! This slice holds the segmenters (`segment`: classical filters, and a crack
//! U-Net trained on CrackForest run through ONNX Runtime), the measurement of masks
//! in 3-D (`quantify`), the association of defects over epochs (`track`), the
//! rating of one measured defect against provisions held as data (`rate`), the
//! project's knowledge base (`knowledge`) and its retrievers (`retrieve`: exact
//! BM25, all-MiniLM-L6-v2 cosine through ONNX Runtime in memory or from the
//! store's LanceDB knowledge table, and their rank fusion), the
//! grounded report with its verifier (`report`) and the scores of reports
//! (`metrics`: ROUGE-L, BLEU-4, rating and citation accuracy), lifecycle analytics
//! (`analytics`: condition-state Markov chains, growth fits, the condition index)
//! and contract compliance (`compliance`: deadlines, deductions, condition floors,
//! handback outlook). Every algorithm is a pure function over in-memory types;
//! jobs bind them to the store; the LanceDB table is the one store of its own.
//!
//! ```
//! assert!(twinvault_diagnose::DEFECT_CLASSES.contains(&"crack"));
//! ```

pub mod analytics;
pub mod compliance;
mod error;
pub mod knowledge;
pub mod metrics;
mod onnx_runtime;
pub mod quantify;
pub mod raster;
pub mod rate;
pub mod report;
pub mod retrieve;
pub mod segment;
pub mod synthetic;
pub mod track;

pub use error::{Error, Result};

/// A defect's class.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum DefectClass {
    Crack,
    Spalling,
    ExposedRebar,
    Corrosion,
    Efflorescence,
}

impl DefectClass {
    /// The class as reports spell it (one of [`DEFECT_CLASSES`]).
    pub fn as_str(self) -> &'static str {
        match self {
            DefectClass::Crack => "crack",
            DefectClass::Spalling => "spalling",
            DefectClass::ExposedRebar => "exposed_rebar",
            DefectClass::Corrosion => "corrosion",
            DefectClass::Efflorescence => "efflorescence",
        }
    }

    /// The class spelled `s`, if it is one.
    pub fn parse(s: &str) -> Option<Self> {
        [
            DefectClass::Crack,
            DefectClass::Spalling,
            DefectClass::ExposedRebar,
            DefectClass::Corrosion,
            DefectClass::Efflorescence,
        ]
        .into_iter()
        .find(|c| c.as_str() == s)
    }
}

/// Defect classes the diagnosis recognises, as reports spell them.
pub const DEFECT_CLASSES: [&str; 5] = [
    "crack",
    "spalling",
    "exposed_rebar",
    "corrosion",
    "efflorescence",
];
