//! `twinvault synth` is deterministic: the same configuration gives the same
//! bytes in every file (whatever the thread count), another seed gives other
//! images; a tunnel's second epoch is the low-light, noisy one; bad
//! configurations are refused with the field named.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use twinvault_ingest::synth::{Scene, SynthConfig, write_scene};

fn small_tunnel(seed: u64) -> SynthConfig {
    SynthConfig {
        scene: Scene::Tunnel,
        seed,
        views: 2,
        closeups: 1,
        epochs: vec![0, 3],
        width: 64,
        height: 48,
        point_spacing: 0.05,
        closeup_footprint_mm: None,
    }
}

fn out(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every file under `root`, by relative path.
fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut map = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path
                    .strip_prefix(root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                map.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    map
}

fn mean_brightness(path: &Path) -> f64 {
    let img = image::open(path).unwrap().into_rgb8();
    img.as_raw().iter().map(|&v| f64::from(v)).sum::<f64>() / img.as_raw().len() as f64
}

#[test]
fn same_config_same_bytes_other_seed_other_images() {
    let (a, b, c) = (out("synth_det_a"), out("synth_det_b"), out("synth_det_c"));
    write_scene(&small_tunnel(11), &a, &mut |_| {}).unwrap();
    // The second run on a one-thread pool: rows are rendered in another order.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| write_scene(&small_tunnel(11), &b, &mut |_| {}))
        .unwrap();
    write_scene(&small_tunnel(12), &c, &mut |_| {}).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert!(fa.contains_key("epoch_00/transforms.json"));
    assert!(fa.contains_key("epoch_03/images/frame_000.png"));
    assert!(fa.contains_key("scene.json") && fa.contains_key("epoch_03/gt/points.ply"));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (name, bytes) in &fa {
        assert!(bytes == &fb[name], "{name} differs between identical runs");
    }
    assert_ne!(
        fa["epoch_00/images/frame_000.png"],
        fc["epoch_00/images/frame_000.png"]
    );
    assert_ne!(
        fa["epoch_00/transforms.json"],
        fc["epoch_00/transforms.json"]
    );
}

#[test]
fn tunnel_second_epoch_is_low_light_and_noisy() {
    let dir = out("synth_low_light");
    let mut seen = Vec::new();
    let config = SynthConfig {
        epochs: vec![0, 3, 6],
        ..small_tunnel(5)
    };
    let summary = write_scene(&config, &dir, &mut |p| {
        seen.push((p.epoch_month, p.frame, p.images_done))
    })
    .unwrap();
    assert_eq!(
        summary.epochs.iter().map(|e| e.month).collect::<Vec<_>>(),
        [0, 3, 6]
    );
    assert_eq!(seen.len(), 9);
    assert_eq!(seen[0], (0, 0, 1));
    assert_eq!(seen[8], (6, 2, 9));
    let scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("scene.json")).unwrap()).unwrap();
    let low: Vec<bool> = scene["epochs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["lighting"]["low_light"].as_bool().unwrap())
        .collect();
    assert_eq!(low, [false, true, false]);
    assert_eq!(scene["config"]["scene"], "tunnel");
    let bright = |m: &str| mean_brightness(&dir.join(format!("epoch_{m}/images/frame_001.png")));
    let (day, dim, again) = (bright("00"), bright("03"), bright("06"));
    assert!(dim < 0.8 * day && dim < 0.8 * again, "{day} {dim} {again}");
    // Noise: neighbouring pixels on the smooth wall differ more in low light.
    let roughness = |m: &str| {
        let img = image::open(dir.join(format!("epoch_{m}/images/frame_001.png")))
            .unwrap()
            .into_luma8();
        let (w, h) = img.dimensions();
        let mut sum = 0.0;
        for y in 0..h {
            for x in 1..w {
                sum += (f64::from(img.get_pixel(x, y)[0]) - f64::from(img.get_pixel(x - 1, y)[0]))
                    .abs();
            }
        }
        sum / f64::from(h * (w - 1))
    };
    assert!(
        roughness("03") > roughness("00"),
        "{} {}",
        roughness("03"),
        roughness("00")
    );
}

#[test]
fn bad_configurations_name_the_field() {
    let dir = out("synth_refused");
    let cases = [
        (
            SynthConfig {
                epochs: vec![],
                ..SynthConfig::default()
            },
            "epochs",
        ),
        (
            SynthConfig {
                epochs: vec![0, 6, 3],
                ..SynthConfig::default()
            },
            "epochs",
        ),
        (
            SynthConfig {
                views: 0,
                ..SynthConfig::default()
            },
            "views",
        ),
        (
            SynthConfig {
                width: 2,
                ..SynthConfig::default()
            },
            "width",
        ),
        (
            SynthConfig {
                point_spacing: 0.0,
                ..SynthConfig::default()
            },
            "point_spacing",
        ),
        (
            SynthConfig {
                closeup_footprint_mm: Some(0.0),
                ..SynthConfig::default()
            },
            "closeup_footprint_mm",
        ),
    ];
    for (config, field) in cases {
        let err = write_scene(&config, &dir, &mut |_| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains(field), "{err}");
    }
    assert!(!dir.exists(), "a refused configuration wrote files");
    assert_eq!("tunnel".parse::<Scene>(), Ok(Scene::Tunnel));
    assert!("culvert".parse::<Scene>().is_err());
}
