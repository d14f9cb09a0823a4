//! Localization on the analytic scene, whose true pose and coordinates are known.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use nalgebra::{Rotation3, Vector3};

use super::pose::Pose;
use super::test_scene::Scene;
use super::*;

pub(super) const SCENE: Scene = Scene { texture_seed: 7 };

pub(super) fn camera(centre: [f64; 3], axis_angle: [f64; 3]) -> PinholeCamera {
    let r = Rotation3::new(Vector3::from(axis_angle));
    let mut c2w = [[0.0; 4]; 4];
    for row in 0..3 {
        for col in 0..3 {
            c2w[row][col] = r[(row, col)];
        }
        c2w[row][3] = centre[row];
    }
    c2w[3][3] = 1.0;
    PinholeCamera {
        fx: 260.0,
        fy: 260.0,
        cx: 160.0,
        cy: 120.0,
        width: 320,
        height: 240,
        c2w,
    }
}

pub(super) fn truth() -> PinholeCamera {
    camera([0.3, -0.2, 0.0], [0.02, -0.05, 0.01])
}

/// `cam` moved by `offset` metres and turned by `turn_deg` about `axis`.
pub(super) fn perturbed(
    cam: &PinholeCamera,
    offset: [f64; 3],
    axis: [f64; 3],
    turn_deg: f64,
) -> PinholeCamera {
    let pose = Pose::of_camera(cam);
    let turn = Rotation3::new(Vector3::from(axis).normalize() * turn_deg.to_radians());
    let rotation = pose.rotation * turn.into_inner().transpose();
    let centre = pose.centre() + Vector3::from(offset);
    Pose {
        rotation,
        translation: -(rotation * centre),
    }
    .to_camera(cam)
}

/// The 20 cm, 2° prior of the convergence tests.
pub(super) fn near_prior() -> PinholeCamera {
    perturbed(&truth(), [0.12, -0.1, 0.13], [0.3, 1.0, 0.2], 2.0)
}

/// Translation (m) and rotation (°) between two cameras.
pub(super) fn pose_error(a: &PinholeCamera, b: &PinholeCamera) -> (f64, f64) {
    let (pa, pb) = (Pose::of_camera(a), Pose::of_camera(b));
    (
        (pa.centre() - pb.centre()).norm(),
        pa.angle_to(&pb).to_degrees(),
    )
}

/// MAE (m) over pixels both maps cover, and recall@5 cm over every true pixel.
pub(super) fn coordinate_errors(
    found: &[Option<[f32; 3]>],
    truth: &[Option<[f32; 3]>],
) -> (f64, f64) {
    let (mut sum, mut both, mut within, mut total) = (0.0, 0usize, 0usize, 0usize);
    for (f, t) in found.iter().zip(truth) {
        let Some(t) = t else { continue };
        total += 1;
        if let Some(f) = f {
            let e = (0..3)
                .map(|k| f64::from(f[k] - t[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            sum += e;
            both += 1;
            within += usize::from(e < 0.05);
        }
    }
    (
        sum / both.max(1) as f64,
        within as f64 / total.max(1) as f64,
    )
}

/// Localizes `image` from `prior`, returning the result and the time spent
/// outside the render closure.
pub(super) fn timed(
    image: &ImageF32,
    prior: &PinholeCamera,
    scene: Scene,
    cfg: &LocalizeConfig,
) -> (Result<Localization, LocalizeError>, Duration) {
    let rendering = Mutex::new(Duration::ZERO);
    let render = |c: &PinholeCamera| {
        let t = Instant::now();
        let view = scene.render(c);
        if let Ok(mut spent) = rendering.lock() {
            *spent += t.elapsed();
        }
        view
    };
    let t = Instant::now();
    let out = localize(image, prior, &render, cfg);
    let total = t.elapsed();
    let spent = rendering.lock().map(|s| *s).unwrap_or_default();
    (out, total.saturating_sub(spent))
}

#[test]
fn converges_from_a_prior_off_by_20_cm_and_2_degrees() {
    let truth = truth();
    let prior = near_prior();
    let (dt, dr) = pose_error(&prior, &truth);
    assert!(
        (dt - 0.2).abs() < 0.01 && (dr - 2.0).abs() < 0.01,
        "prior {dt} m {dr}°"
    );
    let image = SCENE.render(&truth).image;
    let (found, took) = timed(&image, &prior, SCENE, &LocalizeConfig::default());
    let found = found.expect("localizes");
    let (et, er) = pose_error(&found.camera, &truth);
    let (mae, recall) = coordinate_errors(&found.coords, &SCENE.render(&truth).coords);
    println!(
        "converge: pose {:.1} mm {:.3}°, MAE {:.1} mm, recall@5cm {:.3}, {} matches {} inliers, rms {:.2} px, model {:.1} mm, {} rounds, gates {:?}, {:.0} ms without rendering",
        et * 1e3,
        er,
        mae * 1e3,
        recall,
        found.matches,
        found.inliers,
        found.reprojection_rms_px,
        found.model_rms_m * 1e3,
        found.iterations,
        found.gates,
        took.as_secs_f64() * 1e3
    );
    assert!(et < 0.02 && er < 0.2, "pose error {et} m {er}°");
    assert!(mae < 0.03 && recall > 0.85, "MAE {mae} recall {recall}");
    assert!(
        found.gates.iter().all(|&g| g > 0.5),
        "stable light favours the spatial branch: {:?}",
        found.gates
    );
    let confident = found.confidence.iter().filter(|&&c| c > 0.5).count();
    assert!(
        confident > image.pixel_count() / 2,
        "{confident} confident pixels"
    );
}

#[test]
fn the_same_inputs_give_the_same_output() {
    let grey = super::illumination_tests::relit(&SCENE.render(&truth()).image, 0.7, 1.2, 0.01, 3);
    // An RGB image (a warm tint) goes through the same luminance as the grey render.
    let image = ImageF32 {
        width: grey.width,
        height: grey.height,
        channels: 3,
        data: grey
            .data
            .iter()
            .flat_map(|&v| [v, 0.9 * v, 0.7 * v])
            .collect(),
    };
    let render = |c: &PinholeCamera| SCENE.render(c);
    let cfg = LocalizeConfig::default();
    let first = localize(&image, &near_prior(), &render, &cfg);
    let second = localize(&image, &near_prior(), &render, &cfg);
    assert!(first.is_ok());
    assert_eq!(first, second);
}

/// Prints the time per 320×240 image outside the render closure: renders are
/// cached after a first run, then the least wall time of three runs and their
/// process CPU time (other tests and processes share the cores) are printed.
/// Nothing is asserted about either, only that the runs agree. Tests running
/// alongside share the process and its thread pool, so for clean figures run it
/// alone: `cargo test -p twinvault-compute --lib time_per_image -- --nocapture`.
#[test]
fn time_per_image_is_printed() {
    let image = SCENE.render(&truth()).image;
    let cache: Mutex<Vec<ReferenceView>> = Mutex::new(Vec::new());
    let render = |c: &PinholeCamera| {
        let cached = cache
            .lock()
            .ok()
            .and_then(|views| views.iter().find(|v| v.camera == *c).cloned());
        cached.unwrap_or_else(|| {
            let view = SCENE.render(c);
            if let Ok(mut views) = cache.lock() {
                views.push(view.clone());
            }
            view
        })
    };
    let cfg = LocalizeConfig::default();
    let first = localize(&image, &near_prior(), &render, &cfg);
    let cpu_before = process_cpu_seconds();
    let mut least = Duration::MAX;
    for _ in 0..3 {
        let t = Instant::now();
        let again = localize(&image, &near_prior(), &render, &cfg);
        least = least.min(t.elapsed());
        assert_eq!(again, first);
    }
    let cpu = cpu_before
        .zip(process_cpu_seconds())
        .map(|(a, b)| (b - a) / 3.0);
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "time per image: {:.0} ms wall (least of 3), {} CPU, {} rounds, {} rayon threads, load {}",
        least.as_secs_f64() * 1e3,
        cpu.map_or("unknown".into(), |s| format!("{:.0} ms", s * 1e3)),
        first.as_ref().map_or(0, |f| f.iterations),
        rayon::current_num_threads(),
        load.split_whitespace().next().unwrap_or("?")
    );
}

/// User plus system time of this process from `/proc/self/stat`, at the usual
/// 100 ticks a second; `None` off Linux. Other tests running meanwhile count too.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are 14 and 15.
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}
