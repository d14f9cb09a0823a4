//! Ground-truth surface points of one epoch's true geometry. Faces are sampled
//! on a regular lattice of the configured spacing in their `(u, v)` coordinates,
//! but only in the 0.5 m cells that some frame of the epoch saw (and their
//! neighbours) and inside the scene's region of interest: the part of the asset
//! the campaign observed, as a survey scan from the same stations would cover,
//! without a million points of unseen deck top or distant ground (which is
//! sampled at twice the spacing). Spall cavities and the exposed bars in them are always sampled, at
//! 5 mm or finer, so their 30–80 mm of depth is in the cloud.

use std::collections::BTreeSet;

use rayon::prelude::*;
use twinvault_schema::PointCloud;

use super::defects::EpochDefects;
use super::geom::{Cavity, Material, Shape, World, box_face, tangent_axes};
use super::math::V3;
use super::render::{CELL, CellKey};

type Sample = ([f64; 3], [f32; 3]);

/// Lattice coordinates `(i + 0.5)·s` that fall in `[lo, hi)`.
fn lattice(lo: f64, hi: f64, s: f64) -> impl Iterator<Item = f64> {
    let first = (lo / s - 0.5).ceil() as i64;
    (first..)
        .map(move |i| (i as f64 + 0.5) * s)
        .take_while(move |&x| x < hi)
        .filter(move |&x| x >= lo)
}

fn sample(p: V3, n: V3) -> Sample {
    (p.to_array(), [n.x as f32, n.y as f32, n.z as f32])
}

fn in_cavity(cavities: &[Cavity], part: usize, face: u8, p: V3) -> bool {
    cavities
        .iter()
        .any(|c| c.part == part && c.face == face && (p - c.centre).len() < c.radius)
}

fn inside(roi: &[V3; 2], p: V3, margin: f64) -> bool {
    (0..3).all(|k| p.get(k) >= roi[0].get(k) - margin && p.get(k) <= roi[1].get(k) + margin)
}

fn cell_points(
    world: &World,
    cavities: &[Cavity],
    roi: &[V3; 2],
    key: CellKey,
    spacing: f64,
) -> Vec<Sample> {
    let (part_i, face, cu, cv) = key;
    let part = &world.parts[usize::from(part_i)];
    // The ground is context, not asset: half the density.
    let s = if part.material == Material::Ground {
        2.0 * spacing
    } else {
        spacing
    };
    if let Shape::Cuboid { .. } = part.shape {
        let centre = part.face_point(
            face,
            (f64::from(cu) + 0.5) * CELL,
            (f64::from(cv) + 0.5) * CELL,
        );
        if !inside(roi, centre, CELL) {
            return Vec::new();
        }
    }
    let rect = part.face_rect(face);
    let (u0, u1) = (
        (f64::from(cu) * CELL).max(rect[0][0]),
        (f64::from(cu + 1) * CELL).min(rect[0][1]),
    );
    let (v0, v1) = (
        (f64::from(cv) * CELL).max(rect[1][0]),
        (f64::from(cv + 1) * CELL).min(rect[1][1]),
    );
    let mut out = Vec::new();
    for u in lattice(u0, u1, s) {
        for v in lattice(v0, v1, s) {
            match &part.shape {
                Shape::Cuboid { .. } => {
                    let p = part.face_point(face, u, v);
                    if inside(roi, p, 0.0) && !in_cavity(cavities, usize::from(part_i), face, p) {
                        out.push(sample(p, part.face_normal(face)));
                    }
                }
                Shape::Cylinder(c) => {
                    let (i, j) = tangent_axes(c.axis);
                    if face == 0 {
                        let a = u / c.r;
                        let n = V3::default().with(i, a.cos()).with(j, a.sin());
                        let p = n * c.r
                            + V3::default()
                                .with(i, c.c[0])
                                .with(j, c.c[1])
                                .with(c.axis, v);
                        out.push(sample(p, n));
                    } else if (u - c.c[0]).powi(2) + (v - c.c[1]).powi(2) <= c.r * c.r {
                        let (plane, sign) = if face == 1 { (c.lo, -1.0) } else { (c.hi, 1.0) };
                        let p = V3::default().with(i, u).with(j, v).with(c.axis, plane);
                        out.push(sample(p, V3::unit(c.axis) * sign));
                    }
                }
            }
        }
    }
    out
}

/// The cavity wall (the cap under the original surface, minus where bars
/// are) and the exposed part of every bar.
fn cavity_points(cav: &Cavity, s: f64) -> Vec<Sample> {
    let (k, _) = box_face(cav.face);
    let (i, j) = tangent_axes(k);
    let (ti, tj) = (V3::unit(i), V3::unit(j));
    let (r, a) = (cav.sphere_r, cav.radius);
    // The cap's depth at its centre.
    let h = r - (cav.sphere_c - cav.centre).len();
    let in_bar = |q: V3| {
        cav.bars.iter().any(|b| {
            let (bi, bj) = tangent_axes(b.axis);
            (q.get(bi) - b.c[0]).powi(2) + (q.get(bj) - b.c[1]).powi(2) < b.r * b.r
        })
    };
    let mut out = Vec::new();
    for du in lattice(-a, a, s) {
        for dv in lattice(-a, a, s) {
            let rho2 = du * du + dv * dv;
            if rho2 >= a * a {
                continue;
            }
            let depth = (r * r - rho2).sqrt() - (r - h);
            let q = cav.centre + ti * du + tj * dv - cav.normal * depth;
            if !in_bar(q) {
                out.push(sample(q, (cav.sphere_c - q).norm()));
            }
        }
    }
    for b in &cav.bars {
        let (bi, bj) = tangent_axes(b.axis);
        let around = ((std::f64::consts::TAU * b.r / s).ceil() as usize).max(8);
        let centre = cav.centre.get(b.axis);
        for x in lattice(centre - a, centre + a, s) {
            for m in 0..around {
                let ang = std::f64::consts::TAU * (m as f64 + 0.5) / around as f64;
                let n = V3::default().with(bi, ang.cos()).with(bj, ang.sin());
                let q = n * b.r
                    + V3::default()
                        .with(bi, b.c[0])
                        .with(bj, b.c[1])
                        .with(b.axis, x);
                let below = (q - cav.centre).dot(cav.normal) < 0.0;
                if below && (q - cav.sphere_c).len() < r {
                    out.push(sample(q, n));
                }
            }
        }
    }
    out
}

/// The points of every seen cell (3×3 neighbourhood) plus every cavity.
pub fn surface_points(
    world: &World,
    defects: &EpochDefects,
    roi: &[V3; 2],
    seen: &BTreeSet<CellKey>,
    spacing: f64,
) -> PointCloud {
    let mut cells = BTreeSet::new();
    for &(p, f, cu, cv) in seen {
        for du in -1..=1 {
            for dv in -1..=1 {
                cells.insert((p, f, cu + du, cv + dv));
            }
        }
    }
    let cells: Vec<CellKey> = cells.into_iter().collect();
    let mut chunks: Vec<Vec<Sample>> = cells
        .par_iter()
        .map(|&key| cell_points(world, &defects.cavities, roi, key, spacing))
        .collect();
    let fine = spacing.min(0.005);
    chunks.extend(defects.cavities.iter().map(|c| cavity_points(c, fine)));
    let n = chunks.iter().map(Vec::len).sum();
    let mut cloud = PointCloud {
        positions: Vec::with_capacity(n),
        normals: Vec::with_capacity(n),
        colors: Vec::new(),
    };
    for (p, nrm) in chunks.into_iter().flatten() {
        cloud.positions.push(p);
        cloud.normals.push(nrm);
    }
    cloud
}
