//! Client-streaming image upload on loopback: chunks checked by BLAKE3, a stream
//! dropped midway resumed from `UploadStatus`, and oversized chunks or wrong
//! hashes refused with nothing stored.

mod server_support;

use std::time::Duration;

use server_support::upload::{chunks, file};
use server_support::{Fixture, OWN, authed, fixture};
use tonic::Code;
use twinvault_schema::ObjectId;
use twinvault_schema::api::epochs_client::EpochsClient;
use twinvault_schema::api::{UploadChunk, UploadStatusRequest, UploadStatusResponse};
use twinvault_store::Role;

const CHUNK: usize = 4096;

async fn status(f: &Fixture, hash: &str) -> UploadStatusResponse {
    let request = UploadStatusRequest {
        asset: "bridge-n".into(),
        file_hash: hash.into(),
    };
    EpochsClient::new(f.channel().await)
        .upload_status(authed(request, f.token(OWN, Role::Concessionaire)))
        .await
        .unwrap()
        .into_inner()
}

async fn upload(
    f: &Fixture,
    stream: Vec<UploadChunk>,
) -> Result<Vec<(String, u64, bool)>, tonic::Status> {
    let token = f.token(OWN, Role::Concessionaire);
    let files = EpochsClient::new(f.channel().await)
        .upload_images(authed(tokio_stream::iter(stream), token))
        .await?
        .into_inner()
        .files;
    Ok(files
        .into_iter()
        .map(|u| (u.file_name, u.received, u.complete))
        .collect())
}

fn stored(f: &Fixture, data: &[u8]) -> bool {
    f.store.objects().contains(&ObjectId::of(data)).unwrap()
}

#[tokio::test]
async fn files_arrive_in_chunks_become_objects_and_enter_the_audit_chain() {
    let f = fixture(None).await;
    let (a, b) = (file(1, 3 * CHUNK + 100), file(2, CHUNK / 2));
    let mut stream = chunks("bridge-n", "a.jpg", &a, CHUNK);
    stream.extend(chunks("bridge-n", "b.jpg", &b, CHUNK));
    let mut files = upload(&f, stream).await.unwrap();
    files.sort();
    assert_eq!(
        files,
        [
            ("a.jpg".into(), a.len() as u64, true),
            ("b.jpg".into(), b.len() as u64, true)
        ]
    );
    assert_eq!(f.store.objects().get(&ObjectId::of(&a)).unwrap(), a);
    assert!(stored(&f, &b));
    let hash = blake3::hash(&a).to_hex().to_string();
    let s = status(&f, &hash).await;
    assert_eq!((s.received, s.complete), (a.len() as u64, true));
    let uploads: Vec<_> = f
        .audit_by("token:")
        .into_iter()
        .filter(|(act, _)| act == "upload.store")
        .collect();
    assert_eq!(uploads.len(), 2, "{uploads:?}");
    // Nothing is left staged once stored.
    let staged = f.store.root().join("staging/uploads/bridge-n");
    assert_eq!(std::fs::read_dir(staged).unwrap().count(), 0);
}

#[tokio::test]
async fn a_dropped_stream_resumes_from_the_received_offset() {
    let f = fixture(None).await;
    let data = file(3, 10 * CHUNK + 7);
    let hash = blake3::hash(&data).to_hex().to_string();
    let all = chunks("bridge-n", "c.jpg", &data, CHUNK);
    // Three chunks, then a stream that never ends: the call is dropped midway.
    let first: Vec<UploadChunk> = all[..3].to_vec();
    let stream = futures::StreamExt::chain(tokio_stream::iter(first), futures::stream::pending());
    let (channel, token) = (
        f.channel().await,
        f.token(OWN, Role::Concessionaire).to_string(),
    );
    let call = tokio::spawn(async move {
        EpochsClient::new(channel)
            .upload_images(authed(stream, &token))
            .await
    });
    let mut received = 0;
    for _ in 0..200 {
        received = status(&f, &hash).await.received;
        if received == 3 * CHUNK as u64 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(received, 3 * CHUNK as u64);
    call.abort();
    assert!(!stored(&f, &data));

    // Resume from the offset the server reports; the slot frees once the server
    // sees the reset, so an ABORTED answer is retried.
    let from = (received as usize) / CHUNK;
    let mut done = None;
    for _ in 0..100 {
        match upload(&f, all[from..].to_vec()).await {
            Err(s) if s.code() == Code::Aborted => {
                tokio::time::sleep(Duration::from_millis(20)).await
            }
            other => {
                done = Some(other.unwrap());
                break;
            }
        }
    }
    assert_eq!(done.unwrap(), [("c.jpg".into(), data.len() as u64, true)]);
    assert_eq!(f.store.objects().get(&ObjectId::of(&data)).unwrap(), data);
    // A resent stream that starts over skips what is held and changes nothing.
    assert_eq!(
        upload(&f, all).await.unwrap(),
        [("c.jpg".into(), data.len() as u64, true)]
    );
}

#[tokio::test]
async fn oversized_chunks_wrong_hashes_and_gaps_are_refused_and_nothing_is_stored() {
    let f = fixture(None).await;
    let big = file(4, twinvault_api::server::MAX_CHUNK + 1);
    let oversized = chunks("bridge-n", "big.jpg", &big, big.len());
    let data = file(5, 2 * CHUNK);
    let good = chunks("bridge-n", "d.jpg", &data, CHUNK);
    let hash = good[0].file_hash.clone();

    let mut bad_chunk = good.clone();
    bad_chunk[1].data[0] ^= 1;
    let mut bad_file = good.clone();
    let other = file(6, 2 * CHUNK);
    bad_file
        .iter_mut()
        .for_each(|c| c.file_hash = blake3::hash(&other).to_hex().to_string());
    let gapped = file(7, 3 * CHUNK);
    let gap = vec![chunks("bridge-n", "e.jpg", &gapped, CHUNK)[2].clone()];
    let mut unknown_asset = good.clone();
    unknown_asset
        .iter_mut()
        .for_each(|c| c.asset = "nowhere".into());
    let mut no_hash = good.clone();
    no_hash[0].chunk_hash = "xyz".into();

    let cases: [(&str, Vec<UploadChunk>, Code, &str); 6] = [
        ("oversized", oversized, Code::InvalidArgument, "data"),
        ("chunk hash", bad_chunk, Code::DataLoss, "chunk_hash"),
        ("file hash", bad_file, Code::DataLoss, "file_hash"),
        ("gap", gap, Code::FailedPrecondition, "offset"),
        ("unknown asset", unknown_asset, Code::NotFound, "nowhere"),
        (
            "malformed hash",
            no_hash,
            Code::InvalidArgument,
            "chunk_hash",
        ),
    ];
    for (what, stream, code, field) in cases {
        let audit_before = f.store.audit_entries(0, 10_000).unwrap().len();
        let err = upload(&f, stream).await.unwrap_err();
        assert_eq!(err.code(), code, "{what}: {err:?}");
        assert!(err.message().contains(field), "{what}: {err:?}");
        assert_eq!(
            f.store.audit_entries(0, 10_000).unwrap().len(),
            audit_before,
            "{what}"
        );
    }
    assert!(!stored(&f, &big) && !stored(&f, &data) && !stored(&f, &other) && !stored(&f, &gapped));
    // The bad chunk of "chunk hash" came after a good one: only that one is kept,
    // and the corrupt file's upload was discarded whole.
    let s = status(&f, &hash).await;
    assert!(!s.complete);
    assert_eq!(s.received, CHUNK as u64);
}
