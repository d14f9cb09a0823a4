//! The two scenes, in metres, +Z up. A slab-on-girder bridge (one pier, 20 m of
//! deck over it) seen from below and beside, and a rectangular utility tunnel
//! with a cable tray, seen from a robot driving along it. Each scene fixes its
//! parts, where its defects sit and when they appear, its route, and its lamps.

use super::camera::{Shot, ShotKind, Site};
use super::cracks::CrackSpec;
use super::defects::{Appear, Plans};
use super::geom::{Cyl, Material, World, cuboid, cylinder};
use super::math::{V3, v3};
use super::spalls::SpallSpec;

/// Everything fixed about a scene before the seed draws its defects.
#[derive(Clone, Debug)]
pub struct SceneDef {
    pub world: World,
    pub cracks: Vec<CrackSpec>,
    pub spalls: Vec<SpallSpec>,
    pub route: Vec<Shot>,
    pub lamps: Vec<V3>,
    pub hfov_deg: f64,
    /// The box (min, max corners) that ground-truth points are sampled in: the
    /// asset and a margin of ground, not the whole visible plain.
    pub roi: [V3; 2],
}

/// Evenly spaced route parameters in [0, 1] (the middle for a single view).
fn stations(views: usize) -> impl Iterator<Item = (usize, f64)> {
    (0..views).map(move |i| {
        (
            i,
            if views == 1 {
                0.5
            } else {
                i as f64 / (views - 1) as f64
            },
        )
    })
}

/// Alternating ±1, so consecutive route views differ in height (a baseline that
/// is not all along one line).
fn alt(i: usize) -> f64 {
    if i.is_multiple_of(2) { 1.0 } else { -1.0 }
}

pub fn bridge(views: usize) -> SceneDef {
    let c = Material::Concrete;
    let mut w = World::default();
    // The ground reaches the horizon so that no view looks under it into the sky.
    w.parts.push(cuboid(
        "ground",
        [-80.0, -80.0, -0.3],
        [80.0, 80.0, 0.0],
        Material::Ground,
    ));
    w.parts
        .push(cuboid("deck", [-10.0, -5.0, 6.0], [10.0, 5.0, 6.25], c));
    for (i, y) in [-3.6, -1.2, 1.2, 3.6].into_iter().enumerate() {
        w.parts.push(cuboid(
            &format!("girder_{}", i + 1),
            [-10.0, y - 0.2, 5.0],
            [10.0, y + 0.2, 6.0],
            c,
        ));
    }
    w.parts
        .push(cuboid("pier_cap", [-0.75, -4.4, 4.0], [0.75, 4.4, 5.0], c));
    for (i, y) in [-2.4, 2.4].into_iter().enumerate() {
        let col = Cyl {
            axis: 2,
            c: [0.0, y],
            r: 0.45,
            lo: 0.0,
            hi: 4.0,
        };
        w.parts.push(cylinder(&format!("column_{}", i + 1), col, c));
    }
    w.parts.push(cuboid(
        "abutment_west",
        [-10.6, -5.5, 0.0],
        [-10.0, 5.5, 6.0],
        c,
    ));
    w.parts.push(cuboid(
        "abutment_east",
        [10.0, -5.5, 0.0],
        [10.6, 5.5, 6.0],
        c,
    ));
    // Part indices: 1 deck, 2 the outer girder on the route's side, 6 the pier cap.
    // Face 2 is the −Y face (u = z, v = x); face 4 the −Z soffit (u = x, v = y).
    let cracks = vec![
        // Flexural crack rising from the outer girder's bottom edge.
        CrackSpec {
            id: 1,
            part: 2,
            face: 2,
            start: [5.02, -2.6],
            heading: 0.12,
            bounds: [[5.02, 5.97], [-9.9, 9.9]],
            appear: Appear::First,
        },
        // Transverse crack across the deck overhang's soffit.
        CrackSpec {
            id: 2,
            part: 1,
            face: 4,
            start: [2.2, -4.97],
            heading: 1.0,
            bounds: [[-9.9, 9.9], [-4.98, -3.85]],
            appear: Appear::First,
        },
        // Vertical crack on the pier cap's end face, from the second epoch.
        CrackSpec {
            id: 3,
            part: 6,
            face: 2,
            start: [4.03, 0.25],
            heading: 0.2,
            bounds: [[4.02, 4.98], [-0.73, 0.73]],
            appear: Appear::Second,
        },
    ];
    let spalls = vec![SpallSpec {
        id: 4,
        rebar_id: 5,
        part: 2,
        face: 2,
        centre: [5.45, 1.6],
        bars_along_u: false,
        appear: Appear::Middle,
    }];
    let route = stations(views)
        .map(|(i, s)| {
            let x = -6.0 + 12.0 * s;
            Shot {
                kind: ShotKind::Route,
                pos: v3(x, -7.5, 3.0 + 0.3 * alt(i)),
                target: v3(0.55 * x, -3.0, 4.9),
                up: v3(0.0, 0.0, 1.0),
            }
        })
        .collect();
    let roi = [v3(-11.5, -8.0, -1.0), v3(11.5, 8.0, 7.0)];
    SceneDef {
        world: w,
        cracks,
        spalls,
        route,
        lamps: Vec::new(),
        hfov_deg: 70.0,
        roi,
    }
}

pub fn tunnel(views: usize) -> SceneDef {
    let (c, st) = (Material::Concrete, Material::Steel);
    let mut w = World::default();
    w.parts
        .push(cuboid("floor", [-8.5, -1.8, -0.3], [8.5, 1.8, 0.0], c));
    w.parts
        .push(cuboid("ceiling", [-8.5, -1.8, 2.8], [8.5, 1.8, 3.1], c));
    w.parts
        .push(cuboid("wall_south", [-8.5, -1.8, 0.0], [8.5, -1.5, 2.8], c));
    w.parts
        .push(cuboid("wall_north", [-8.5, 1.5, 0.0], [8.5, 1.8, 2.8], c));
    w.parts.push(cuboid(
        "end_wall_east",
        [8.0, -1.5, 0.0],
        [8.3, 1.5, 2.8],
        c,
    ));
    w.parts.push(cuboid(
        "end_wall_west",
        [-8.3, -1.5, 0.0],
        [-8.0, 1.5, 2.8],
        c,
    ));
    for (name, z) in [("cable_tray_upper", 2.0), ("cable_tray_lower", 1.4)] {
        w.parts
            .push(cuboid(name, [-8.0, -1.5, z], [8.0, -1.05, z + 0.02], st));
        w.parts.push(cuboid(
            name,
            [-8.0, -1.07, z + 0.02],
            [8.0, -1.05, z + 0.08],
            st,
        ));
        for k in 0..3 {
            let y = -1.42 + 0.12 * f64::from(k);
            let cable = Cyl {
                axis: 0,
                c: [y, z + 0.045],
                r: 0.025,
                lo: -8.0,
                hi: 8.0,
            };
            w.parts.push(cylinder("cable", cable, Material::Cable));
        }
    }
    for k in 0..7 {
        let rod = Cyl {
            axis: 2,
            c: [-7.5 + 2.5 * f64::from(k), -1.1],
            r: 0.012,
            lo: 1.4,
            hi: 2.8,
        };
        w.parts.push(cylinder("cable_tray_hanger", rod, st));
    }
    // Part 3 is the north (+Y) wall: face 2 faces into the tunnel (u = z, v = x).
    // Part 1 is the ceiling: face 4 is its soffit (u = x, v = y).
    let cracks = vec![
        CrackSpec {
            id: 1,
            part: 3,
            face: 2,
            start: [0.25, 1.8],
            heading: 0.6,
            bounds: [[0.05, 2.75], [-7.9, 7.9]],
            appear: Appear::First,
        },
        CrackSpec {
            id: 2,
            part: 1,
            face: 4,
            start: [0.6, 1.48],
            heading: -1.35,
            bounds: [[-7.9, 7.9], [-1.45, 1.49]],
            appear: Appear::First,
        },
        CrackSpec {
            id: 3,
            part: 3,
            face: 2,
            start: [0.9, -1.2],
            heading: 1.3,
            bounds: [[0.05, 2.75], [-7.9, 7.9]],
            appear: Appear::Second,
        },
    ];
    let spalls = vec![SpallSpec {
        id: 4,
        rebar_id: 5,
        part: 3,
        face: 2,
        centre: [1.15, 0.9],
        bars_along_u: false,
        appear: Appear::Middle,
    }];
    let route = stations(views)
        .map(|(i, s)| {
            let x = -5.0 + 5.5 * s;
            Shot {
                kind: ShotKind::Route,
                pos: v3(x, -0.55, 1.45 + 0.08 * alt(i)),
                target: v3(x + 3.2, 1.5, 1.35),
                up: v3(0.0, 0.0, 1.0),
            }
        })
        .collect();
    let lamps = (0..6)
        .map(|k| v3(-7.5 + 3.0 * f64::from(k), 0.0, 2.7))
        .collect();
    let roi = [v3(-9.0, -2.0, -1.0), v3(9.0, 2.0, 4.0)];
    SceneDef {
        world: w,
        cracks,
        spalls,
        route,
        lamps,
        hfov_deg: 80.0,
        roi,
    }
}

/// Close-up targets, most important first: each spall (with its rebar), then
/// each crack by id, aimed at the crack's middle as it is at `last_month`.
pub fn sites(def: &SceneDef, plans: &Plans, last_month: u32) -> Vec<Site> {
    let parts = &def.world.parts;
    let tangent = |n: V3| {
        if n.x.abs() > 0.5 {
            v3(0.0, 1.0, 0.0)
        } else {
            v3(1.0, 0.0, 0.0)
        }
    };
    let state = plans.at(parts, last_month);
    let mut out: Vec<Site> = plans
        .spalls
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let part = &parts[p.spec.part];
            let n = part.face_normal(p.spec.face);
            let point = part.face_point(p.spec.face, p.spec.centre[0], p.spec.centre[1]);
            Site {
                id: p.spec.id,
                point,
                normal: n,
                tangent: tangent(n),
                distance: 1.2,
                // A spall not yet present at the last epoch is framed as a small one.
                radius: (state.spalls.iter())
                    .find(|st| st.plan == i)
                    .map_or(0.05, |st| st.radius),
            }
        })
        .collect();
    for p in &plans.cracks {
        let part = &parts[p.spec.part];
        let n = part.face_normal(p.spec.face);
        // A crack not yet present at the last epoch is still aimed at its origin.
        let grown = state.cracks.iter().find(|c| c.id == p.spec.id);
        let mid = grown.map_or(p.path[0], |c| c.point_at(c.length / 2.0));
        let reach = |q: [f64; 2]| (q[0] - mid[0]).hypot(q[1] - mid[1]);
        let radius = grown.map_or(0.05, |c| {
            (c.segs.iter())
                .flat_map(|g| [reach(g.a), reach(g.b)])
                .fold(0.0, f64::max)
        });
        let point = part.face_point(p.spec.face, mid[0], mid[1]);
        out.push(Site {
            id: p.spec.id,
            point,
            normal: n,
            tangent: tangent(n),
            distance: 1.0,
            radius,
        });
    }
    out
}
