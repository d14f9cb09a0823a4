//! Dense coarse-to-fine matching on a lattice of the new image: normalised
//! cross-correlation of fused features in a window around the same pixel of the
//! render, a uniqueness test at the coarsest level, a median vote over lattice
//! neighbours, refinement down the pyramid, a left-right check and a subpixel peak.

use rayon::prelude::*;

use super::patch::Template;
use super::spatial::Plane;
use super::surface::world_at;
use crate::field::PinholeCamera;

/// Half-size of the window searched at each level finer than the coarsest.
const REFINE_RADIUS: isize = 2;
/// Coarse scores lose `PRIOR_PULL · (d / radius)²` at displacement d: of two
/// near-equal peaks (a repetitive texture's aliases) the one nearer the prior
/// wins, and the uniqueness test weighs them after the pull.
const PRIOR_PULL: f32 = 0.1;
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
    // Several nodes fall in one coarse pixel; each coarse pixel is searched once.
    let (cw, ch) = (new[top].width, new[top].height);
    let coarse_index = |x: usize, y: usize| ((y >> top).min(ch - 1)) * cw + (x >> top).min(cw - 1);
    let mut wanted = vec![false; cw * ch];
    for &(i, j) in &nodes {
        wanted[coarse_index(xs[i], ys[j])] = true;
    }
    let by_pixel: Vec<Option<(isize, isize)>> = (0..cw * ch)
        .into_par_iter()
        .map(|c| {
            wanted[c]
                .then(|| {
                    coarse_search(&new[top], &reference[top], c % cw, c / cw, coarse_radius, p)
                })
                .flatten()
                .map(|(dx, dy)| (dx << top, dy << top))
        })
        .collect();
    let coarse: Vec<Option<(isize, isize)>> = nodes
        .iter()
        .map(|&(i, j)| by_pixel[coarse_index(xs[i], ys[j])])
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

/// The best displacement (pixels of its level) of coarse pixel `(cx, cy)`,
/// `None` where there is no structure or the runner-up peak is nearly as good.
fn coarse_search(
    new: &Plane,
    reference: &Plane,
    cx: usize,
    cy: usize,
    radius: isize,
    p: &MatchParams,
) -> Option<(isize, isize)> {
    let (cx, cy) = (cx as isize, cy as isize);
    let template = Template::new(new, cx, cy, p.patch_radius)?;
    let mut scored = Vec::with_capacity(((2 * radius + 1) * (2 * radius + 1)) as usize);
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            if let Some(s) = template.score(reference, cx + dx, cy + dy) {
                let reach = (dx * dx + dy * dy) as f32 / (radius * radius) as f32;
                scored.push((s - PRIOR_PULL * reach, dx, dy));
            }
        }
    }
    let &(best, bx, by) = scored.iter().max_by(|a, b| a.0.total_cmp(&b.0))?;
    let runner_up = scored
        .iter()
        .filter(|s| (s.1 - bx).abs() > 1 || (s.2 - by).abs() > 1)
        .map(|s| s.0)
        .fold(f32::NEG_INFINITY, f32::max);
    (best - runner_up >= p.uniqueness_margin).then_some((bx, by))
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
