//! `twinvault ingest epoch`: inspection data in, with a progress bar; `ingest kb`:
//! knowledge documents into the store and, embedded, into its LanceDB table.

use twinvault_diagnose::retrieve::{MiniLmEmbedder, embed_knowledge, index_knowledge, lance_dir};
use twinvault_ingest::ingest_epoch;
use twinvault_ingest::knowledge::read_knowledge;
use twinvault_ingest::reference::ingest_reference;
use twinvault_store::Store;

use crate::cli::IngestCommand;
use crate::output::Output;
use crate::progress::progress_bar;

pub(crate) fn run(
    store: &Store,
    cmd: &IngestCommand,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    match cmd {
        IngestCommand::Epoch { asset, date, path } => {
            let bar = progress_bar(0, "checking, then writing");
            let report = ingest_epoch(store, asset, date, path, actor, &mut |done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            out.emit(&report, |r| {
                format!(
                    "epoch {} of {}: {} frames from {} ({} new images, {} bytes) -> {}",
                    r.date,
                    r.asset,
                    r.frames,
                    r.format,
                    r.new_images,
                    r.image_bytes,
                    &r.epoch_id[..12]
                )
            })
        }
        IngestCommand::Mesh(args) | IngestCommand::Points(args) => {
            let points = matches!(cmd, IngestCommand::Points(_));
            let r = ingest_reference(store, &args.asset, &args.file, points, &args.date, actor)?;
            out.emit(&r, |r| {
                format!(
                    "{}: {} vertices, {} triangles, {} points ({} tiles) -> {}",
                    r.asset,
                    r.vertices,
                    r.triangles,
                    r.points,
                    r.mesh_tiles,
                    &r.version[..12]
                )
            })
        }
        IngestCommand::Kb { path } => {
            let docs = read_knowledge(path)?;
            // Embedded before any write, so a missing model or runtime writes nothing.
            let vectors = embed_knowledge(&docs, &MiniLmEmbedder::builtin()?)?;
            let new = store.put_knowledge(&docs, actor)?;
            let input = path.display().to_string();
            let lance = index_knowledge(&lance_dir(store.root()), &input, &docs, &vectors)?;
            let ids: Vec<&str> = docs.iter().map(|d| d.id.as_str()).collect();
            out.emit(
                &serde_json::json!({
                    "documents": docs.len(), "new": new, "ids": ids,
                    "lance_rows": lance.rows, "lance_version": lance.version,
                }),
                |_| {
                    format!(
                        "{} knowledge documents ({new} new) from {}; LanceDB table: {} rows, version {}",
                        docs.len(),
                        path.display(),
                        lance.rows,
                        lance.version
                    )
                },
            )
        }
    }
}
