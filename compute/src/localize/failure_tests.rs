//! Localization that must fail, and say which figure failed: priors too far
//! off, an unrelated structure, limits set out of reach, malformed input.

use super::test_scene::Scene;
use super::tests::{SCENE, near_prior, perturbed, pose_error, timed, truth};
use super::*;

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
        surface: None,
        colour_depth: None,
    };
    let err = localize(&image, &truth(), &broken, &LocalizeConfig::default());
    assert!(
        matches!(&err, Err(LocalizeError::BadInput(why)) if why.contains("render")),
        "{err:?}"
    );
}

#[test]
fn too_few_matches_and_too_large_a_reprojection_error_name_their_figures() {
    let image = SCENE.render(&truth()).image;
    let render = |c: &PinholeCamera| SCENE.render(c);
    let cfg = LocalizeConfig {
        min_matches: 100_000,
        ..LocalizeConfig::default()
    };
    let err = localize(&image, &near_prior(), &render, &cfg);
    assert!(
        matches!(err, Err(LocalizeError::TooFewMatches { needed: 100_000, found }) if found > 1000),
        "{err:?}"
    );
    let cfg = LocalizeConfig {
        max_rms_px: 0.01,
        outer_iterations: 1,
        ..LocalizeConfig::default()
    };
    let err = localize(&image, &near_prior(), &render, &cfg);
    assert!(
        matches!(err, Err(LocalizeError::ReprojectionTooLarge { rms_px, limit_px }) if rms_px > 0.01 && limit_px == 0.01),
        "{err:?}"
    );
}

/// Priors far off in other directions: each either fails or finds the true
/// pose, never a wrong one. A 2 m error along the view axis is still inside
/// the search windows and converges, and is then refused as too far from its
/// prior (`max_correction_m`).
#[test]
fn far_priors_fail_or_converge_but_never_mislead() {
    let truth = truth();
    let image = SCENE.render(&truth).image;
    let cases = [
        ([0.0, 0.0, 2.0], 0.0),
        ([1.15, 1.15, 1.15], 0.0),
        ([0.0, 0.0, 0.0], 10.0),
    ];
    for (offset, turn) in cases {
        let prior = perturbed(&truth, offset, [0.3, 1.0, 0.2], turn);
        let (found, _) = timed(&image, &prior, SCENE, &LocalizeConfig::default());
        let outcome = found.map(|f| pose_error(&f.camera, &truth));
        println!("prior off by {offset:?} m, {turn}°: {outcome:?}");
        match outcome {
            Ok((et, er)) => assert!(
                et < 0.02 && er < 0.2,
                "{offset:?} {turn}°: wrong pose {et} m {er}°"
            ),
            Err(e) => assert!(
                matches!(
                    e,
                    LocalizeError::TooFewInliers { .. }
                        | LocalizeError::TooFewMatches { .. }
                        | LocalizeError::PriorTooFar { .. }
                ),
                "{e}"
            ),
        }
    }
}
