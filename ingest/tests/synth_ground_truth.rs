//! The ground truth of `twinvault synth` checked against itself and against the
//! brief: depth with the true pose lands on the surface points, cracks grow,
//! the spall appears on schedule and exposes its rebar later, priors are off by
//! GPS/IMU amounts, and change masks appear only where a defect has changed.
//! One small 4-epoch bridge is generated once and shared by every test.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;
use twinvault_ingest::synth::{DefectClass, DefectsFile, SynthConfig, write_scene};
use twinvault_schema::camera::{Matrix4, opengl_to_opencv};

const EPOCHS: [u32; 4] = [0, 3, 6, 12];
const VIEWS: usize = 2;

fn dataset() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("synth_ground_truth");
        let _ = std::fs::remove_dir_all(&dir);
        let config = SynthConfig {
            seed: 3,
            views: VIEWS,
            closeups: 2,
            epochs: EPOCHS.to_vec(),
            width: 96,
            height: 72,
            ..SynthConfig::default()
        };
        let mut calls = 0;
        let summary = write_scene(&config, &dir, &mut |_| calls += 1).unwrap();
        assert_eq!(calls, 4 * (VIEWS + 2));
        assert_eq!(summary.images, calls);
        dir
    })
}

fn epoch(month: u32) -> PathBuf {
    dataset().join(format!("epoch_{month:02}"))
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn defects(month: u32) -> DefectsFile {
    serde_json::from_slice(&std::fs::read(epoch(month).join("gt/defects.json")).unwrap()).unwrap()
}

/// A float32 HxW `.npy`, checking its header on the way.
fn read_npy(path: &Path) -> (usize, usize, Vec<f32>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
    let hlen = usize::from(u16::from_le_bytes([b[8], b[9]]));
    assert_eq!((10 + hlen) % 64, 0, "data not 64-byte aligned");
    let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
    assert!(header.contains("'descr': '<f4'") && header.contains("'fortran_order': False"));
    let shape = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let dims: Vec<usize> = shape
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let data: Vec<f32> = b[10 + hlen..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(data.len(), dims[0] * dims[1]);
    (dims[0], dims[1], data)
}

/// The positions of a binary little-endian PLY written by `write_ply_points`.
fn read_ply(path: &Path) -> Vec<[f64; 3]> {
    let b = std::fs::read(path).unwrap();
    let end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&b[..end]).unwrap();
    assert!(header.contains("format binary_little_endian 1.0"));
    let n: usize = header
        .split("element vertex ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let stride = 24
        + if header.contains("property float nx") {
            12
        } else {
            0
        };
    assert_eq!(b.len() - end, n * stride);
    (0..n)
        .map(|i| {
            std::array::from_fn(|k| {
                f64::from_le_bytes(b[end + i * stride + 8 * k..][..8].try_into().unwrap())
            })
        })
        .collect()
}

fn matrix(v: &Value) -> Matrix4 {
    std::array::from_fn(|r| std::array::from_fn(|c| v[r][c].as_f64().unwrap()))
}

/// The OpenCV camera-to-world poses of a transforms file, with its intrinsics.
fn poses(path: &Path) -> ([f64; 4], Vec<Matrix4>) {
    let t = json(path);
    assert_eq!(t["camera_model"], "OPENCV");
    for k in ["k1", "k2", "p1", "p2"] {
        assert_eq!(t[k].as_f64(), Some(0.0));
    }
    let k = ["fl_x", "fl_y", "cx", "cy"].map(|f| t[f].as_f64().unwrap());
    let frames = t["frames"].as_array().unwrap();
    (
        k,
        frames
            .iter()
            .map(|f| opengl_to_opencv(&matrix(&f["transform_matrix"])))
            .collect(),
    )
}

/// Nearest-point queries over a uniform grid of 5 cm cells.
struct Grid {
    cells: HashMap<[i64; 3], Vec<[f64; 3]>>,
}

const GRID: f64 = 0.05;

impl Grid {
    fn new(points: &[[f64; 3]]) -> Self {
        let mut cells: HashMap<[i64; 3], Vec<[f64; 3]>> = HashMap::new();
        for p in points {
            cells
                .entry(p.map(|x| (x / GRID).floor() as i64))
                .or_default()
                .push(*p);
        }
        Self { cells }
    }

    /// Distance to the nearest point within one cell; `GRID` when there is none.
    fn nearest(&self, p: [f64; 3]) -> f64 {
        let c = p.map(|x| (x / GRID).floor() as i64);
        let mut best = f64::INFINITY;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for q in self
                        .cells
                        .get(&[c[0] + dx, c[1] + dy, c[2] + dz])
                        .into_iter()
                        .flatten()
                    {
                        best = best.min(
                            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                                .sqrt(),
                        );
                    }
                }
            }
        }
        best.min(GRID)
    }
}

/// Mean distance from every back-projected depth pixel inside the points' box
/// to the nearest ground-truth point, with the poses of `transforms`.
fn depth_residual(month: u32, transforms: &str) -> (f64, usize) {
    let scene = json(&dataset().join("scene.json"));
    let roi: Vec<[f64; 3]> = (0..2)
        .map(|i| std::array::from_fn(|k| scene["points_roi"][i][k].as_f64().unwrap()))
        .collect();
    let dir = epoch(month);
    let grid = Grid::new(&read_ply(&dir.join("gt/points.ply")));
    let ([fx, fy, cx, cy], cams) = poses(&dir.join(transforms));
    let (mut sum, mut n) = (0.0, 0);
    for (f, m) in cams.iter().enumerate() {
        let (h, w, depth) = read_npy(&dir.join(format!("gt/depth/frame_{f:03}.npy")));
        assert_eq!((w, h), (96, 72));
        for (idx, &z) in depth.iter().enumerate() {
            if z <= 0.0 {
                continue;
            }
            let z = f64::from(z);
            let (i, j) = ((idx % w) as f64, (idx / w) as f64);
            let pc = [(i + 0.5 - cx) / fx * z, (j + 0.5 - cy) / fy * z, z];
            let pw: [f64; 3] = std::array::from_fn(|r| {
                m[r][0] * pc[0] + m[r][1] * pc[1] + m[r][2] * pc[2] + m[r][3]
            });
            if (0..3).all(|k| pw[k] >= roi[0][k] && pw[k] <= roi[1][k]) {
                sum += grid.nearest(pw);
                n += 1;
            }
        }
    }
    (sum / n as f64, n)
}

#[test]
fn depth_with_the_true_pose_lands_on_the_surface_points() {
    for month in [0, 12] {
        let (mean, n) = depth_residual(month, "transforms.json");
        let pixels = 96 * 72 * (VIEWS + 2);
        eprintln!(
            "epoch {month}: mean residual {:.4} m over {n} of {pixels} pixels",
            mean
        );
        assert!(n > pixels / 2, "too few pixels inside the points' box: {n}");
        assert!(mean <= 0.02, "mean residual {mean} m");
        // The prior poses are decimetres off: the same test must see it.
        let (prior, _) = depth_residual(month, "transforms_prior.json");
        assert!(
            prior > 2.0 * mean && prior > 0.03,
            "prior residual {prior} m"
        );
    }
}

#[test]
fn cracks_grow_in_length_and_width() {
    let all: Vec<DefectsFile> = EPOCHS.iter().map(|&m| defects(m)).collect();
    for (i, f) in all.iter().enumerate() {
        assert_eq!(f.epoch_month, EPOCHS[i]);
    }
    for pair in all.windows(2) {
        for before in pair[0]
            .defects
            .iter()
            .filter(|d| d.class == DefectClass::Crack)
        {
            let after = pair[1]
                .defects
                .iter()
                .find(|d| d.id == before.id)
                .expect("a crack vanished");
            assert!(
                after.length_mm > before.length_mm,
                "crack {} did not lengthen",
                before.id
            );
            assert!(
                after.max_width_mm > before.max_width_mm
                    && after.mean_width_mm > before.mean_width_mm
            );
            assert!(
                after.area_m2 > before.area_m2 && after.polyline.len() >= before.polyline.len()
            );
        }
    }
    let ids = |f: &DefectsFile| {
        f.defects
            .iter()
            .filter(|d| d.class == DefectClass::Crack)
            .map(|d| d.id)
            .collect::<Vec<_>>()
    };
    assert_eq!(ids(&all[0]), [1, 2]);
    assert_eq!(ids(&all[1]), [1, 2, 3]);
    for d in all[3]
        .defects
        .iter()
        .filter(|d| d.class == DefectClass::Crack)
    {
        // Hairline to a fraction of a millimetre: sub-pixel at 96×72.
        assert!(
            (0.1..2.0).contains(&d.max_width_mm) && d.length_mm > 300.0,
            "{d:?}"
        );
    }
}

/// Every instance id in a frame's 16-bit instance PNG.
fn instance_ids(month: u32, frame: usize) -> (BTreeSet<u16>, Vec<u16>) {
    let img = image::open(epoch(month).join(format!("gt/instances/frame_{frame:03}.png"))).unwrap();
    let px = img
        .as_luma16()
        .expect("instances must be 16-bit gray")
        .as_raw()
        .clone();
    (px.iter().copied().collect(), px)
}

#[test]
fn spall_appears_on_schedule_and_exposes_rebar_later() {
    let schedule = json(&dataset().join("scene.json"))["defects"].clone();
    let first = |id: u64| {
        schedule
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["id"] == id)
            .unwrap()["first_month"]
            .clone()
    };
    assert_eq!(first(4), 6);
    assert_eq!(first(5), 12);
    // The first close-up (frame VIEWS) is aimed at the spall.
    for &m in &EPOCHS {
        let f = defects(m);
        let spall = f.defects.iter().find(|d| d.class == DefectClass::Spalling);
        let rebar = f
            .defects
            .iter()
            .find(|d| d.class == DefectClass::ExposedRebar);
        let (ids, _) = instance_ids(m, VIEWS);
        assert_eq!(spall.is_some(), m >= 6, "month {m}");
        assert_eq!(ids.contains(&4), m >= 6, "month {m}: {ids:?}");
        assert_eq!(rebar.is_some(), m >= 12, "month {m}");
        assert_eq!(ids.contains(&5), m >= 12, "month {m}: {ids:?}");
        if let Some(s) = spall {
            assert!((30.0..=80.0).contains(&s.depth_mm), "{s:?}");
            assert!(s.area_m2 > 0.01 && s.component == "girder_1");
        }
        if let Some(r) = rebar {
            assert!(r.length_mm > 50.0 && r.depth_mm < spall.unwrap().depth_mm);
        }
        // The cavity is real geometry: its pixels back-project behind the web's
        // face (y = -3.8 m), by up to the spall's depth.
        if let Some(s) = spall {
            let (h, w, depth) = read_npy(&epoch(m).join(format!("gt/depth/frame_{VIEWS:03}.npy")));
            let (_, inst) = instance_ids(m, VIEWS);
            let ([fx, fy, cx, cy], cams) = poses(&epoch(m).join("transforms.json"));
            let c = &cams[VIEWS];
            let behind: Vec<f64> = (0..h * w)
                .filter(|&i| inst[i] == 4)
                .map(|i| {
                    let z = f64::from(depth[i]);
                    let pc = [
                        ((i % w) as f64 + 0.5 - cx) / fx * z,
                        ((i / w) as f64 + 0.5 - cy) / fy * z,
                        z,
                    ];
                    c[1][0] * pc[0] + c[1][1] * pc[1] + c[1][2] * pc[2] + c[1][3] + 3.8
                })
                .collect();
            let deepest = behind.iter().copied().fold(0.0, f64::max);
            assert!(
                behind
                    .iter()
                    .all(|&d| (-1e-3..=s.depth_mm / 1000.0 + 1e-3).contains(&d)),
                "{behind:?}"
            );
            assert!(
                deepest > 0.5 * s.depth_mm / 1000.0,
                "deepest {deepest} m, spall {} mm",
                s.depth_mm
            );
        }
    }
}

#[test]
fn priors_are_off_by_gps_imu_amounts_and_epochs_are_reflown() {
    let mut previous: Option<Vec<Matrix4>> = None;
    for &m in &EPOCHS {
        let (_, truth) = poses(&epoch(m).join("transforms.json"));
        let (_, prior) = poses(&epoch(m).join("transforms_prior.json"));
        assert_eq!(truth.len(), VIEWS + 2);
        for (t, p) in truth.iter().zip(&prior) {
            let moved = (0..3)
                .map(|r| (t[r][3] - p[r][3]).powi(2))
                .sum::<f64>()
                .sqrt();
            // Angle of P·Tᵀ from its trace.
            let trace: f64 = (0..3)
                .map(|i| (0..3).map(|k| p[i][k] * t[i][k]).sum::<f64>())
                .sum();
            let turned = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
            assert!((0.1 - 1e-9..=0.3 + 1e-9).contains(&moved), "moved {moved}");
            assert!(
                (1.0 - 1e-6..=2.0 + 1e-6).contains(&turned),
                "turned {turned}"
            );
        }
        if let Some(prev) = &previous {
            for (a, b) in prev.iter().zip(&truth) {
                let d = (0..3)
                    .map(|r| (a[r][3] - b[r][3]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!(d > 1e-4 && d < 0.5, "re-flown pose moved {d} m");
            }
        }
        previous = Some(truth);
    }
}

#[test]
fn change_masks_appear_only_where_defects_changed() {
    for &m in &EPOCHS {
        let mut changed = 0;
        for f in 0..VIEWS + 2 {
            let mask = image::open(epoch(m).join(format!("gt/change/frame_{f:03}.png")))
                .unwrap()
                .into_luma8();
            let (_, inst) = instance_ids(m, f);
            for (c, id) in mask.as_raw().iter().zip(&inst) {
                assert!(*c == 0 || *c == 255);
                if *c == 255 {
                    changed += 1;
                    assert_ne!(*id, 0, "month {m} frame {f}: change outside any defect");
                }
            }
        }
        eprintln!("month {m}: {changed} changed pixels");
        assert_eq!(changed == 0, m == 0, "month {m}");
    }
}

#[test]
fn images_are_srgb_pngs_of_the_configured_size() {
    let img = image::open(epoch(0).join("images/frame_000.png")).unwrap();
    let rgb = img.as_rgb8().expect("8-bit RGB");
    assert_eq!(rgb.dimensions(), (96, 72));
    let mean = rgb.as_raw().iter().map(|&v| f64::from(v)).sum::<f64>() / rgb.as_raw().len() as f64;
    assert!((40.0..230.0).contains(&mean), "mean {mean}");
    let t = json(&epoch(0).join("transforms.json"));
    assert_eq!(t["frames"][0]["file_path"], "images/frame_000.png");
    assert_eq!((t["w"].as_u64(), t["h"].as_u64()), (Some(96), Some(72)));
}

#[test]
fn the_epoch_reader_takes_a_synthetic_epoch_with_its_prior() {
    let dir = epoch(6);
    let set = twinvault_ingest::cameras::read_camera_set(&dir).unwrap();
    let (k, truth) = poses(&dir.join("transforms.json"));
    let (_, prior) = poses(&dir.join("transforms_prior.json"));
    assert_eq!(set.frames.len(), VIEWS + 2);
    for (i, f) in set.frames.iter().enumerate() {
        assert_eq!(f.file_name, format!("frame_{i:03}.png"));
        assert_eq!((f.intrinsics.width, f.intrinsics.height), (96, 72));
        assert_eq!(
            [
                f.intrinsics.fx,
                f.intrinsics.fy,
                f.intrinsics.cx,
                f.intrinsics.cy
            ],
            k
        );
        // The prior is what the reader starts from; the true pose is its reference.
        assert_eq!(f.pose, prior[i]);
        assert_eq!(f.reference_pose, Some(truth[i]));
    }
}

#[test]
fn reference_depth_is_the_first_surface_and_differs_only_in_cavities() {
    assert!(!epoch(0).join("gt/reference_depth").exists());
    for &m in &EPOCHS[1..] {
        let (_, inst) = instance_ids(m, VIEWS);
        let file = format!("frame_{VIEWS:03}.npy");
        let (h, w, now) = read_npy(&epoch(m).join("gt/depth").join(&file));
        let (rh, rw, reference) = read_npy(&epoch(m).join("gt/reference_depth").join(&file));
        assert_eq!((rh, rw), (h, w));
        // Cracks are paint on the surface: only the spall (4) and its bar (5) move it.
        let moved: Vec<usize> = (0..h * w)
            .filter(|&i| (now[i] - reference[i]).abs() > 1e-4)
            .collect();
        assert!(moved.iter().all(|&i| matches!(inst[i], 4 | 5)), "month {m}");
        assert_eq!(
            !moved.is_empty(),
            m >= 6,
            "month {m}: {} moved",
            moved.len()
        );
        // A cavity lies behind the first surface.
        assert!(moved.iter().all(|&i| now[i] > reference[i]), "month {m}");
    }
}

#[test]
fn inspection_closeups_frame_their_defect_at_the_asked_footprint() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("synth_closeup_footprint");
    let _ = std::fs::remove_dir_all(&dir);
    let config = SynthConfig {
        seed: 3,
        views: 1,
        // The spall's site, then crack 1's.
        closeups: 2,
        epochs: vec![0, 12],
        width: 64,
        height: 48,
        closeup_footprint_mm: Some(2.0),
        ..SynthConfig::default()
    };
    write_scene(&config, &dir, &mut |_| {}).unwrap();
    let last = dir.join("epoch_12");
    let set = twinvault_ingest::cameras::read_camera_set(&last).unwrap();
    let route = &set.frames[0].intrinsics;
    assert_eq!((route.width, route.height), (64, 48));
    let closeup = &set.frames[2].intrinsics;
    // 1 m from the face: 2 mm per pixel is a focal length of 500 pixels.
    assert!((closeup.fx - 500.0).abs() < 1e-6, "fx {}", closeup.fx);
    let (w, h) = (closeup.width as usize, closeup.height as usize);
    let image = image::open(last.join("images/frame_002.png")).unwrap();
    assert_eq!((image.width() as usize, image.height() as usize), (w, h));
    let instances = image::open(last.join("gt/instances/frame_002.png"))
        .unwrap()
        .into_luma16()
        .into_raw();
    // The whole crack is in the frame, clear of its edges, and fills much of it.
    let crack: Vec<(usize, usize)> = (0..w * h)
        .filter(|&p| instances[p] == 1)
        .map(|p| (p % w, p / w))
        .collect();
    assert!(!crack.is_empty(), "crack 1 is not in its close-up");
    let (x0, x1) = (
        crack.iter().map(|c| c.0).min().unwrap(),
        crack.iter().map(|c| c.0).max().unwrap(),
    );
    let (y0, y1) = (
        crack.iter().map(|c| c.1).min().unwrap(),
        crack.iter().map(|c| c.1).max().unwrap(),
    );
    assert!(
        x0 > 0 && y0 > 0 && x1 + 1 < w && y1 + 1 < h,
        "cut by the frame"
    );
    assert!(
        (x1 - x0).max(y1 - y0) * 2 > h,
        "a {}-pixel crack in a {w}×{h} frame",
        (x1 - x0).max(y1 - y0)
    );
}
