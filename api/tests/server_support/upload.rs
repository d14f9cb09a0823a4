//! Building upload streams: a file cut into chunks, each with its BLAKE3 hash.

use twinvault_schema::api::UploadChunk;

pub fn chunks(asset: &str, name: &str, data: &[u8], size: usize) -> Vec<UploadChunk> {
    let file_hash = blake3::hash(data).to_hex().to_string();
    data.chunks(size)
        .enumerate()
        .map(|(i, part)| UploadChunk {
            asset: asset.into(),
            file_name: name.into(),
            file_hash: file_hash.clone(),
            file_size: data.len() as u64,
            offset: (i * size) as u64,
            data: part.to_vec(),
            chunk_hash: blake3::hash(part).to_hex().to_string(),
        })
        .collect()
}

/// Deterministic bytes that differ per `seed`.
pub fn file(seed: u8, len: usize) -> Vec<u8> {
    (0..len)
        .map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed))
        .collect()
}
