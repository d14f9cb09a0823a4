//! The `Record` envelope: schema version + kind + body.

use prost::Message;

use crate::error::{Result, SchemaError};
use crate::record::{self, Record, RecordKind};

/// The schema release this build writes. Bump it when a record gains a field whose
/// absence an older reader would misinterpret; readers accept every version up to
/// their own.
pub const SCHEMA_VERSION: u32 = 1;

/// A message that is stored as a record of one kind.
pub trait StoredRecord: Message + Default {
    const KIND: RecordKind;
}

macro_rules! stored {
    ($($ty:ident => $kind:ident),* $(,)?) => {
        $(impl StoredRecord for record::$ty {
            const KIND: RecordKind = RecordKind::$kind;
        })*
    };
}

stored! {
    Asset => Asset,
    Concession => Concession,
    Epoch => Epoch,
    Image => Image,
    FieldTree => FieldTree,
    Brick => Brick,
    MeshTree => MeshTree,
    MeshTile => MeshTile,
    TwinVersion => TwinVersion,
    DefectSet => DefectSet,
    DefectTrack => DefectTrack,
    Job => Job,
    AuditEntry => AuditEntry,
    ChangeMask => ChangeMask,
    KnowledgeDoc => KnowledgeDoc,
    PointSet => PointSet,
}

/// The canonical bytes of `record`: prost encodes fields in number order and this
/// schema has no maps, so equal records give equal bytes and equal hashes.
pub fn encode_record<R: StoredRecord>(record: &R) -> Vec<u8> {
    Record {
        schema_version: SCHEMA_VERSION,
        kind: R::KIND as i32,
        body: record.encode_to_vec(),
    }
    .encode_to_vec()
}

fn open_envelope(bytes: &[u8]) -> Result<(RecordKind, Record)> {
    let envelope =
        Record::decode(bytes).map_err(|e| SchemaError::NotARecord(format!("envelope: {e}")))?;
    if envelope.schema_version == 0 {
        return Err(SchemaError::NotARecord("schema_version is 0".into()));
    }
    if envelope.schema_version > SCHEMA_VERSION {
        return Err(SchemaError::FutureSchema {
            found: envelope.schema_version,
            supported: SCHEMA_VERSION,
        });
    }
    let kind = RecordKind::try_from(envelope.kind)
        .ok()
        .filter(|k| *k != RecordKind::Unspecified)
        .ok_or_else(|| SchemaError::NotARecord(format!("unknown kind {}", envelope.kind)))?;
    Ok((kind, envelope))
}

/// The kind of the record in `bytes`, checking the envelope only.
pub fn peek_kind(bytes: &[u8]) -> Result<RecordKind> {
    open_envelope(bytes).map(|(kind, _)| kind)
}

/// Decodes a record of type `R`, refusing other kinds and future schema versions.
pub fn decode_record<R: StoredRecord>(bytes: &[u8]) -> Result<R> {
    let (kind, envelope) = open_envelope(bytes)?;
    if kind != R::KIND {
        return Err(SchemaError::WrongKind {
            expected: R::KIND,
            found: kind,
        });
    }
    R::decode(envelope.body.as_slice()).map_err(|source| SchemaError::Body { kind, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Epoch, TwinVersion};

    #[test]
    fn refuses_future_schema_and_wrong_kind() {
        let future = Record {
            schema_version: SCHEMA_VERSION + 1,
            kind: RecordKind::Epoch as i32,
            body: vec![],
        }
        .encode_to_vec();
        let err = decode_record::<Epoch>(&future).unwrap_err();
        assert!(
            matches!(err, SchemaError::FutureSchema { found, .. } if found == SCHEMA_VERSION + 1)
        );
        assert!(err.to_string().contains("newer than this build"));

        let epoch = encode_record(&Epoch::default());
        assert!(matches!(
            decode_record::<TwinVersion>(&epoch),
            Err(SchemaError::WrongKind { .. })
        ));
        assert!(matches!(
            peek_kind(b"\xff\xff\xff"),
            Err(SchemaError::NotARecord(_))
        ));
    }

    proptest::proptest! {
        #[test]
        fn equal_records_encode_equal(date in "[0-9]{4}-[0-9]{2}-[0-9]{2}", source in ".*") {
            let a = Epoch { date: date.clone(), source: source.clone(), ..Default::default() };
            let b = Epoch { date, source, ..Default::default() };
            proptest::prop_assert_eq!(encode_record(&a), encode_record(&b));
            let back: Epoch = decode_record(&encode_record(&a)).unwrap();
            proptest::prop_assert_eq!(back, a);
        }
    }
}
