//! The epoch-0 twin every scene starts from, kept under `--dir`: with
//! `--reuse-parent` a rerun loads it instead of reconstructing again, but only
//! when epoch 0's cameras, images and the options are the ones it was built
//! from (a change to the reconstruction code itself is not seen: leave the
//! flag off after one).

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use twinvault_compute::field::{TrainProgress, TrainedField};
use twinvault_compute::jobs::stored::brick_size_for;
use twinvault_compute::jobs::{read_field, write_field};
use twinvault_compute::reconstruct::{InputView, ReconstructOptions, reconstruct};
use twinvault_schema::ObjectId;
use twinvault_store::Store;

/// The parent twin and where it came from.
pub struct Parent {
    pub trained: TrainedField,
    /// Seconds the reconstruction took when it was built.
    pub seconds: f64,
    /// Loaded from an earlier run's store.
    pub reused: bool,
}

/// What `parent.json` beside the store says of the field in it.
#[derive(Serialize, Deserialize)]
struct Kept {
    inputs: String,
    tree: String,
    seconds: f64,
}

/// The content address of what a reconstruction is a function of.
fn inputs_key(views: &[InputView], options: &ReconstructOptions) -> ObjectId {
    let mut bytes = format!("{options:?}").into_bytes();
    for v in views {
        bytes.extend(format!("{:?}", v.camera).bytes());
        bytes.extend(v.image.data.iter().flat_map(|x| x.to_le_bytes()));
    }
    ObjectId::of(&bytes)
}

/// Reconstructs epoch 0, or with `reuse` loads the twin kept under `dir` from
/// the same inputs; a fresh twin is kept under `dir` (when given) for the next run.
pub fn parent_twin(
    views: &[InputView],
    options: &ReconstructOptions,
    dir: Option<&Path>,
    reuse: bool,
    progress: &mut dyn FnMut(TrainProgress),
) -> anyhow::Result<Parent> {
    let key = inputs_key(views, options).to_string();
    let note = dir.map(|d| d.join("parent.json"));
    if let (true, Some(dir), Some(note)) = (reuse, dir, &note)
        && let Ok(text) = std::fs::read_to_string(note)
    {
        let kept: Kept =
            serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", note.display()))?;
        if kept.inputs == key {
            let store = Store::open(dir.join("store"))?;
            let tree: ObjectId = kept.tree.parse()?;
            return Ok(Parent {
                trained: read_field(store.objects(), &tree)?,
                seconds: kept.seconds,
                reused: true,
            });
        }
        eprintln!(
            "bench update: {} was built from other inputs: reconstructing",
            note.display()
        );
    }
    let start = Instant::now();
    let trained = reconstruct(views, options, None, progress)?.trained;
    let seconds = start.elapsed().as_secs_f64();
    if let (Some(dir), Some(note)) = (dir, &note) {
        let path = dir.join("store");
        let store = if path.exists() {
            Store::open(&path)?
        } else {
            Store::init(&path)?
        };
        let tree = write_field(
            store.objects(),
            &trained,
            brick_size_for(trained.field.dims()),
        )?;
        store.flush()?;
        let kept = Kept {
            inputs: key,
            tree: tree.to_string(),
            seconds,
        };
        std::fs::write(note, serde_json::to_string_pretty(&kept)?)?;
    }
    Ok(Parent {
        trained,
        seconds,
        reused: false,
    })
}
