//! The geometry's own edges in a frame: silhouettes (a depth jump, or the
//! surface ending against nothing) and creases (the surface turning). In an
//! image an element's edge is a dark line or a step, which a crack filter takes
//! for a crack; the world map says it is the element's edge.

use super::camera::{V3, WorldMap, cross, norm, sub};
use crate::raster::distance_sq;

/// Steps along a row or column this many times longer on one side than on the
/// other cross a depth jump.
pub const JUMP_RATIO: f64 = 3.0;
/// The surface turning by more than this between the backward and the forward
/// step (sine of the angle, 0.34 ≈ 20°) is a crease; a spall's crater turns by
/// a fraction of a degree per pixel.
pub const CREASE_SINE: f64 = 0.34;
/// Pixels this close to an edge (pixels) lie along it: the image's line at an
/// edge is a few pixels wide after blur, and a narrow face (a fascia, a chamfer)
/// between two edges reads as one line.
pub const EDGE_BAND_PX: f32 = 6.0;
/// Crack pixels this close to an edge (pixels) are the edge's own line: taken
/// out before cracks are grouped, so a joint or a crack that meets an edge is
/// judged on its own.
pub const ON_EDGE_PX: f32 = 2.0;
/// An instance with at least this share of its pixels along edges follows the
/// geometry, not a crack: a crack that starts at an edge runs away from it.
pub const ALONG_EDGE_SHARE: f64 = 0.5;

/// Whether the surface through pixel `p` breaks between the backward step
/// `back` (from the neighbour before to `p`) and the forward step `fwd`.
fn breaks(back: V3, fwd: V3) -> bool {
    let (a, b) = (norm(back), norm(fwd));
    if a <= 0.0 || b <= 0.0 {
        return false;
    }
    a.max(b) > JUMP_RATIO * a.min(b) || norm(cross(back, fwd)) > CREASE_SINE * a * b
}

/// Pixels on a silhouette or a crease of `map`, rows first: a valid pixel
/// beside an invalid one, or where `breaks` holds along its row or column.
pub fn geometric_edges(map: &WorldMap) -> Vec<bool> {
    let (w, h) = (map.width, map.height);
    let mut edge = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let Some(here) = map.at(x, y) else { continue };
            let along = |dx: isize, dy: isize| -> Option<Option<V3>> {
                let (nx, ny) = (x as isize + dx, y as isize + dy);
                if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                    return None;
                }
                Some(map.at(nx as usize, ny as usize))
            };
            edge[y * w + x] = [(1, 0), (0, 1)].into_iter().any(|(dx, dy)| {
                match (along(-dx, -dy), along(dx, dy)) {
                    (Some(None), _) | (_, Some(None)) => true,
                    (Some(Some(before)), Some(Some(after))) => {
                        breaks(sub(here, before), sub(after, here))
                    }
                    _ => false,
                }
            });
        }
    }
    edge
}

/// Squared distance (pixels²) from every pixel to the nearest edge of `map`.
pub fn edge_distance_sq(map: &WorldMap) -> Vec<f32> {
    distance_sq(&geometric_edges(map), map.width, map.height)
}

/// `on` without its pixels within [`ON_EDGE_PX`] of an edge (`near`: from
/// [`edge_distance_sq`]).
pub fn off_edges(on: &[bool], near: &[f32]) -> Vec<bool> {
    let band = ON_EDGE_PX * ON_EDGE_PX;
    on.iter().zip(near).map(|(&o, &d)| o && d > band).collect()
}

/// `label` (instances, rows first, 0 = none) without the instances that lie
/// along edges: [`ALONG_EDGE_SHARE`] of their pixels within [`EDGE_BAND_PX`]
/// of one (`near`: from [`edge_distance_sq`]).
pub fn drop_along_edges(label: &[u32], near: &[f32]) -> Vec<u32> {
    let band = EDGE_BAND_PX * EDGE_BAND_PX;
    let n = label.iter().copied().max().unwrap_or(0) as usize;
    let (mut all, mut along) = (vec![0usize; n + 1], vec![0usize; n + 1]);
    for (&l, &d) in label.iter().zip(near) {
        all[l as usize] += 1;
        along[l as usize] += usize::from(d <= band);
    }
    let keep: Vec<bool> = (0..=n)
        .map(|l| (along[l] as f64) < ALONG_EDGE_SHARE * all[l] as f64)
        .collect();
    label
        .iter()
        .map(|&l| if keep[l as usize] { l } else { 0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map of `w`×`h` pixels whose points come from `f(x, y)`, `None` invalid.
    fn map_of(w: usize, h: usize, f: impl Fn(f64, f64) -> Option<V3>) -> WorldMap {
        let pts: Vec<Option<V3>> = (0..w * h)
            .map(|p| f((p % w) as f64, (p / w) as f64))
            .collect();
        WorldMap {
            width: w,
            height: h,
            points: pts.iter().map(|p| p.unwrap_or([0.0; 3])).collect(),
            valid: pts.iter().map(Option::is_some).collect(),
        }
    }

    #[test]
    fn a_fold_a_step_and_the_sky_are_edges_and_a_gentle_bowl_is_not() {
        let (w, h) = (40, 30);
        let mm = 0.001;
        // A floor (x < 20) with a 1 m step at y = 10, a wall rising from it at
        // x = 20, nothing above y = 3, and in the wall a bowl 0.2 mm deep and
        // 16 mm across.
        let map = map_of(w, h, |x, y| {
            if y < 3.0 {
                return None;
            }
            if x < 20.0 {
                return Some([x * mm, y * mm, if y < 10.0 { 1.0 } else { 0.0 }]);
            }
            let r2 = (x - 30.0).powi(2) + (y - 20.0).powi(2);
            let bowl = 0.2 * mm * (1.0 - r2 / 64.0).max(0.0);
            Some([20.0 * mm - bowl, y * mm, (x - 20.0) * mm])
        });
        let e = geometric_edges(&map);
        let at = |x: usize, y: usize| e[y * w + x];
        assert!(at(20, 20), "the fold");
        assert!(at(5, 10) || at(5, 9), "the step");
        assert!(at(5, 3), "the sky's edge");
        assert!(
            !at(10, 20) && !at(30, 20) && !at(27, 18),
            "a flat face or the bowl"
        );
        // A line along the fold goes; one across it stays.
        let mut label = vec![0u32; w * h];
        for y in 12..28 {
            label[y * w + 22] = 1;
        }
        for x in 1..40 {
            label[24 * w + x] = 2;
        }
        let kept = drop_along_edges(&label, &edge_distance_sq(&map));
        assert!(!kept.contains(&1) && kept.contains(&2));
    }
}
