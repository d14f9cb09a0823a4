//! `twinvault synth`: the project's own deterministic synthetic inspection data.
//!
//! A scene (a slab-on-girder bridge underside or a rectangular utility tunnel)
//! is modelled analytically and ray cast, once per configured epoch, from a UAV
//! route plus close-ups of the defects, re-flown with small jitter each epoch.
//! Defects evolve between epochs (cracks lengthen and widen, a spall appears,
//! deepens and exposes its rebar); light changes (sun, exposure, white balance;
//! a low-light, noisy epoch in the tunnel). Each epoch is written in the
//! `transforms.json` layout with its ground truth:
//!
//! ```text
//! OUT/scene.json                       configuration, conventions, frames, schedule, light
//! OUT/epoch_MM/transforms.json         true poses (OpenGL axes), OPENCV model, k1=k2=p1=p2=0
//! OUT/epoch_MM/transforms_prior.json   the same frames with GPS/IMU-like poses
//! OUT/epoch_MM/images/frame_NNN.png    8-bit sRGB
//! OUT/epoch_MM/gt/depth/frame_NNN.npy  float32 HxW z-depth (m), 0 = no hit
//! OUT/epoch_MM/gt/change/frame_NNN.png 255 where the surface changed since the first epoch
//! OUT/epoch_MM/gt/reference_depth/frame_NNN.npy  the first epoch's surface from this pose (later epochs)
//! OUT/epoch_MM/gt/instances/frame_NNN.png  16-bit defect instance id, 0 = none
//! OUT/epoch_MM/gt/points.ply           surface samples of the true geometry, with normals
//! OUT/epoch_MM/gt/defects.json         per defect: class, component, length/width/area/depth
//! ```
//!
//! `MM` is the epoch's month, two digits or more. The same configuration gives
//! the same bytes: all randomness is hashed from the seed and what it is for.
//!
//! ```no_run
//! use twinvault_ingest::synth::{Scene, SynthConfig, write_scene};
//! let config = SynthConfig { scene: Scene::Tunnel, seed: 7, ..SynthConfig::default() };
//! let summary = write_scene(&config, std::path::Path::new("synth-out"), &mut |_| {}).unwrap();
//! assert_eq!(summary.epochs.len(), 4);
//! ```

mod camera;
mod cracks;
mod defects;
mod files;
mod geom;
mod light;
mod math;
mod npy;
mod points;
mod records;
mod render;
mod rng;
mod scenes;
mod spalls;
mod texture;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::geometry::ply::write_ply_points;
use crate::{IngestError, Result};
use camera::{Camera, Intrinsics};
use defects::{EpochDefects, Plans};
use light::Lighting;

pub use defects::DefectClass;
pub use npy::{npy_f32, npy_f32_shaped, read_npy_f32, read_npy_f32_shaped};
pub use records::{DefectRecord, DefectsFile};

/// Which asset to synthesise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scene {
    #[default]
    Bridge,
    Tunnel,
}

impl Scene {
    pub fn name(self) -> &'static str {
        match self {
            Scene::Bridge => "bridge",
            Scene::Tunnel => "tunnel",
        }
    }

    /// The scene's box-shaped components as `(name, min, max)` in metres, the
    /// ground left out: what a measured defect is placed on. (Round parts such
    /// as columns and cables are not boxes and are not listed.)
    pub fn component_boxes(self) -> Vec<(String, [f64; 3], [f64; 3])> {
        let def = match self {
            Scene::Bridge => scenes::bridge(1),
            Scene::Tunnel => scenes::tunnel(1),
        };
        def.world
            .parts
            .iter()
            .filter(|p| p.component != "ground")
            .filter_map(|p| match p.shape {
                geom::Shape::Cuboid { min, max } => {
                    Some((p.component.clone(), min.to_array(), max.to_array()))
                }
                geom::Shape::Cylinder(_) => None,
            })
            .collect()
    }
}

impl std::str::FromStr for Scene {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "bridge" => Ok(Scene::Bridge),
            "tunnel" => Ok(Scene::Tunnel),
            other => Err(format!(
                "unknown scene {other:?} (expected bridge or tunnel)"
            )),
        }
    }
}

/// What to synthesise. Frames per epoch = `views + closeups`. Fields left out
/// of a serialized configuration take their defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SynthConfig {
    pub scene: Scene,
    pub seed: u64,
    /// Route views per epoch (default 5).
    pub views: usize,
    /// Close-ups per epoch in total (default 2), aimed at the defect sites in
    /// order of importance (spalls first, then cracks by id), round-robin.
    pub closeups: usize,
    /// Months of each epoch, strictly increasing (default 0, 3, 6, 12).
    pub epochs: Vec<u32>,
    pub width: u32,
    pub height: u32,
    /// The close-ups' pixel footprint on the defect's surface, millimetres.
    /// Unset (the default): close-ups use the route camera. Set: each close-up
    /// frames its defect whole at this footprint, so its pixel count follows
    /// the defect's size (a 0.8 m crack at 0.4 mm is about 2 700 × 2 000).
    pub closeup_footprint_mm: Option<f64>,
    /// Lattice spacing of the ground-truth surface points, metres (default 0.025).
    pub point_spacing: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            scene: Scene::Bridge,
            seed: 0,
            views: 5,
            closeups: 2,
            epochs: vec![0, 3, 6, 12],
            width: 320,
            height: 240,
            closeup_footprint_mm: None,
            point_spacing: 0.025,
        }
    }
}

impl SynthConfig {
    /// The bridge's first epoch, 3 route views of 64×48 and a coarse point
    /// lattice: small enough to reconstruct in a debug-build test.
    pub fn tiny_bridge() -> Self {
        Self {
            scene: Scene::Bridge,
            views: 3,
            closeups: 0,
            epochs: vec![0],
            width: 64,
            height: 48,
            point_spacing: 0.2,
            ..Self::default()
        }
    }

    /// Refuses a configuration that cannot make a dataset, naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, reason: String| {
            Err(IngestError::invalid(Path::new("synth"), field, reason))
        };
        if self.epochs.is_empty() {
            return bad("epochs", "is empty".into());
        }
        if self.epochs.windows(2).any(|w| w[0] >= w[1]) {
            return bad(
                "epochs",
                format!("{:?} is not strictly increasing", self.epochs),
            );
        }
        if self.views == 0 || self.views > 1000 {
            return bad("views", format!("{} is not in 1..=1000", self.views));
        }
        if self.closeups > 1000 {
            return bad("closeups", format!("{} is over 1000", self.closeups));
        }
        for (field, v) in [("width", self.width), ("height", self.height)] {
            if !(8..=8192).contains(&v) {
                return bad(field, format!("{v} is not in 8..=8192"));
            }
        }
        if let Some(mm) = self.closeup_footprint_mm
            && !(0.05..=50.0).contains(&mm)
        {
            return bad(
                "closeup_footprint_mm",
                format!("{mm} mm is not in 0.05..=50"),
            );
        }
        if !(0.002..=1.0).contains(&self.point_spacing) {
            return bad(
                "point_spacing",
                format!("{} m is not in 0.002..=1", self.point_spacing),
            );
        }
        Ok(())
    }
}

/// Reported after each frame is written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SynthProgress {
    pub epoch_index: usize,
    pub epoch_month: u32,
    pub frame: usize,
    pub frames_per_epoch: usize,
    /// Frames written so far, this one included, over all epochs.
    pub images_done: usize,
    pub images_total: usize,
}

/// What one epoch folder holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpochSummary {
    pub month: u32,
    pub dir: PathBuf,
    pub frames: usize,
    pub points: usize,
    pub defects: usize,
}

/// What [`write_scene`] wrote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SynthSummary {
    pub out: PathBuf,
    pub epochs: Vec<EpochSummary>,
    pub images: usize,
    pub points: usize,
    pub bytes_written: u64,
}

/// The folder of the epoch at `month`: `epoch_00`, `epoch_03`, `epoch_12`, …
pub fn epoch_dir_name(month: u32) -> String {
    format!("epoch_{month:02}")
}

/// The stem of frame `i`'s files: `frame_000`, …
pub fn frame_name(i: usize) -> String {
    format!("frame_{i:03}")
}

fn mkdir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| IngestError::io(p, e))
}

/// Encoding and writing a file, done on the writer thread.
type Job<'a> = Box<dyn FnOnce() -> Result<u64> + Send + 'a>;

/// What every epoch shares, fixed before the first one is rendered.
struct Prepared {
    def: scenes::SceneDef,
    plans: Plans,
    shots: Vec<camera::Shot>,
    /// The route camera; `intrs` holds each shot's (close-ups may differ).
    intr: Intrinsics,
    intrs: Vec<Intrinsics>,
    states: Vec<EpochDefects>,
    lights: Vec<Lighting>,
}

fn prepare(config: &SynthConfig) -> Prepared {
    let seed = config.seed;
    let def = match config.scene {
        Scene::Bridge => scenes::bridge(config.views),
        Scene::Tunnel => scenes::tunnel(config.views),
    };
    let epochs = &config.epochs;
    let plans = Plans::new(seed, epochs, &def.cracks, &def.spalls);
    let mut shots = def.route.clone();
    let last = epochs[epochs.len() - 1];
    let sites = scenes::sites(&def, &plans, last);
    shots.extend(camera::closeups(&sites, config.closeups));
    let intr = Intrinsics::from_hfov(config.width, config.height, def.hfov_deg);
    let intrs = (shots.iter())
        .map(|s| match (s.kind, config.closeup_footprint_mm) {
            (camera::ShotKind::Closeup(id), Some(mm)) => sites
                .iter()
                .find(|site| site.id == id)
                .map_or(intr, |site| camera::closeup_intrinsics(site, mm / 1000.0)),
            _ => intr,
        })
        .collect();
    let states = epochs
        .iter()
        .map(|&m| plans.at(&def.world.parts, m))
        .collect();
    let lights = epochs
        .iter()
        .enumerate()
        .map(|(e, &m)| match config.scene {
            Scene::Bridge => Lighting::sun(seed, m),
            Scene::Tunnel => Lighting::lamps(seed, m, &def.lamps, e == 1),
        })
        .collect();
    Prepared {
        def,
        plans,
        shots,
        intr,
        intrs,
        states,
        lights,
    }
}

/// Writes the dataset of `config` under `out` (created if missing; files of the
/// same names are overwritten), calling `progress` after every frame.
///
/// Frames are ray cast row-parallel on the rayon pool while a writer thread
/// encodes and writes the previous frame's files and the points, so both
/// cores stay busy; the bytes do not depend on that timing.
pub fn write_scene(
    config: &SynthConfig,
    out: &Path,
    progress: &mut dyn FnMut(SynthProgress),
) -> Result<SynthSummary> {
    config.validate()?;
    let p = prepare(config);
    mkdir(out)?;
    let schedule = schedule(&p.plans, &p.states, &config.epochs);
    let scene = records::scene_json(config, &p.def, &p.intr, &p.shots, schedule, &p.lights);
    let mut bytes = files::write_json(&out.join("scene.json"), &scene)?;
    let (epochs, written) = std::thread::scope(|scope| {
        // A short queue: rendering runs at most a few frames ahead of writing.
        let (tx, rx) = std::sync::mpsc::sync_channel::<Job<'_>>(4);
        let writer = scope.spawn(move || rx.into_iter().try_fold(0, |n, job| Ok(n + job()?)));
        let rendered = render_epochs(config, &p, out, &tx, progress);
        drop(tx);
        let written: Result<u64> = writer.join().expect("the synth writer thread panicked");
        // A writer error is why a send failed: report it first.
        written.and_then(|w| rendered.map(|e| (e, w)))
    })?;
    bytes += written + epochs.iter().map(|e| e.1).sum::<u64>();
    let epochs: Vec<EpochSummary> = epochs.into_iter().map(|e| e.0).collect();
    Ok(SynthSummary {
        out: out.to_path_buf(),
        images: epochs.iter().map(|e| e.frames).sum(),
        points: epochs.iter().map(|e| e.points).sum(),
        epochs,
        bytes_written: bytes,
    })
}

/// Renders every epoch, queueing the heavy files on `tx` and writing the small
/// ones here; returns each epoch's summary and the bytes written here.
fn render_epochs<'a>(
    config: &SynthConfig,
    p: &'a Prepared,
    out: &Path,
    tx: &std::sync::mpsc::SyncSender<Job<'a>>,
    progress: &mut dyn FnMut(SynthProgress),
) -> Result<Vec<(EpochSummary, u64)>> {
    let send = |job: Job<'a>| {
        tx.send(job)
            .map_err(|_| IngestError::invalid(out, "synth", "the file writer stopped"))
    };
    let seed = config.seed;
    let names: Vec<String> = (0..p.shots.len()).map(frame_name).collect();
    let image_paths: Vec<String> = names.iter().map(|n| format!("images/{n}.png")).collect();
    let total = p.shots.len() * config.epochs.len();
    let mut summaries = Vec::new();
    for (e, &month) in config.epochs.iter().enumerate() {
        let dir = out.join(epoch_dir_name(month));
        for sub in ["images", "gt/depth", "gt/change", "gt/instances"] {
            mkdir(&dir.join(sub))?;
        }
        if e > 0 {
            mkdir(&dir.join("gt/reference_depth"))?;
        }
        let cams: Vec<Camera> = (p.shots.iter().enumerate())
            .map(|(i, s)| camera::flown(s, seed, month, i))
            .collect();
        let ctx = render::RenderCtx {
            world: &p.def.world,
            plans: &p.plans,
            now: &p.states[e],
            first: &p.states[0],
            light: &p.lights[e],
            intr: p.intr,
            seed,
            roi: p.def.roi,
        };
        // The first epoch's surface seen from this epoch's poses: what a
        // perfect reference twin gives the change detector to compare against.
        let first = render::RenderCtx {
            now: &p.states[0],
            ..ctx
        };
        let mut seen = BTreeSet::new();
        for (i, cam) in cams.iter().enumerate() {
            let intr = p.intrs[i];
            let (w, h) = (intr.w, intr.h);
            let ctx = render::RenderCtx { intr, ..ctx };
            let mut f = render::render(&ctx, cam, i);
            seen.append(&mut f.cells);
            let (dir, name) = (dir.clone(), names[i].clone());
            if e > 0 {
                let first = render::RenderCtx { intr, ..first };
                let reference = render::render(&first, cam, i).depth;
                let path = dir.join("gt/reference_depth").join(format!("{name}.npy"));
                send(Box::new(move || {
                    files::write_depth(&path, &reference, w, h)
                }))?;
            }
            send(Box::new(move || files::write_frame(&dir, &name, &f, w, h)))?;
            progress(SynthProgress {
                epoch_index: e,
                epoch_month: month,
                frame: i,
                frames_per_epoch: p.shots.len(),
                images_done: e * p.shots.len() + i + 1,
                images_total: total,
            });
        }
        let cloud = points::surface_points(
            &p.def.world,
            &p.states[e],
            &p.def.roi,
            &seen,
            config.point_spacing,
        );
        let n_points = cloud.len();
        let ply = dir.join("gt/points.ply");
        send(Box::new(move || {
            write_ply_points(&cloud, &ply)?;
            Ok(std::fs::metadata(&ply)
                .map_err(|err| IngestError::io(&ply, err))?
                .len())
        }))?;
        let measured = records::measure(&p.def.world, &p.plans, &p.states[e]);
        let mut bytes = files::write_json(&dir.join("gt/defects.json"), &measured)?;
        let transforms = dir.join("transforms.json");
        bytes += files::write_transforms(&transforms, &p.intrs, &cams, &image_paths)?;
        let priors: Vec<Camera> = (cams.iter().enumerate())
            .map(|(i, c)| camera::prior(c, seed, month, i))
            .collect();
        let prior_path = dir.join("transforms_prior.json");
        bytes += files::write_transforms(&prior_path, &p.intrs, &priors, &image_paths)?;
        let summary = EpochSummary {
            month,
            dir: PathBuf::from(epoch_dir_name(month)),
            frames: p.shots.len(),
            points: n_points,
            defects: measured.defects.len(),
        };
        summaries.push((summary, bytes));
    }
    Ok(summaries)
}

/// Every defect id with its class, part and first configured month present.
fn schedule(
    plans: &Plans,
    states: &[EpochDefects],
    epochs: &[u32],
) -> Vec<(u16, DefectClass, usize, Option<u32>)> {
    let mut out: Vec<_> = plans
        .cracks
        .iter()
        .map(|p| (p.spec.id, DefectClass::Crack, p.spec.part, p.month0))
        .collect();
    for (i, p) in plans.spalls.iter().enumerate() {
        out.push((p.spec.id, DefectClass::Spalling, p.spec.part, p.month0));
        let exposed = states.iter().zip(epochs).find_map(|(s, &m)| {
            let st = s.spalls.iter().find(|st| st.plan == i)?;
            (st.exposed_lengths(p).iter().sum::<f64>() > 0.0).then_some(m)
        });
        out.push((
            p.spec.rebar_id,
            DefectClass::ExposedRebar,
            p.spec.part,
            exposed,
        ));
    }
    out.sort_by_key(|e| e.0);
    out
}
