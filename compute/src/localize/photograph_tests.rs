use super::*;
use crate::localize::tests::{SCENE, camera, near_prior, perturbed, truth};
use crate::localize::{LocalizeConfig, localize};

/// What a twin with the scene's geometry but no colour renders at `c`: flat
/// grey, opaque, its depth `depth_scale` times the true distance.
fn grey_twin(c: &PinholeCamera, depth_scale: f32) -> RenderedView {
    let exact = SCENE.render(c);
    let centre = c.centre();
    let depth: Vec<f32> = exact
        .coords
        .iter()
        .map(|p| match p {
            Some(p) => {
                let d: [f64; 3] = std::array::from_fn(|k| f64::from(p[k]) - centre[k]);
                depth_scale * length(d) as f32
            }
            None => f32::NAN,
        })
        .collect();
    let opacity = exact
        .coords
        .iter()
        .map(|p| if p.is_some() { 1.0 } else { 0.0 })
        .collect();
    RenderedView {
        image: ImageF32::filled(c.width, c.height, 1, 0.5),
        median_depth: depth.clone(),
        depth,
        opacity,
    }
}

fn mean_abs(a: &ImageF32, b: &ImageF32) -> f64 {
    let sum: f64 = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| f64::from((x - y).abs()))
        .sum();
    sum / a.data.len() as f64
}

#[test]
fn the_nearest_photograph_faces_the_same_way_within_reach() {
    let here = truth();
    let near = perturbed(&here, [0.3, 0.0, 0.0], [0.0, 1.0, 0.0], 3.0);
    let nearer_but_turned = perturbed(&here, [0.1, 0.0, 0.0], [0.0, 1.0, 0.0], 90.0);
    let far = perturbed(&here, [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.0);
    let choice = PhotographChoice::default();
    let cameras = [far, nearer_but_turned, near];
    assert_eq!(nearest_photograph(&cameras, &here, &choice), Some(2));
    assert_eq!(nearest_photograph(&cameras[..2], &here, &choice), None);
}

#[test]
fn the_photograph_reprojected_through_the_depth_is_the_view_from_the_new_camera() {
    let here = truth();
    let station = perturbed(&here, [0.2, -0.1, 0.1], [0.0, 1.0, 0.3], 1.5);
    let photo = SCENE.render(&station).image;
    let expected = SCENE.render(&here).image;
    let photograph = Photograph {
        camera: &station,
        image: &photo,
    };
    let view = ReferenceView::through_photograph(&here, grey_twin(&here, 1.0), photograph, 0.5, 0);
    let (warped, raw) = (
        mean_abs(&view.image, &expected),
        mean_abs(&photo, &expected),
    );
    println!("mean |difference|: reprojected {warped:.4}, the photograph as taken {raw:.4}");
    assert!(warped < 0.015 && warped * 3.0 < raw, "{warped} vs {raw}");
    // World points stay the render's, but only where the photograph reaches.
    let rendered = ReferenceView::from_rendered(&here, grey_twin(&here, 1.0), 0.5).coords;
    let kept = view
        .coords
        .iter()
        .zip(&rendered)
        .filter(|(v, _)| v.is_some());
    assert!(kept.clone().all(|(v, r)| v == r));
    let (kept, total) = (kept.count(), rendered.iter().flatten().count());
    assert!(kept < total && kept > total * 9 / 10, "{kept} of {total}");
}

#[test]
fn a_colourless_twin_registers_through_a_photograph_even_with_its_depth_off() {
    let here = truth();
    let image = SCENE.render(&here).image;
    let cfg = LocalizeConfig::default();
    let render_only = |c: &PinholeCamera| ReferenceView::from_rendered(c, grey_twin(c, 1.0), 0.5);
    assert!(localize(&image, &near_prior(), &render_only, &cfg).is_err());
    // The earlier epoch's photograph from the same station, re-flown 15 cm off.
    let station = camera([0.4, -0.25, 0.1], [0.02, -0.06, 0.0]);
    let photo = SCENE.render(&station).image;
    for depth_scale in [1.0, 1.1] {
        let through = |c: &PinholeCamera| {
            let photograph = Photograph {
                camera: &station,
                image: &photo,
            };
            ReferenceView::through_photograph(c, grey_twin(c, depth_scale), photograph, 0.5, 8)
        };
        let found = localize(&image, &near_prior(), &through, &cfg).expect("registers");
        let (c, t) = (found.camera.centre(), here.centre());
        let error = length(std::array::from_fn(|k| c[k] - t[k]));
        println!(
            "depth x{depth_scale}: {:.1} mm off, {} of {} matches",
            error * 1e3,
            found.inliers,
            found.matches
        );
        assert!(error < 0.02, "depth x{depth_scale}: {error} m off");
    }
}
