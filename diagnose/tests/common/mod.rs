//! Shared by the synthetic-scene tests: a 4-epoch bridge written once per test
//! binary into a temporary folder, and readers of its per-frame ground truth.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use twinvault_diagnose::quantify::{Frame, NamedBox, PinholeCamera, WorldMap};
use twinvault_diagnose::synthetic::{ScoredEpoch, TruthDefect, TruthFrame, detect_truth};
use twinvault_ingest::synth::{DefectsFile, Scene, SynthConfig, write_scene};

pub const MONTHS: [u32; 4] = [0, 3, 6, 12];

/// Route views per epoch; the close-ups follow them.
pub const VIEWS: usize = 5;

/// The scene folder (kept for the test binary's life).
pub fn scene() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let config = SynthConfig {
            scene: Scene::Bridge,
            seed: 3,
            views: VIEWS,
            // One close-up per defect site: the spall, then cracks 1, 2, 3.
            closeups: 4,
            epochs: MONTHS.to_vec(),
            width: 320,
            height: 240,
            ..SynthConfig::default()
        };
        write_scene(&config, dir.path(), &mut |_| {}).unwrap();
        dir
    })
    .path()
}

pub fn epoch_dir(month: u32) -> PathBuf {
    scene().join(twinvault_ingest::synth::epoch_dir_name(month))
}

/// A float32 C-order `.npy` (the synth's depth files).
pub fn read_npy_f32(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap();
    twinvault_ingest::synth::read_npy_f32(&bytes)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .2
}

/// One frame: camera (true pose), world map from GT depth, GT instances, image.
pub struct GtFrame {
    pub name: String,
    pub camera: PinholeCamera,
    pub map: WorldMap,
    pub instances: Vec<u32>,
    pub image: image::RgbImage,
}

pub fn frames(month: u32) -> Vec<GtFrame> {
    let dir = epoch_dir(month);
    let set = twinvault_ingest::cameras::transforms::read(&dir.join("transforms.json")).unwrap();
    set.frames
        .iter()
        .map(|f| {
            let k = &f.intrinsics;
            let stem = f.file_name.trim_end_matches(".png").to_string();
            let camera = PinholeCamera::from_intrinsics(k, f.reference_pose.unwrap_or(f.pose));
            let depth = read_npy_f32(&dir.join("gt/depth").join(format!("{stem}.npy")));
            let map = WorldMap::from_depth(&depth, &camera).unwrap();
            let inst = image::open(dir.join("gt/instances").join(format!("{stem}.png")))
                .unwrap()
                .into_luma16();
            let image = image::open(&f.image_path).unwrap().to_rgb8();
            GtFrame {
                name: stem,
                camera,
                map,
                instances: inst.as_raw().iter().map(|&v| u32::from(v)).collect(),
                image,
            }
        })
        .collect()
}

pub fn truth(month: u32) -> DefectsFile {
    let text = std::fs::read_to_string(epoch_dir(month).join("gt/defects.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// `month`'s ground truth as the scorer takes it.
pub fn truth_defects(month: u32) -> Vec<TruthDefect> {
    truth(month).defects.iter().map(TruthDefect::from).collect()
}

/// `month` with every frame's ground-truth instances measured as masks.
pub fn truth_epoch(month: u32) -> ScoredEpoch {
    let truth = truth_defects(month);
    let boxes = bridge_components();
    let mut detections = Vec::new();
    for (i, f) in frames(month).iter().enumerate() {
        let frame = Frame {
            camera: &f.camera,
            map: &f.map,
            image: Some(&f.image),
        };
        let tf = TruthFrame {
            frame,
            instances: &f.instances,
            index: i,
            closeup: i >= VIEWS,
        };
        detections.extend(detect_truth(tf, &truth, boxes.as_slice()));
    }
    ScoredEpoch {
        months: f64::from(month),
        truth,
        detections,
    }
}

/// The bridge's components as boxes, from the scene definition (`ingest/src/synth/scenes.rs`).
pub fn bridge_components() -> Vec<NamedBox> {
    let b = |name: &str, min: [f64; 3], max: [f64; 3]| NamedBox {
        name: name.into(),
        min,
        max,
    };
    let mut out = vec![
        b("deck", [-10.0, -5.0, 6.0], [10.0, 5.0, 6.25]),
        b("pier_cap", [-0.75, -4.4, 4.0], [0.75, 4.4, 5.0]),
        b("abutment_west", [-10.6, -5.5, 0.0], [-10.0, 5.5, 6.0]),
        b("abutment_east", [10.0, -5.5, 0.0], [10.6, 5.5, 6.0]),
    ];
    for (i, y) in [-3.6, -1.2, 1.2, 3.6].into_iter().enumerate() {
        out.push(b(
            &format!("girder_{}", i + 1),
            [-10.0, y - 0.2, 5.0],
            [10.0, y + 0.2, 6.0],
        ));
    }
    out
}
