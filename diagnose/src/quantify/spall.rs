//! Spalls: depth as the largest deviation behind a reference surface (seed
//! equation 19; the reference is a plane fitted to the ring of valid pixels
//! around the spall, until a reference twin supplies `X_ref` per pixel), area
//! projected on that plane, extent across it, and the convex-hull volume of the
//! spall's points together with their projections on the plane.

use super::camera::{PinholeCamera, V3, WorldMap, add, cross, dot, norm, scale, sub};
use super::geom3::{Plane, fit_plane_robust, hull_volume};
use crate::raster::distance_sq;

/// The ring around a spall that the reference plane is fitted to, in pixels.
pub const RING_INNER: f32 = 3.0;
pub const RING_OUTER: f32 = 12.0;
/// Points given to the hull at most (a subsample keeps it quick).
const HULL_POINTS: usize = 400;

/// Geometry of one cavity-like region, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpallGeometry {
    pub depth_m: f64,
    pub area_m2: f64,
    /// Largest distance across, on the reference plane.
    pub extent_m: f64,
    pub volume_m3: f64,
    /// The reference plane, its normal towards the camera.
    pub plane: Plane,
}

/// Where pixel `(u, v)`'s ray meets `plane`.
fn on_plane(cam: &PinholeCamera, plane: &Plane, u: f64, v: f64) -> Option<V3> {
    let (c, r) = (cam.centre(), cam.ray(u, v));
    let den = dot(plane.normal, r);
    if den.abs() < 1e-12 {
        return None;
    }
    let t = (plane.d - dot(plane.normal, c)) / den;
    (t > 0.0).then(|| add(c, scale(r, t)))
}

/// Measures `region` (booleans, rows first); `defects` marks every defect pixel
/// (kept out of the reference ring). `None` when the ring is too small to fit.
pub fn measure_spall(
    region: &[bool],
    defects: &[bool],
    map: &WorldMap,
    cam: &PinholeCamera,
) -> Option<SpallGeometry> {
    let (w, h) = (map.width, map.height);
    let dist = distance_sq(region, w, h);
    let (r0, r1) = (RING_INNER * RING_INNER, RING_OUTER * RING_OUTER);
    let ring: Vec<V3> = (0..w * h)
        .filter(|&p| dist[p] > r0 && dist[p] <= r1 && !defects[p] && map.valid[p])
        .map(|p| map.points[p])
        .collect();
    if ring.len() < 10 {
        return None;
    }
    let mut plane = fit_plane_robust(&ring)?;
    if plane.signed_distance(cam.centre()) < 0.0 {
        plane = Plane {
            normal: scale(plane.normal, -1.0),
            d: -plane.d,
        };
    }
    let inside: Vec<usize> = (0..w * h).filter(|&p| region[p] && map.valid[p]).collect();
    let depth_m = inside
        .iter()
        .map(|&p| -plane.signed_distance(map.points[p]))
        .fold(0.0, f64::max);
    let mut area_m2 = 0.0;
    for &p in (0..w * h).filter(|&p| region[p]).collect::<Vec<_>>().iter() {
        let (u, v) = ((p % w) as f64, (p / w) as f64);
        if let (Some(a), Some(b), Some(c)) = (
            on_plane(cam, &plane, u, v),
            on_plane(cam, &plane, u + 1.0, v),
            on_plane(cam, &plane, u, v + 1.0),
        ) {
            area_m2 += norm(cross(sub(b, a), sub(c, a)));
        }
    }
    let step = (inside.len() / HULL_POINTS).max(1);
    let sample: Vec<V3> = inside
        .iter()
        .step_by(step)
        .map(|&p| map.points[p])
        .collect();
    let flat: Vec<V3> = sample.iter().map(|&p| plane.project(p)).collect();
    let extent_m = flat
        .iter()
        .flat_map(|a| flat.iter().map(move |b| norm(sub(*a, *b))))
        .fold(0.0, f64::max);
    let mut hull_pts = sample;
    hull_pts.extend(flat);
    Some(SpallGeometry {
        depth_m,
        area_m2,
        extent_m,
        volume_m3: hull_volume(&hull_pts),
        plane,
    })
}
