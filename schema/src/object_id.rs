use std::fmt;
use std::str::FromStr;

use crate::SchemaError;
use crate::record::ObjectRef;

/// A content address: the BLAKE3-256 hash of an object's canonical bytes.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ObjectId([u8; 32]);

impl ObjectId {
    pub const LEN: usize = 32;

    /// The id of `bytes`.
    pub fn of(bytes: &[u8]) -> Self {
        Self(*blake3::hash(bytes).as_bytes())
    }

    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    pub fn from_slice(bytes: &[u8]) -> Result<Self, SchemaError> {
        let array: [u8; 32] = bytes.try_into().map_err(|_| SchemaError::Invalid {
            field: "object ref",
            value: hex::encode(bytes),
            reason: format!("expected 32 bytes, found {}", bytes.len()),
        })?;
        Ok(Self(array))
    }

    pub fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    pub fn to_hex(&self) -> String {
        hex::encode(self.0)
    }

    /// The first 12 hex digits, as shown in logs and tables.
    pub fn short(&self) -> String {
        self.to_hex()[..12].to_string()
    }

    pub fn to_ref(&self) -> ObjectRef {
        ObjectRef {
            hash: self.0.to_vec(),
        }
    }

    /// The id named by an optional `ObjectRef` field; `None` when the field is unset.
    pub fn from_ref(r: Option<&ObjectRef>) -> Result<Option<Self>, SchemaError> {
        r.map(|r| Self::from_slice(&r.hash)).transpose()
    }
}

/// The hex digits an optional `ObjectRef` field holds, as listings print them;
/// `None` when the field is unset. (Unlike [`ObjectId::from_ref`], it does not
/// check the length: a listing shows what is there.)
pub fn ref_hex(r: Option<&ObjectRef>) -> Option<String> {
    r.map(|r| hex::encode(&r.hash))
}

impl fmt::Display for ObjectId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_hex())
    }
}

impl fmt::Debug for ObjectId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ObjectId({})", self.short())
    }
}

impl FromStr for ObjectId {
    type Err = SchemaError;

    fn from_str(s: &str) -> Result<Self, SchemaError> {
        let bytes = hex::decode(s).map_err(|e| SchemaError::Invalid {
            field: "object id",
            value: s.to_string(),
            reason: e.to_string(),
        })?;
        Self::from_slice(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trip() {
        let id = ObjectId::of(b"twin");
        assert_eq!(id.to_hex().parse::<ObjectId>().unwrap(), id);
        assert!("abc".parse::<ObjectId>().is_err());
        assert!(ObjectId::from_slice(&[0; 31]).is_err());
    }
}
