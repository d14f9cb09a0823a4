//! The twin's world point under a fractional pixel of a render, refused across
//! depth edges, where interpolating coordinates would invent a surface.

use crate::field::PinholeCamera;

/// The bilinear world point at fractional pixel index `(fx, fy)`; `None` where a
/// corner shows nothing or the corners straddle a depth edge (spread beyond
/// eight pixel footprints).
pub fn world_at(
    coords: &[Option<[f32; 3]>],
    w: usize,
    h: usize,
    fx: f64,
    fy: f64,
    camera: &PinholeCamera,
) -> Option<[f64; 3]> {
    if fx < 0.0 || fy < 0.0 || fx > (w - 1) as f64 || fy > (h - 1) as f64 {
        return None;
    }
    let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = (fx - x0 as f64, fy - y0 as f64);
    let corner = |x: usize, y: usize| coords[y * w + x].map(|c| c.map(f64::from));
    let corners = [
        corner(x0, y0)?,
        corner(x1, y0)?,
        corner(x0, y1)?,
        corner(x1, y1)?,
    ];
    let weights = [
        (1.0 - ax) * (1.0 - ay),
        ax * (1.0 - ay),
        (1.0 - ax) * ay,
        ax * ay,
    ];
    let mut world = [0.0; 3];
    for (c, wt) in corners.iter().zip(weights) {
        for k in 0..3 {
            world[k] += wt * c[k];
        }
    }
    let dist = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let spread = corners.iter().map(|c| dist(c, &world)).fold(0.0, f64::max);
    let footprint = dist(&world, &camera.centre()) / camera.fx.max(1e-9);
    (spread <= 8.0 * footprint).then_some(world)
}
