//! The ray caster: one primary ray through each pixel centre, rows shared out
//! over the rayon pool (each row is independent and written to its own buffer,
//! so the result does not depend on which thread took which row). Per pixel it
//! yields the developed colour and the ground truth from the same hit: z-depth,
//! defect instance, whether the surface there changed since the first epoch,
//! and which surface cell it saw (for sampling the ground-truth points).

use std::collections::BTreeSet;

use rayon::prelude::*;

use super::camera::{Camera, Intrinsics};
use super::defects::{EpochDefects, Plans};
use super::geom::{HitKind, Material, World};
use super::light::Lighting;
use super::rng::{hash, tag};
use super::texture::{CRACK_ALBEDO, albedo, broken_concrete, rusty_steel};

/// A surface cell `(part, face, cu, cv)`: the `CELL`-sized square of the face's
/// `(u, v)` that a pixel saw.
pub type CellKey = (u16, u8, i32, i32);
pub const CELL: f64 = 0.5;

/// Everything a frame needs from its epoch.
#[derive(Clone, Copy, Debug)]
pub struct RenderCtx<'a> {
    pub world: &'a World,
    pub plans: &'a Plans,
    pub now: &'a EpochDefects,
    pub first: &'a EpochDefects,
    pub light: &'a Lighting,
    pub intr: Intrinsics,
    pub seed: u64,
    /// Only cells inside this box are reported as seen (see `points`).
    pub roi: [super::math::V3; 2],
}

/// One rendered frame, rows first.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub rgb: Vec<u8>,
    /// z-depth along the camera's +Z in metres; 0 where the ray leaves the scene.
    pub depth: Vec<f32>,
    pub instance: Vec<u16>,
    /// 255 where the surface differs from the first epoch.
    pub change: Vec<u8>,
    pub cells: BTreeSet<CellKey>,
}

/// The instance id and total coverage of the cracks on `(part, face)` at `(u, v)`;
/// the id is the most-covering crack's, 0 when none touches the footprint.
fn cracks_at(d: &EpochDefects, part: usize, face: u8, u: f64, v: f64, f: f64) -> (u16, f64) {
    let (mut id, mut best, mut clear) = (0, 0.0, 1.0);
    for c in d.cracks.iter().filter(|c| c.part == part && c.face == face) {
        let cov = c.coverage(u, v, f);
        if cov > best {
            (id, best) = (c.id, cov);
        }
        clear *= 1.0 - cov;
    }
    (id, 1.0 - clear)
}

/// The seed of the texture of face `face` of part `part`.
pub fn face_key(seed: u64, part: usize, face: u8) -> u64 {
    hash(&[seed, tag::TEXTURE, part as u64, u64::from(face)])
}

struct Px {
    rgb: [u8; 3],
    depth: f32,
    instance: u16,
    changed: bool,
    cell: Option<CellKey>,
}

fn pixel(ctx: &RenderCtx<'_>, cam: &Camera, fwd: super::math::V3, key: [u64; 5]) -> Px {
    let (i, j) = (key[3] as f64, key[4] as f64);
    let d = cam.ray(&ctx.intr, i + 0.5, j + 0.5);
    let Some(hit) = ctx.world.trace(cam.centre, d, &ctx.now.cavities) else {
        let rgb = ctx.light.develop(ctx.light.background(), &key);
        return Px {
            rgb,
            depth: 0.0,
            instance: 0,
            changed: false,
            cell: None,
        };
    };
    let z = hit.t * d.dot(fwd);
    // Pixel footprint on the surface: its size at this depth, stretched by the
    // obliquity (geometric mean of the two footprint axes).
    let f = z / ctx.intr.fx / hit.normal.dot(d).abs().max(0.05).sqrt();
    let part = &ctx.world.parts[hit.part];
    let fk = face_key(ctx.seed, hit.part, hit.face);
    let spall_changed = |ci: usize| {
        let s = &ctx.now.spalls[ci];
        ctx.first
            .spalls
            .iter()
            .find(|f| f.plan == s.plan)
            .is_none_or(|f| f.radius != s.radius || f.depth != s.depth)
    };
    let (a, instance, changed, shiny) = match hit.kind {
        HitKind::Surface => {
            let base = albedo(part.material, fk, hit.u, hit.v, f);
            let (id, cov) = cracks_at(ctx.now, hit.part, hit.face, hit.u, hit.v, f);
            let (id0, cov0) = cracks_at(ctx.first, hit.part, hit.face, hit.u, hit.v, f);
            let a = std::array::from_fn(|c| base[c] * (1.0 - cov) + CRACK_ALBEDO[c] * cov);
            (
                a,
                id,
                id != id0 || cov - cov0 > 1e-9,
                part.material == Material::Steel,
            )
        }
        HitKind::Cavity(ci) => {
            let id = ctx.plans.spalls[ctx.now.spalls[ci].plan].spec.id;
            (
                broken_concrete(fk, hit.u, hit.v, f),
                id,
                spall_changed(ci),
                false,
            )
        }
        HitKind::Rebar(ci) => {
            let id = ctx.plans.spalls[ctx.now.spalls[ci].plan].spec.rebar_id;
            (
                rusty_steel(fk, hit.u, hit.v, f),
                id,
                spall_changed(ci),
                true,
            )
        }
    };
    let radiance = ctx
        .light
        .shade(ctx.world, &hit, &ctx.now.cavities, a, d, shiny);
    let cell = ((hit.u / CELL).floor() as i32, (hit.v / CELL).floor() as i32);
    let in_roi = (0..3)
        .all(|k| (ctx.roi[0].get(k) - CELL..=ctx.roi[1].get(k) + CELL).contains(&hit.point.get(k)));
    Px {
        rgb: ctx.light.develop(radiance, &key),
        depth: z as f32,
        instance,
        changed,
        cell: in_roi.then_some((hit.part as u16, hit.face, cell.0, cell.1)),
    }
}

/// Renders frame `frame` of the epoch at `month` from camera `cam`.
pub fn render(ctx: &RenderCtx<'_>, cam: &Camera, frame: usize) -> Frame {
    let (w, h) = (ctx.intr.w as usize, ctx.intr.h as usize);
    let fwd = cam.forward();
    let rows: Vec<Vec<Px>> = (0..h)
        .into_par_iter()
        .map(|j| {
            (0..w)
                .map(|i| {
                    pixel(
                        ctx,
                        cam,
                        fwd,
                        [
                            ctx.seed,
                            u64::from(ctx.now.month),
                            frame as u64,
                            i as u64,
                            j as u64,
                        ],
                    )
                })
                .collect()
        })
        .collect();
    let mut out = Frame {
        rgb: Vec::with_capacity(w * h * 3),
        depth: Vec::with_capacity(w * h),
        instance: Vec::with_capacity(w * h),
        change: Vec::with_capacity(w * h),
        cells: BTreeSet::new(),
    };
    for px in rows.into_iter().flatten() {
        out.rgb.extend_from_slice(&px.rgb);
        out.depth.push(px.depth);
        out.instance.push(px.instance);
        out.change.push(if px.changed { 255 } else { 0 });
        out.cells.extend(px.cell);
    }
    out
}
