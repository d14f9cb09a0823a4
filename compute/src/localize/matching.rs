//! Dense coarse-to-fine matching on a lattice of the new image: normalised
//! cross-correlation of fused features in a window around the same pixel of the
//! render, a uniqueness test at the coarsest level, a median vote over lattice
//! neighbours, refinement down the pyramid, a left-right check and a subpixel peak.

use rayon::prelude::*;

use super::spatial::Plane;
use crate::field::PinholeCamera;

/// A feature patch whose standard deviation is below this carries no structure
/// to match (contrast-normalised features have unit deviation on texture).
const MIN_FEATURE_STD: f32 = 0.1;
/// Half-size of the window searched at each level finer than the coarsest.
const REFINE_RADIUS: isize = 2;
/// Half-size, in lattice nodes, of the median vote on coarse displacements.
const VOTE_RADIUS: isize = 2;

/// One correspondence: a pixel of the new image and the twin's world point
/// matched to it in the render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Lattice node (column, row) the match was made at.
    pub node: (usize, usize),
    /// Image point `(u, v)` in the new image, pixel centres at `i + 0.5`.
    pub pixel: [f64; 2],
    pub world: [f64; 3],
    /// NCC at the level-0 peak.
    pub score: f32,
}

/// What [`match_lattice`] needs of the configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchParams {
    pub lattice_step: usize,
    pub patch_radius: usize,
    /// Largest displacement sought, level-0 pixels.
    pub search_radius_px: f64,
    pub min_score: f32,
    pub uniqueness_margin: f32,
}

/// Matches every lattice node of `new` (feature pyramid of the new image) into
/// `reference` (the render's, same sizes), whose world points are `coords`.
pub fn match_lattice(
    new: &[Plane],
    reference: &[Plane],
    coords: &[Option<[f32; 3]>],
    render_camera: &PinholeCamera,
    p: &MatchParams,
) -> Vec<Match> {
    let step = p.lattice_step.max(1);
    let nodes_along = |len: usize| {
        (0..)
            .map(|k| step / 2 + k * step)
            .take_while(move |&c| c < len)
    };
    let xs: Vec<usize> = nodes_along(new[0].width).collect();
    let ys: Vec<usize> = nodes_along(new[0].height).collect();
    let nodes: Vec<(usize, usize)> = (0..ys.len())
        .flat_map(|j| (0..xs.len()).map(move |i| (i, j)))
        .collect();
    let top = new.len() - 1;
    let coarse_radius = (p.search_radius_px / f64::from(1u32 << top))
        .ceil()
        .max(1.0) as isize;
    let coarse: Vec<Option<(isize, isize)>> = nodes
        .par_iter()
        .map(|&(i, j)| {
            coarse_search(
                &new[top],
                &reference[top],
                xs[i],
                ys[j],
                top,
                coarse_radius,
                p,
            )
        })
        .collect();
    let (nx, ny) = (xs.len() as isize, ys.len() as isize);
    nodes
        .par_iter()
        .filter_map(|&(i, j)| {
            let start = vote(&coarse, i as isize, j as isize, nx, ny)?;
            refine(
                new,
                reference,
                coords,
                render_camera,
                (xs[i], ys[j]),
                start,
                p,
            )
            .map(|(pixel, world, score)| Match {
                node: (i, j),
                pixel,
                world,
                score,
            })
        })
        .collect()
}

/// The best displacement (level-0 pixels) of the node at `(x, y)` on `level`,
/// `None` where there is no structure or the runner-up peak is nearly as good.
fn coarse_search(
    new: &Plane,
    reference: &Plane,
    x: usize,
    y: usize,
    level: usize,
    radius: isize,
    p: &MatchParams,
) -> Option<(isize, isize)> {
    let (cx, cy) = ((x >> level) as isize, (y >> level) as isize);
    let template = Template::new(new, cx, cy, p.patch_radius)?;
    let mut scored = Vec::with_capacity(((2 * radius + 1) * (2 * radius + 1)) as usize);
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            if let Some(s) = template.score(reference, cx + dx, cy + dy) {
                scored.push((s, dx, dy));
            }
        }
    }
    let &(best, bx, by) = scored.iter().max_by(|a, b| a.0.total_cmp(&b.0))?;
    let runner_up = scored
        .iter()
        .filter(|s| (s.1 - bx).abs() > 1 || (s.2 - by).abs() > 1)
        .map(|s| s.0)
        .fold(f32::NEG_INFINITY, f32::max);
    (best - runner_up >= p.uniqueness_margin).then_some((bx << level, by << level))
}

/// Component-wise median of the valid coarse displacements around node `(i, j)`.
fn vote(
    coarse: &[Option<(isize, isize)>],
    i: isize,
    j: isize,
    nx: isize,
    ny: isize,
) -> Option<(isize, isize)> {
    let mut dx = Vec::new();
    let mut dy = Vec::new();
    for vj in (j - VOTE_RADIUS).max(0)..(j + VOTE_RADIUS + 1).min(ny) {
        for vi in (i - VOTE_RADIUS).max(0)..(i + VOTE_RADIUS + 1).min(nx) {
            if let Some((a, b)) = coarse[(vj * nx + vi) as usize] {
                dx.push(a);
                dy.push(b);
            }
        }
    }
    if dx.is_empty() {
        return None;
    }
    dx.sort_unstable();
    dy.sort_unstable();
    Some((dx[dx.len() / 2], dy[dy.len() / 2]))
}

/// Refines `start` down the finer levels, then checks and localises the level-0
/// peak: `(new pixel, world point, score)`.
fn refine(
    new: &[Plane],
    reference: &[Plane],
    coords: &[Option<[f32; 3]>],
    render_camera: &PinholeCamera,
    (x, y): (usize, usize),
    start: (isize, isize),
    p: &MatchParams,
) -> Option<([f64; 2], [f64; 3], f32)> {
    let (mut dx, mut dy) = start;
    for level in (0..new.len() - 1).rev() {
        let (cx, cy) = ((x >> level) as isize, (y >> level) as isize);
        let template = Template::new(&new[level], cx, cy, p.patch_radius)?;
        let (px, py) = (cx + (dx >> level), cy + (dy >> level));
        let (_, bx, by) = best_in(&template, &reference[level], px, py, REFINE_RADIUS)?;
        dx = (bx - cx) << level;
        dy = (by - cy) << level;
    }
    let (x, y) = (x as isize, y as isize);
    let (rx, ry) = (x + dx, y + dy);
    let template = Template::new(&new[0], x, y, p.patch_radius)?;
    let centre = template.score(&reference[0], rx, ry)?;
    // Left-right check: the render's patch must find its way back to this node.
    let back = Template::new(&reference[0], rx, ry, p.patch_radius)?;
    let (_, fx, fy) = best_in(&back, &new[0], x, y, REFINE_RADIUS)?;
    if centre < p.min_score || (fx - x).abs() > 1 || (fy - y).abs() > 1 {
        return None;
    }
    let offset = |minus: Option<f32>, plus: Option<f32>| -> f64 {
        match (minus, plus) {
            (Some(m), Some(q)) if m - 2.0 * centre + q < 0.0 => {
                (0.5 * (m - q) / (m - 2.0 * centre + q)).clamp(-0.5, 0.5) as f64
            }
            _ => 0.0,
        }
    };
    let sx = offset(
        template.score(&reference[0], rx - 1, ry),
        template.score(&reference[0], rx + 1, ry),
    );
    let sy = offset(
        template.score(&reference[0], rx, ry - 1),
        template.score(&reference[0], rx, ry + 1),
    );
    let world = world_at(
        coords,
        reference[0].width,
        reference[0].height,
        rx as f64 + sx,
        ry as f64 + sy,
        render_camera,
    )?;
    Some(([x as f64 + 0.5, y as f64 + 0.5], world, centre))
}

/// The best `(score, x, y)` within `radius` of `(px, py)`.
fn best_in(
    template: &Template,
    plane: &Plane,
    px: isize,
    py: isize,
    radius: isize,
) -> Option<(f32, isize, isize)> {
    (-radius..=radius)
        .flat_map(|dy| (-radius..=radius).map(move |dx| (px + dx, py + dy)))
        .filter_map(|(qx, qy)| template.score(plane, qx, qy).map(|s| (s, qx, qy)))
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// The bilinear world point at fractional pixel index `(fx, fy)`; `None` where a
/// corner shows nothing or the corners straddle a depth edge (spread beyond
/// eight pixel footprints).
fn world_at(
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

/// A mean-subtracted square patch of one plane, to correlate against others.
struct Template {
    values: Vec<f32>,
    norm: f32,
    radius: isize,
}

impl Template {
    fn new(plane: &Plane, cx: isize, cy: isize, radius: usize) -> Option<Self> {
        let r = radius as isize;
        let mut values: Vec<f32> = (-r..=r)
            .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
            .map(|(dx, dy)| plane.at(cx + dx, cy + dy))
            .collect();
        let mean = values.iter().sum::<f32>() / values.len() as f32;
        values.iter_mut().for_each(|v| *v -= mean);
        let norm = values.iter().map(|v| v * v).sum::<f32>().sqrt();
        let floor = MIN_FEATURE_STD * (values.len() as f32).sqrt();
        (norm >= floor).then_some(Self {
            values,
            norm,
            radius: r,
        })
    }

    /// NCC with the patch of `plane` centred at `(cx, cy)`; `None` when that centre
    /// is outside the plane or the patch is flat.
    fn score(&self, plane: &Plane, cx: isize, cy: isize) -> Option<f32> {
        if cx < 0 || cy < 0 || cx >= plane.width as isize || cy >= plane.height as isize {
            return None;
        }
        let r = self.radius;
        let (mut sum, mut sum_sq, mut cross) = (0.0f32, 0.0f32, 0.0f32);
        let mut k = 0;
        for dy in -r..=r {
            for dx in -r..=r {
                let b = plane.at(cx + dx, cy + dy);
                sum += b;
                sum_sq += b * b;
                cross += self.values[k] * b;
                k += 1;
            }
        }
        let n = self.values.len() as f32;
        let var = sum_sq - sum * sum / n;
        let floor = MIN_FEATURE_STD * MIN_FEATURE_STD * n;
        (var >= floor).then(|| cross / (self.norm * var.sqrt()))
    }
}
