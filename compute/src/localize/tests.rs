//! Localization on the analytic scene, whose true pose and coordinates are known.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::test_scene::Scene;
use super::*;
use crate::localize::pnp::Pose;

const SCENE: Scene = Scene { texture_seed: 7 };

fn camera(centre: [f64; 3], axis_angle: [f64; 3]) -> PinholeCamera {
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

fn truth() -> PinholeCamera {
    camera([0.3, -0.2, 0.0], [0.02, -0.05, 0.01])
}

/// `cam` moved by `offset` metres and turned by `turn_deg` about `axis`.
fn perturbed(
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
fn near_prior() -> PinholeCamera {
    perturbed(&truth(), [0.12, -0.1, 0.13], [0.3, 1.0, 0.2], 2.0)
}

/// Translation (m) and rotation (°) between two cameras.
fn pose_error(a: &PinholeCamera, b: &PinholeCamera) -> (f64, f64) {
    let (pa, pb) = (Pose::of_camera(a), Pose::of_camera(b));
    (
        (pa.centre() - pb.centre()).norm(),
        pa.angle_to(&pb).to_degrees(),
    )
}

/// MAE (m) over pixels both maps cover, and recall@5 cm over every true pixel.
fn coordinate_errors(found: &[Option<[f32; 3]>], truth: &[Option<[f32; 3]>]) -> (f64, f64) {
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
fn timed(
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

/// `gain · I^gamma + N(0, noise²)`, quantised to 8 bits.
fn relit(image: &ImageF32, gain: f32, gamma: f32, noise: f32, seed: u64) -> ImageF32 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = image.clone();
    for v in &mut out.data {
        let (a, b): (f32, f32) = (rng.r#gen::<f32>().max(1e-9), rng.r#gen());
        let normal = (-2.0 * a.ln()).sqrt() * (std::f32::consts::TAU * b).cos();
        *v = ((gain * v.powf(gamma) + noise * normal).clamp(0.0, 1.0) * 255.0).round() / 255.0;
    }
    out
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

/// MAE and recall of a localization against the true coordinates; `None` when it failed.
fn scored(
    found: &Result<Localization, LocalizeError>,
    truth: &[Option<[f32; 3]>],
) -> Option<(f64, f64)> {
    found
        .as_ref()
        .ok()
        .map(|f| coordinate_errors(&f.coords, truth))
}

#[test]
fn changed_illumination_localizes_and_the_fused_branch_keeps_up() {
    let truth = truth();
    let clean = SCENE.render(&truth);
    let variants = [
        (
            "gain 0.5, gamma 1.5, noise 0.02",
            relit(&clean.image, 0.5, 1.5, 0.02, 1),
        ),
        ("low light", relit(&clean.image, 0.08, 1.2, 0.006, 2)),
    ];
    for (name, image) in &variants {
        let mut maes = Vec::new();
        for branch in [Branch::Spatial, Branch::Frequency, Branch::Fused] {
            let cfg = LocalizeConfig {
                branch,
                ..LocalizeConfig::default()
            };
            let (found, took) = timed(image, &near_prior(), SCENE, &cfg);
            let score = scored(&found, &clean.coords);
            match &found {
                Ok(f) => {
                    let (et, er) = pose_error(&f.camera, &truth);
                    println!(
                        "{name}, {branch:?}: pose {:.1} mm {:.3}°, MAE {:.1} mm, recall {:.3}, {} matches {} inliers, gates {:?}, {:.0} ms",
                        et * 1e3,
                        er,
                        score.map_or(f64::NAN, |s| s.0 * 1e3),
                        score.map_or(f64::NAN, |s| s.1),
                        f.matches,
                        f.inliers,
                        f.gates,
                        took.as_secs_f64() * 1e3
                    );
                }
                Err(e) => println!("{name}, {branch:?}: failed: {e}"),
            }
            maes.push(score.map_or(f64::INFINITY, |s| s.0));
        }
        let (fused, worst) = (maes[2], maes[0].max(maes[1]));
        let fused_score = scored(
            &timed(image, &near_prior(), SCENE, &LocalizeConfig::default()).0,
            &clean.coords,
        );
        let (_, recall) = fused_score.expect("the fused branch localizes");
        assert!(
            fused < 0.03 && recall > 0.85,
            "{name}: fused MAE {fused} recall {recall}"
        );
        assert!(
            fused <= worst + 0.005,
            "{name}: fused {fused} against branches {maes:?}"
        );
    }
}

#[test]
fn equation_9_is_invariant_to_a_global_gain_and_offset() {
    let image = SCENE.render(&truth()).image;
    let plane = Plane::new(image.width, image.height, image.luminance()).expect("sizes agree");
    let dimmed = Plane::new(
        plane.width,
        plane.height,
        plane.data.iter().map(|v| 0.5 * v + 0.1).collect(),
    )
    .expect("sizes agree");
    let (a, b) = (
        illumination_robust(&plane, 16, 8),
        illumination_robust(&dimmed, 16, 8),
    );
    let scale = a.data.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let worst = a
        .data
        .iter()
        .zip(&b.data)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        scale > 0.1 && worst < 0.01 * scale,
        "largest difference {worst} of {scale}"
    );
    // The same for one patch spectrum: the standardised magnitudes agree bin by bin.
    use rustfft::num_complex::Complex32;
    let spectrum: Vec<Complex32> = (0..256)
        .map(|k| Complex32::new(((k * 37) % 17) as f32 / 17.0, ((k * 11) % 5) as f32 / 5.0))
        .collect();
    let mut scaled: Vec<Complex32> = spectrum.iter().map(|c| c * 0.5).collect();
    scaled[0] += Complex32::new(0.1 * 256.0, 0.0);
    let mut original = spectrum.clone();
    standardise_magnitude(&mut original);
    standardise_magnitude(&mut scaled);
    for (x, y) in original.iter().zip(&scaled) {
        assert!((x - y).norm() < 1e-3, "{x} vs {y}");
    }
    // A different structure does change it.
    let other = Plane::new(
        plane.width,
        plane.height,
        plane.data.iter().rev().copied().collect(),
    )
    .expect("sizes agree");
    let c = illumination_robust(&other, 16, 8);
    let differs = a
        .data
        .iter()
        .zip(&c.data)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
    assert!(differs > 0.2 * scale, "{differs}");
}

#[test]
fn a_prior_off_by_2_m_fails_on_its_inliers() {
    let truth = truth();
    let image = SCENE.render(&truth).image;
    let far = perturbed(&truth, [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.0);
    let (found, _) = timed(&image, &far, SCENE, &LocalizeConfig::default());
    println!(
        "2 m off: {found:?}",
        found = found.as_ref().map(|f| pose_error(&f.camera, &truth))
    );
    assert!(
        matches!(found, Err(LocalizeError::TooFewInliers { .. })),
        "{found:?}",
        found = found.map(|f| pose_error(&f.camera, &truth))
    );
}

#[test]
fn an_unrelated_structure_fails_on_its_inliers() {
    let truth = truth();
    let image = Scene { texture_seed: 99 }.render(&truth).image;
    let (found, _) = timed(&image, &near_prior(), SCENE, &LocalizeConfig::default());
    println!(
        "unrelated: {found:?}",
        found = found.as_ref().map(|f| pose_error(&f.camera, &truth))
    );
    assert!(
        matches!(found, Err(LocalizeError::TooFewInliers { .. })),
        "{found:?}",
        found = found.map(|f| pose_error(&f.camera, &truth))
    );
}

#[test]
fn the_same_inputs_give_the_same_output() {
    let image = relit(&SCENE.render(&truth()).image, 0.7, 1.2, 0.01, 3);
    let render = |c: &PinholeCamera| SCENE.render(c);
    let cfg = LocalizeConfig::default();
    let first = localize(&image, &near_prior(), &render, &cfg);
    let second = localize(&image, &near_prior(), &render, &cfg);
    assert!(first.is_ok());
    assert_eq!(first, second);
}

#[test]
fn bad_input_names_what_is_wrong() {
    let render = |c: &PinholeCamera| SCENE.render(c);
    let small = ImageF32::filled(32, 24, 1, 0.5);
    let err = localize(&small, &truth(), &render, &LocalizeConfig::default());
    assert!(
        matches!(&err, Err(LocalizeError::BadInput(why)) if why.contains("32×24")),
        "{err:?}"
    );
    let image = SCENE.render(&truth()).image;
    let cfg = LocalizeConfig {
        levels: 0,
        ..LocalizeConfig::default()
    };
    assert!(matches!(
        localize(&image, &truth(), &render, &cfg),
        Err(LocalizeError::BadInput(_))
    ));
    let broken = |c: &PinholeCamera| ReferenceView {
        camera: *c,
        image: ImageF32::filled(2, 2, 1, 0.0),
        coords: Vec::new(),
    };
    let err = localize(&image, &truth(), &broken, &LocalizeConfig::default());
    assert!(
        matches!(&err, Err(LocalizeError::BadInput(why)) if why.contains("render")),
        "{err:?}"
    );
}
