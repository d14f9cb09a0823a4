//! Record messages, the gRPC API, domain types and Arrow table schemas of twinvault.
//!
//! Every stored record is a protobuf message from `protos/` inside a versioned
//! [`record::Record`] envelope; [`encode_record`] and [`decode_record`] are the only
//! way in and out, so that a reader refuses a record from a future schema instead
//! of misreading it.
//!
//! ```
//! use twinvault_schema::{decode_record, encode_record, ObjectId, record::Epoch};
//!
//! let epoch = Epoch { date: "2027-04-01".into(), ..Default::default() };
//! let bytes = encode_record(&epoch);
//! let id = ObjectId::of(&bytes);
//! let back: Epoch = decode_record(&bytes).unwrap();
//! assert_eq!(back.date, "2027-04-01");
//! assert_eq!(id, ObjectId::of(&encode_record(&back)));
//! ```

pub mod arrow;
pub mod camera;
mod envelope;
mod error;
mod grid;
pub mod labels;
mod object_id;
pub mod time;

pub use envelope::{SCHEMA_VERSION, StoredRecord, decode_record, encode_record, peek_kind};
pub use error::{Result, SchemaError};
pub use grid::{Grid, Mesh, PointCloud};
pub use object_id::{ObjectId, ref_hex};

/// Generated code, nested as the proto packages are so cross-package paths resolve.
#[allow(missing_debug_implementations, clippy::all)]
mod proto {
    pub mod twinvault {
        pub mod record {
            pub mod v1 {
                include!(concat!(env!("OUT_DIR"), "/twinvault.record.v1.rs"));
            }
        }
        pub mod api {
            pub mod v1 {
                include!(concat!(env!("OUT_DIR"), "/twinvault.api.v1.rs"));
            }
        }
    }
}

/// Stored record messages (`twinvault.record.v1`).
pub use proto::twinvault::record::v1 as record;

/// gRPC API messages and services (`twinvault.api.v1`).
pub use proto::twinvault::api::v1 as api;

/// The encoded `FileDescriptorSet` of every proto file, for gRPC reflection and the
/// field-number lock.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/twinvault_descriptor.bin"));
