//! A reference view carried to a nearby camera without rendering: each pixel
//! of the new camera finds the source pixel that shows what lies on its ray
//! (or, where the twin shows nothing, its direction, as for the sky). The middle
//! rounds of localization move the pose by centimetres, so this stands in for
//! a render: a few projections per pixel against a march through the field.

use super::ReferenceView;
use super::photograph::bilinear;
use crate::field::{PinholeCamera, Ray};
use crate::update::dilate;

/// Where a pixel with no world point is taken to lie: far enough that a
/// camera step of metres moves it by less than a pixel.
const FAR_M: f64 = 1e6;

/// Steps of the search for the source pixel a ray sees: from the direction,
/// the first step lands within the camera step's parallax and the next on
/// the pixel, across a depth edge one more.
const FIXED_POINT_STEPS: usize = 4;

impl ReferenceView {
    /// This view as `camera` would see it: each pixel follows its own ray to
    /// where the source shows something (a fixed point: the source pixel its
    /// ray's point falls in gives the next depth along the ray), and takes the
    /// source's colour there, between pixels, and its world point where the
    /// source has one. The depth is the pixel's own, as a render's is, not
    /// the nearest of a neighbourhood's (a forward splat's z-buffer scrambles
    /// fog, whose expected depth jumps from pixel to pixel). Where the source
    /// does not reach, its nearest edge pixel's colour, and no world point
    /// within `edge_margin_px` of there. `surface`, where the source has one,
    /// is carried the same way: the source pixel's surface point moved onto
    /// the new pixel's ray (its distance along that ray kept).
    pub fn warped_to(&self, camera: &PinholeCamera, edge_margin_px: usize) -> ReferenceView {
        let (w, h) = (camera.width, camera.height);
        let channels = self.image.channels;
        let mut image = crate::freq::ImageF32::filled(w, h, channels, 0.0);
        let mut coords = vec![None; w * h];
        let mut surface = self.surface.as_ref().map(|_| vec![None; w * h]);
        let mut colour_depth = vec![f32::INFINITY; w * h];
        let mut outside = vec![false; w * h];
        let mut sample = vec![0.0f32; channels];
        for q in 0..w * h {
            let ray = camera.ray(q % w, q / w);
            let Some((p, t)) = self.source_along(&ray) else {
                continue;
            };
            let world = point_at(&ray, t);
            let Some((u, v, _)) = self.camera.project(world) else {
                continue;
            };
            // Inside the source (its pixel was found) but maybe past the
            // outermost pixel centres: the edge pixel's colour.
            let (x, y) = (
                (u - 0.5).clamp(0.0, (self.camera.width - 1) as f64),
                (v - 0.5).clamp(0.0, (self.camera.height - 1) as f64),
            );
            if !bilinear(&self.image, x, y, &mut sample) {
                continue;
            }
            image.data[q * channels..(q + 1) * channels].copy_from_slice(&sample);
            let (sw, sh) = (self.camera.width as f64, self.camera.height as f64);
            outside[q] = !(u >= 0.0 && v >= 0.0 && u < sw && v < sh);
            if t < FAR_M && !outside[q] {
                colour_depth[q] = t as f32;
                coords[q] = self.coords[p].map(|_| world.map(|c| c as f32));
                if let (Some(out), Some(source)) = (surface.as_mut(), &self.surface) {
                    out[q] = source[p].map(|x| onto_ray(&ray, x));
                }
            }
        }
        // As a render seen through a photograph keeps no world point near
        // where the photograph does not reach: patches there mix in colours
        // the twin does not have.
        let near_outside = dilate(&outside, w, h, edge_margin_px);
        for (q, _) in near_outside.iter().enumerate().filter(|(_, n)| **n) {
            coords[q] = None;
            if let Some(s) = surface.as_mut() {
                s[q] = None;
            }
        }
        ReferenceView {
            camera: *camera,
            image,
            coords,
            surface,
            colour_depth: Some(colour_depth),
        }
    }

    /// The source pixel `ray` (of a camera near this view's) sees and the
    /// distance along `ray` of what that pixel shows, from the direction
    /// alone in [`FIXED_POINT_STEPS`] steps (the edge pixel nearest where the
    /// ray leaves the source); `None` where the ray's points are behind it.
    fn source_along(&self, ray: &Ray) -> Option<(usize, f64)> {
        let mut t = FAR_M;
        let mut pixel = None;
        for _ in 0..FIXED_POINT_STEPS {
            let p = self.pixel_of(point_at(ray, t))?;
            let seen = self.colour_point(p);
            // The distance along the ray of the point the source pixel shows.
            let along: f64 = (0..3)
                .map(|k| (seen[k] - f64::from(ray.origin[k])) * f64::from(ray.dir[k]))
                .sum();
            t = along.max(1e-3);
            if pixel == Some(p) {
                break;
            }
            pixel = Some(p);
        }
        pixel.map(|p| (p, t))
    }

    /// The source pixel `world` projects into, or the edge pixel nearest it.
    fn pixel_of(&self, world: [f64; 3]) -> Option<usize> {
        let c = &self.camera;
        let (u, v, _) = c.project(world)?;
        let (x, y) = (
            u.clamp(0.0, (c.width - 1) as f64),
            v.clamp(0.0, (c.height - 1) as f64),
        );
        Some(y as usize * c.width + x as usize)
    }

    /// Where pixel `p`'s colour comes from: its colour depth, else its world
    /// point, else far along its ray.
    fn colour_point(&self, p: usize) -> [f64; 3] {
        let ray = self
            .camera
            .ray(p % self.camera.width, p / self.camera.width);
        let depth = self.colour_depth.as_ref().map(|d| d[p]);
        match (depth, self.coords[p]) {
            (Some(t), _) if t.is_finite() && t > 0.0 => {
                std::array::from_fn(|k| f64::from(ray.origin[k] + t * ray.dir[k]))
            }
            (Some(_), _) | (None, None) => far_along(&ray),
            (None, Some(x)) => x.map(f64::from),
        }
    }
}

/// The point of `ray` as far along it as `x` is.
fn onto_ray(ray: &Ray, x: [f32; 3]) -> [f32; 3] {
    let along: f32 = (0..3).map(|k| (x[k] - ray.origin[k]) * ray.dir[k]).sum();
    std::array::from_fn(|k| ray.origin[k] + along * ray.dir[k])
}

fn far_along(ray: &Ray) -> [f64; 3] {
    point_at(ray, FAR_M)
}

fn point_at(ray: &Ray, t: f64) -> [f64; 3] {
    std::array::from_fn(|k| f64::from(ray.origin[k]) + t * f64::from(ray.dir[k]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::PinholeCamera;
    use crate::freq::ImageF32;

    /// A camera at `x` metres along the world x axis looking down +z.
    fn camera(x: f64) -> PinholeCamera {
        PinholeCamera {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 50.0,
            cx: 32.0,
            cy: 24.0,
            c2w: [
                [1.0, 0.0, 0.0, x],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
        }
    }

    /// A wall at z = 5 with a horizontal ramp of colour, seen from `cam`;
    /// above y = −1.55 m (the top 8 rows from `camera`) it shows nothing (no
    /// world point) and is white.
    fn wall_view(cam: &PinholeCamera) -> ReferenceView {
        let (w, h) = (cam.width, cam.height);
        let mut image = ImageF32::filled(w, h, 1, 1.0);
        let coords: Vec<Option<[f32; 3]>> = (0..w * h)
            .map(|p| {
                let ray = cam.ray(p % w, p / w);
                let t = 5.0 / ray.dir[2];
                let x: [f32; 3] = std::array::from_fn(|k| ray.origin[k] + t * ray.dir[k]);
                (x[1] >= -1.55).then_some(x)
            })
            .collect();
        for (value, x) in image.data.iter_mut().zip(&coords) {
            if let Some(x) = x {
                *value = (x[0] + 3.0) / 6.0;
            }
        }
        ReferenceView {
            camera: *cam,
            image,
            coords,
            surface: None,
            colour_depth: None,
        }
    }

    #[test]
    fn warping_to_its_own_camera_changes_nothing() {
        let view = wall_view(&camera(0.0));
        assert_close(&view.warped_to(&camera(0.0), 0), &view, 1e-4);
    }

    #[test]
    fn colours_without_a_world_point_move_by_their_colour_depth() {
        // The wall seen through fog too thin to keep world points: its
        // colours still lie 5 m away and shift with the camera like the wall's.
        let (from, to) = (camera(0.0), camera(0.1));
        let mut foggy = wall_view(&from);
        foggy.colour_depth = Some(
            (0..foggy.coords.len())
                .map(|p| 5.0 / from.depth_cosine(&from.ray(p % 64, p / 64)) as f32)
                .collect(),
        );
        foggy.coords.fill(None);
        let warped = foggy.warped_to(&to, 0);
        let truth = wall_view(&to);
        assert!(warped.coords.iter().all(Option::is_none));
        let rows = 9 * to.width..to.width * to.height;
        let off = rows
            .filter(|p| p % to.width < to.width - 2)
            .map(|p| (warped.image.data[p] - truth.image.data[p]).abs())
            .fold(0f32, f32::max);
        assert!(off < 0.02, "colour off by {off}");
    }

    /// Same camera, coverage and (within `tol`) colours and world points.
    fn assert_close(a: &ReferenceView, b: &ReferenceView, tol: f32) {
        assert_eq!(a.camera, b.camera);
        for (p, (x, y)) in a.coords.iter().zip(&b.coords).enumerate() {
            match (x, y) {
                (Some(x), Some(y)) => assert!((0..3).all(|k| (x[k] - y[k]).abs() < tol), "{p}"),
                (None, None) => {}
                _ => panic!("pixel {p}: {x:?} against {y:?}"),
            }
            assert!((a.image.data[p] - b.image.data[p]).abs() < tol, "pixel {p}");
        }
    }

    #[test]
    fn a_wall_warped_to_a_shifted_camera_matches_the_view_from_there() {
        let (from, to) = (camera(0.0), camera(0.1));
        let warped = wall_view(&from).warped_to(&to, 0);
        let truth = wall_view(&to);
        // 0.1 m at 5 m and f = 50 is a 1 px shift: the column it uncovers on
        // the right has no source, everything else lies on the true wall.
        let mut checked = 0;
        for p in (9 * to.width)..(to.width * to.height) {
            if p % to.width >= to.width - 2 {
                continue;
            }
            let (a, b) = (
                warped.coords[p].expect("on the wall"),
                truth.coords[p].unwrap(),
            );
            let off = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt();
            assert!(off < 0.11, "pixel {p}: {off} m off");
            assert!((warped.image.data[p] - truth.image.data[p]).abs() < 0.02);
            checked += 1;
        }
        assert!(checked > 2000);
        assert!(warped.coords[..8 * to.width].iter().all(Option::is_none));
        assert!(warped.surface.is_none(), "none in the source, none warped");
    }

    #[test]
    fn a_surface_behind_the_colours_is_carried_onto_the_new_rays() {
        // X̂ read 0.2 m behind the wall (a median depth past the expected
        // one): warped, it stays 0.2 m behind the wall along the new rays.
        let (from, to) = (camera(0.0), camera(0.1));
        let mut view = wall_view(&from);
        view.surface = Some(
            view.coords
                .iter()
                .enumerate()
                .map(|(p, x)| {
                    let ray = from.ray(p % 64, p / 64);
                    x.map(|x| std::array::from_fn(|k| x[k] + 0.2 * ray.dir[k]))
                })
                .collect(),
        );
        let warped = view.warped_to(&to, 0);
        let surface = warped.surface.as_ref().expect("carried");
        let mut checked = 0;
        for (p, x) in surface.iter().enumerate().skip(9 * to.width) {
            if p % to.width >= to.width - 2 {
                continue;
            }
            let x = x.expect("behind the wall");
            let ray = to.ray(p % to.width, p / to.width);
            let along: f32 = (0..3).map(|k| (x[k] - ray.origin[k]) * ray.dir[k]).sum();
            // The wall's distance along this ray, plus 0.2 m, within what a
            // pixel's footprint on the wall (0.1 m) adds along a slanted ray.
            let truth = 5.0 / ray.dir[2] + 0.2;
            assert!(
                (along - truth).abs() < 0.06,
                "pixel {p}: {along} m against {truth}"
            );
            checked += 1;
        }
        assert!(checked > 2000);
        assert!(surface[..8 * to.width].iter().all(Option::is_none));
    }
}
