//! Pagination: page sizes (AIP-158: 0 means the default, larger ones are clamped)
//! and opaque page tokens that name where the next page starts.

use tonic::Status;

use super::status::invalid;

pub(crate) const DEFAULT_PAGE: usize = 50;
pub(crate) const MAX_PAGE: usize = 1000;

pub(crate) fn size(requested: u32) -> usize {
    match requested as usize {
        0 => DEFAULT_PAGE,
        n => n.min(MAX_PAGE),
    }
}

/// Encodes a cursor as a token: hex, so that clients treat it as opaque.
pub(crate) fn encode(cursor: &str) -> String {
    hex::encode(cursor)
}

/// Decodes a token of [`encode`]; "" is the first page.
pub(crate) fn decode(token: &str) -> Result<Option<String>, Status> {
    if token.is_empty() {
        return Ok(None);
    }
    let bytes = hex::decode(token).map_err(|_| invalid("page_token", "not a token of this API"))?;
    String::from_utf8(bytes)
        .map(Some)
        .map_err(|_| invalid("page_token", "not a token of this API"))
}
