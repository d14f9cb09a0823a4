//! Localization under changed illumination, per branch, and equation 9's
//! invariance to a global gain and offset.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::tests::{SCENE, coordinate_errors, near_prior, pose_error, timed, truth};
use super::*;

/// `gain · I^gamma + N(0, noise²)`, quantised to 8 bits.
pub(super) fn relit(image: &ImageF32, gain: f32, gamma: f32, noise: f32, seed: u64) -> ImageF32 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = image.clone();
    for v in &mut out.data {
        let (a, b): (f32, f32) = (rng.r#gen::<f32>().max(1e-9), rng.r#gen());
        let normal = (-2.0 * a.ln()).sqrt() * (std::f32::consts::TAU * b).cos();
        *v = ((gain * v.powf(gamma) + noise * normal).clamp(0.0, 1.0) * 255.0).round() / 255.0;
    }
    out
}

/// `image` with the columns left of `edge` darkened to `floor` of their light,
/// through a soft edge a few pixels wide.
fn shadowed(image: &ImageF32, edge: f32, floor: f32) -> ImageF32 {
    let mut out = image.clone();
    for (p, v) in out.data.iter_mut().enumerate() {
        let x = (p % image.width) as f32;
        let lit = 1.0 / (1.0 + (-(x - edge) / 6.0).exp());
        *v *= floor + (1.0 - floor) * lit;
    }
    out
}

/// Mean confidence on the weakly textured wall and elsewhere on the twin.
fn mean_confidence(found: &Localization, truth: &[Option<[f32; 3]>]) -> (f64, f64) {
    let (mut weak, mut rest) = ((0.0, 0usize), (0.0, 0usize));
    for (c, t) in found.confidence.iter().zip(truth) {
        let Some(t) = t else { continue };
        let bin = if test_scene::Scene::weakly_textured(t.map(f64::from)) {
            &mut weak
        } else {
            &mut rest
        };
        bin.0 += f64::from(*c);
        bin.1 += 1;
    }
    (weak.0 / weak.1.max(1) as f64, rest.0 / rest.1.max(1) as f64)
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
    // The flag says whether the change is global, so the pooled statistics of
    // equation 11 must see it; a shadow over part of the image moves them less.
    let variants = [
        (
            "gain 0.5, gamma 1.5, noise 0.02",
            relit(&clean.image, 0.5, 1.5, 0.02, 1),
            true,
        ),
        ("low light", relit(&clean.image, 0.08, 1.2, 0.006, 2), true),
        (
            "shadow over the left half, noise 0.01",
            relit(&shadowed(&clean.image, 140.0, 0.25), 1.0, 1.0, 0.01, 4),
            false,
        ),
    ];
    for (name, image, global) in &variants {
        let mut maes = Vec::new();
        let mut fused_recall = None;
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
            if branch == Branch::Fused {
                fused_recall = score.map(|s| s.1);
                if let Ok(f) = &found {
                    let (weak, rest) = mean_confidence(f, &clean.coords);
                    println!(
                        "{name}: confidence {weak:.3} on the weak texture, {rest:.3} elsewhere"
                    );
                    assert!(
                        weak <= rest,
                        "{name}: weak texture {weak} more confident than {rest}"
                    );
                }
                let gates = found.as_ref().map(|f| f.gates.clone()).unwrap_or_default();
                assert!(
                    !global || gates.iter().all(|&g| g < 0.5),
                    "{name}: the changed light must favour the frequency branch: {gates:?}"
                );
            }
        }
        let (fused, worst) = (maes[2], maes[0].max(maes[1]));
        let recall = fused_recall.expect("the fused branch localizes");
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
