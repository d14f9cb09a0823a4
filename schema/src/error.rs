use crate::record::RecordKind;

/// Errors of decoding records and parsing domain values.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    #[error(
        "record was written by schema version {found}, newer than this build's {supported}; upgrade twinvault to read it"
    )]
    FutureSchema { found: u32, supported: u32 },
    #[error("expected a {expected:?} record, found {found:?}")]
    WrongKind {
        expected: RecordKind,
        found: RecordKind,
    },
    #[error("not a twinvault record: {0}")]
    NotARecord(String),
    #[error("record body of kind {kind:?} does not decode: {source}")]
    Body {
        kind: RecordKind,
        source: prost::DecodeError,
    },
    #[error("invalid {field} {value:?}: {reason}")]
    Invalid {
        field: &'static str,
        value: String,
        reason: String,
    },
}

pub type Result<T, E = SchemaError> = std::result::Result<T, E>;
