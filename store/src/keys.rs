//! Byte layouts of sled keys. Big-endian integers (signed ones with the sign bit
//! flipped) so that sled's byte order is numeric order and prefix scans select one
//! asset or one track.

use twinvault_schema::ObjectId;

pub(crate) const ASSET_ID_LEN: usize = 16;
pub(crate) type AssetId = [u8; ASSET_ID_LEN];

/// Sortable bytes of a signed time.
pub(crate) fn time_key(t: i64) -> [u8; 8] {
    ((t as u64) ^ (1 << 63)).to_be_bytes()
}

pub(crate) fn time_from_key(bytes: &[u8]) -> i64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[..8]);
    (u64::from_be_bytes(b) ^ (1 << 63)) as i64
}

pub(crate) fn concat(parts: &[&[u8]]) -> Vec<u8> {
    let mut key = Vec::with_capacity(parts.iter().map(|p| p.len()).sum());
    for p in parts {
        key.extend_from_slice(p);
    }
    key
}

/// Ref kinds, as they are spelled in `refs` keys and on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RefKind {
    /// Moves forward with each commit (`main`).
    Branch,
    /// Fixed forever once set.
    Tag,
    /// A named version (for example `accepted-2027`) that an owner may move.
    Name,
}

impl RefKind {
    pub(crate) fn byte(self) -> u8 {
        match self {
            RefKind::Branch => b'h',
            RefKind::Tag => b't',
            RefKind::Name => b'n',
        }
    }

    pub(crate) fn from_byte(b: u8) -> Option<Self> {
        match b {
            b'h' => Some(RefKind::Branch),
            b't' => Some(RefKind::Tag),
            b'n' => Some(RefKind::Name),
            _ => None,
        }
    }

    pub fn prefix(self) -> &'static str {
        match self {
            RefKind::Branch => "heads",
            RefKind::Tag => "tags",
            RefKind::Name => "names",
        }
    }
}

pub(crate) fn ref_key(asset: &AssetId, kind: RefKind, name: &str) -> Vec<u8> {
    concat(&[asset, &[kind.byte()], name.as_bytes()])
}

pub(crate) fn timeline_key(asset: &AssetId, valid_time: i64, version: &ObjectId) -> Vec<u8> {
    concat(&[asset, &time_key(valid_time), version.as_bytes()])
}

pub(crate) fn track_key(asset: &AssetId, track: u64) -> Vec<u8> {
    concat(&[asset, &track.to_be_bytes()])
}

/// The head of a `versions` tree value: enough for GC and listings without
/// decoding the record, which follows it. Version records live in the index, not
/// the object backend, so that a commit costs one fsync of sled and nothing more;
/// they are content-addressed all the same (the key is the record's hash).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct VersionEntry {
    pub asset: AssetId,
    pub valid_time: i64,
    pub recorded_at: i64,
}

impl VersionEntry {
    pub(crate) const LEN: usize = ASSET_ID_LEN + 16;

    /// The entry followed by the version record's canonical bytes.
    pub(crate) fn encode_with(&self, record: &[u8]) -> Vec<u8> {
        concat(&[
            &self.asset,
            &time_key(self.valid_time),
            &time_key(self.recorded_at),
            record,
        ])
    }

    pub(crate) fn decode(bytes: &[u8]) -> Option<Self> {
        if bytes.len() < Self::LEN {
            return None;
        }
        let mut asset = [0u8; ASSET_ID_LEN];
        asset.copy_from_slice(&bytes[..ASSET_ID_LEN]);
        Some(Self {
            asset,
            valid_time: time_from_key(&bytes[ASSET_ID_LEN..]),
            recorded_at: time_from_key(&bytes[ASSET_ID_LEN + 8..]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_keys_sort_numerically() {
        let times = [i64::MIN, -5, -1, 0, 1, 1_700_000_000, i64::MAX];
        for w in times.windows(2) {
            assert!(time_key(w[0]) < time_key(w[1]));
        }
        for t in times {
            assert_eq!(time_from_key(&time_key(t)), t);
        }
        let e = VersionEntry {
            asset: [3; 16],
            valid_time: -7,
            recorded_at: 99,
        };
        assert_eq!(VersionEntry::decode(&e.encode_with(b"record")), Some(e));
    }
}
