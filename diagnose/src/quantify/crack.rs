//! Line-like defects (cracks, exposed bars): centre-line length along the
//! surface from the skeleton, width from the distance transform times the
//! local pixel footprint, area as the sum of pixel footprints.

use super::camera::{V3, WorldMap, norm, sub};
use super::skeleton::{branches, zhang_suen};
use crate::raster::distance_sq;

/// Skeleton pixels between the points whose chord is summed: long enough to
/// smooth the staircase of a pixel chain, short against a crack's meander.
const CHORD_PIXELS: usize = 4;

/// Geometry of one line-like region, metres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LineGeometry {
    pub length_m: f64,
    pub max_width_m: f64,
    /// Area over length.
    pub mean_width_m: f64,
    pub area_m2: f64,
    pub skeleton_pixels: usize,
}

/// The length of a chain of world points, summed over chords of `CHORD_PIXELS`.
pub(super) fn chain_length(points: &[V3]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let mut idx: Vec<usize> = (0..points.len()).step_by(CHORD_PIXELS).collect();
    if *idx.last().unwrap() != points.len() - 1 {
        idx.push(points.len() - 1);
    }
    idx.windows(2)
        .map(|w| norm(sub(points[w[1]], points[w[0]])))
        .sum()
}

/// Measures the region `on` (booleans, rows first, the map's size).
pub fn measure_line(on: &[bool], map: &WorldMap) -> LineGeometry {
    let (w, h) = (map.width, map.height);
    let on: Vec<bool> = on.iter().zip(&map.valid).map(|(&o, &v)| o && v).collect();
    let skel = zhang_suen(&on, w, h);
    let length_m: f64 = branches(&skel, w, h)
        .iter()
        .map(|chain| {
            let pts: Vec<V3> = chain.iter().map(|&p| map.points[p]).collect();
            chain_length(&pts)
        })
        .sum();
    let outside: Vec<bool> = on.iter().map(|&o| !o).collect();
    let dist = distance_sq(&outside, w, h);
    let mut max_width_m: f64 = 0.0;
    for p in (0..w * h).filter(|&p| skel[p]) {
        // A skeleton pixel `d` from the outside sits in a band `2d − 1` pixels wide.
        let width_px = 2.0 * f64::from(dist[p]).sqrt() - 1.0;
        if let Some((_, size)) = map.footprint(p % w, p / w) {
            max_width_m = max_width_m.max(width_px.max(1.0) * size);
        }
    }
    let area_m2: f64 = (0..w * h)
        .filter(|&p| on[p])
        .filter_map(|p| map.footprint(p % w, p / w))
        .map(|(a, _)| a)
        .sum();
    LineGeometry {
        length_m,
        max_width_m,
        mean_width_m: if length_m > 0.0 {
            area_m2 / length_m
        } else {
            0.0
        },
        area_m2,
        skeleton_pixels: skel.iter().filter(|&&s| s).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diagonal_band_on_a_flat_plane_measures_its_length_and_width() {
        // A plane 1 mm per pixel; a band 3 pixels wide along the diagonal.
        let (w, h) = (120, 120);
        let points = (0..w * h)
            .map(|p| [(p % w) as f64 * 1e-3, (p / w) as f64 * 1e-3, 0.0])
            .collect();
        let map = WorldMap {
            width: w,
            height: h,
            points,
            valid: vec![true; w * h],
        };
        let on: Vec<bool> = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as i64, (p / w) as i64);
                (10..110).contains(&x) && (x - y).abs() <= 1
            })
            .collect();
        let g = measure_line(&on, &map);
        let want = 99.0 * 2f64.sqrt() * 1e-3;
        assert!((g.length_m - want).abs() / want < 0.05, "{g:?}");
        // Three pixels across a diagonal band are 3/√2 ≈ 2.1 px wide.
        assert!(g.max_width_m >= 1.5e-3 && g.max_width_m <= 3e-3, "{g:?}");
        assert!((g.area_m2 - 300e-6).abs() < 1e-9, "{g:?}");
    }
}
