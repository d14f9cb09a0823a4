//! The Epochs service: image files uploaded in BLAKE3-checked chunks, resumable
//! after a dropped stream; each stored file enters the audit chain.

use std::collections::BTreeMap;

use tonic::{Request, Response, Status, Streaming};
use twinvault_schema::api::epochs_server::Epochs;
use twinvault_schema::api::{
    UploadChunk, UploadImagesResponse, UploadStatusRequest, UploadStatusResponse, UploadedFile,
};

use super::Shared;
use super::auth::{Action, Caller};
use super::staging::{self, Appended, MAX_CHUNK, MAX_FILE, Slot};
use super::status::{blocking, invalid, required};

#[derive(Debug, Clone)]
pub struct EpochsService(pub(crate) Shared);

/// Checks a chunk on its own, before anything of it is written.
fn check_chunk(chunk: &UploadChunk) -> Result<(), Status> {
    required("asset", &chunk.asset)?;
    required("file_name", &chunk.file_name)?;
    if chunk.file_size == 0 || chunk.file_size > MAX_FILE {
        return Err(invalid(
            "file_size",
            format!("{}: 1..={MAX_FILE}", chunk.file_size),
        ));
    }
    if chunk.data.len() > MAX_CHUNK {
        return Err(invalid(
            "data",
            format!("chunk of {} bytes exceeds {MAX_CHUNK}", chunk.data.len()),
        ));
    }
    let end = chunk.offset.checked_add(chunk.data.len() as u64);
    if end.is_none_or(|end| end > chunk.file_size) {
        return Err(invalid("offset", "chunk runs past file_size"));
    }
    let hash = staging::parse_hash("chunk_hash", &chunk.chunk_hash)?;
    if twinvault_schema::ObjectId::of(&chunk.data) != hash {
        return Err(Status::data_loss(format!(
            "chunk_hash: chunk at offset {} of {} does not match its data",
            chunk.offset, chunk.file_name
        )));
    }
    Ok(())
}

#[tonic::async_trait]
impl Epochs for EpochsService {
    async fn upload_images(
        &self,
        request: Request<Streaming<UploadChunk>>,
    ) -> Result<Response<UploadImagesResponse>, Status> {
        let caller = Caller::of(&request)?;
        caller.may(Action::WriteEpochs)?;
        let mut stream = request.into_inner();
        let mut files: BTreeMap<String, (UploadedFile, Option<Slot>)> = BTreeMap::new();
        // A dropped stream ends here with an error; what it delivered stays staged.
        while let Some(chunk) = stream.message().await? {
            check_chunk(&chunk)?;
            let hash = staging::parse_hash("file_hash", &chunk.file_hash)?;
            // Keyed by asset too: each asset a stream names is authorised on its own.
            let key = format!("{}/{}", chunk.asset, chunk.file_hash);
            if !files.contains_key(&key) {
                let (store, c, asset) = (self.0.store.clone(), caller.clone(), chunk.asset.clone());
                blocking(move || c.asset(&store, &asset, Action::WriteEpochs).map(drop)).await?;
                let path = staging::part_path(&self.0.store, &chunk.asset, &chunk.file_hash);
                let slot = self.0.uploads.take(path)?;
                let file = UploadedFile {
                    file_name: chunk.file_name.clone(),
                    file_hash: chunk.file_hash.clone(),
                    file_size: chunk.file_size,
                    ..Default::default()
                };
                files.insert(key.clone(), (file, Some(slot)));
            }
            let entry = files.get_mut(&key).expect("inserted above");
            if entry.0.complete {
                continue;
            }
            let (store, actor) = (self.0.store.clone(), caller.actor());
            let appended = blocking(move || {
                let done = staging::append(
                    &store,
                    &chunk.asset,
                    &hash,
                    chunk.file_size,
                    chunk.offset,
                    &chunk.data,
                )?;
                if let Appended::Stored(_) = done {
                    let subject = format!("{}/{}", chunk.asset, chunk.file_name);
                    store
                        .record_audit(&actor, "upload.store", &subject, &hash.to_hex())
                        .map_err(super::status::from_store)?;
                }
                Ok(done)
            })
            .await?;
            match appended {
                Appended::Partial(n) => entry.0.received = n,
                Appended::Stored(n) => {
                    entry.0.received = n;
                    entry.0.complete = true;
                    entry.1 = None;
                }
            }
        }
        Ok(Response::new(UploadImagesResponse {
            files: files.into_values().map(|(f, _)| f).collect(),
        }))
    }

    async fn upload_status(
        &self,
        request: Request<UploadStatusRequest>,
    ) -> Result<Response<UploadStatusResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let hash = staging::parse_hash("file_hash", &req.file_hash)?;
        let store = self.0.store.clone();
        blocking(move || {
            caller.asset(&store, &req.asset, Action::WriteEpochs)?;
            let (received, complete) = staging::received(&store, &req.asset, &hash)?;
            Ok(Response::new(UploadStatusResponse { received, complete }))
        })
        .await
    }
}
