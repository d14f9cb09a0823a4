//! Harder seams: far-apart changes on separate grids, a tilted plane whose tile
//! faces cut the parent's triangles, and holes being reported.

use twinvault_schema::Mesh;

use super::region::Region;
use super::seam::uncovered_area;
use super::tests_fuse::{
    DENT_CENTRE, DENT_DEPTH, DENT_RADIUS, dent_box, dented_plane, differing_outside, distance_to,
    height_at,
};
use super::triangles::TriangleIndex;
use super::*;
use crate::metrics::KdTree;

#[test]
fn far_apart_changes_are_solved_apart() {
    let parent = Mesh::plane(8, 8.0, 0.0);
    // A second, shallower dent in tile (3, 3), far from the first.
    let mut updated = dented_plane();
    for p in &mut updated.positions {
        let r = (f64::from(p[0]) - 7.0).hypot(f64::from(p[1]) - 7.0);
        if r < DENT_RADIUS {
            p[2] = (-0.025 * (1.0 + (std::f64::consts::PI * r / DENT_RADIUS).cos())) as f32;
        }
    }
    let far = [[6.65, 6.65, -0.1], [7.35, 7.35, 0.05]];
    let fused = fuse(
        &parent,
        &updated,
        &[dent_box(), far],
        &FusionConfig::default(),
    )
    .unwrap();
    eprintln!(
        "two dents: grids {:?}, seam gap max {:.4} m, normal jump {:.2}°, uncovered {:.4} m²",
        fused.solves.iter().map(|s| s.dims).collect::<Vec<_>>(),
        fused.seam_gap_max_m,
        fused.seam_normal_jump_deg,
        fused.uncovered_m2
    );
    assert_eq!(
        fused.solves.len(),
        2,
        "one grid each, not one spanning both"
    );
    assert!(differing_outside(&parent, &fused.mesh, &fused.region_tiles).is_empty());
    let second = height_at(&fused.mesh, 7.0, 7.0).unwrap();
    assert!((second + 0.05).abs() < 0.02, "second dent depth {second}");
    assert!(fused.seam_gap_max_m < 0.01);
    assert!(
        fused.uncovered_m2 < 1e-3,
        "{} m² left uncovered",
        fused.uncovered_m2
    );
}

/// The dent test on a plane tilted by 15° and shifted, so that tile faces cut
/// through the parent's 1 m triangles and the surface crosses tiles in z.
#[test]
fn tilted_dent_keeps_outside_tiles_and_closes_its_seam() {
    let (sin, cos) = 15f64.to_radians().sin_cos();
    let tilt = |p: [f64; 3]| {
        [
            p[0] * cos - p[2] * sin + 0.3,
            p[1] + 0.25,
            p[0] * sin + p[2] * cos + 0.7,
        ]
    };
    let tilted = |mesh: Mesh| Mesh {
        positions: mesh
            .positions
            .iter()
            .map(|p| tilt(p.map(f64::from)).map(|c| c as f32))
            .collect(),
        normals: mesh
            .normals
            .iter()
            .map(|n| {
                let n = n.map(f64::from);
                [n[0] * cos - n[2] * sin, n[1], n[0] * sin + n[2] * cos].map(|c| c as f32)
            })
            .collect(),
        triangles: mesh.triangles,
    };
    let parent = tilted(Mesh::plane(8, 8.0, 0.0));
    let updated = tilted(dented_plane());
    let [lo, hi] = dent_box();
    let corners: Vec<[f64; 3]> = (0..8)
        .map(|c| tilt([0, 1, 2].map(|k| if c >> k & 1 == 1 { hi[k] } else { lo[k] })))
        .collect();
    let changed = [[
        std::array::from_fn(|k| corners.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min)),
        std::array::from_fn(|k| {
            corners
                .iter()
                .map(|c| c[k])
                .fold(f64::NEG_INFINITY, f64::max)
        }),
    ]];
    let fused = fuse(&parent, &updated, &changed, &FusionConfig::default()).unwrap();
    let bottom = tilt([DENT_CENTRE[0], DENT_CENTRE[1], -DENT_DEPTH]);
    let old_top = tilt([DENT_CENTRE[0], DENT_CENTRE[1], 0.0]);
    let (to_bottom, to_old) = (
        distance_to(&fused.mesh, bottom),
        distance_to(&fused.mesh, old_top),
    );
    eprintln!(
        "tilted dent: region {:?}, dent bottom {to_bottom:.4} m off, old surface {to_old:.4} m away; \
         seam {} vertices, gap max {:.4} m mean {:.4} m, normal jump {:.2}°, snap max {:.4} m, \
         uncovered {:.4} m²",
        fused.region_tiles,
        fused.seam_vertices,
        fused.seam_gap_max_m,
        fused.seam_gap_mean_m,
        fused.seam_normal_jump_deg,
        fused.seam_snap_max_m,
        fused.uncovered_m2,
    );
    assert!(differing_outside(&parent, &fused.mesh, &fused.region_tiles).is_empty());
    assert!(
        to_bottom < 0.02,
        "dent bottom {to_bottom} m from the surface"
    );
    assert!(to_old > 0.08, "the old surface is still there ({to_old} m)");
    assert!(
        fused.seam_vertices > 20,
        "{} seam vertices",
        fused.seam_vertices
    );
    assert!(
        fused.seam_gap_max_m < 0.01,
        "seam gap {}",
        fused.seam_gap_max_m
    );
    assert!(
        fused.seam_normal_jump_deg < 5.0,
        "normal jump {}",
        fused.seam_normal_jump_deg
    );
    assert!(
        fused.uncovered_m2 < 1e-3,
        "{} m² left uncovered",
        fused.uncovered_m2
    );
}

#[test]
fn holes_are_reported() {
    // Removed surface: a 2 × 2 m square; the patch covers only its half x < 1.
    let removed = Mesh::plane(20, 2.0, 0.0);
    let region = Region::new(&[[[0.0; 3], [2.0, 2.0, 0.0]]], 0.0, 2.0).unwrap();
    let samples = mesh_samples(&removed, 0.025, [[-1.0; 3], [3.0; 3]], |_| true);
    let half: Vec<[f64; 3]> = samples
        .iter()
        .map(|s| s.position.map(f64::from))
        .filter(|p| p[0] < 1.0)
        .collect();
    let nothing_kept = TriangleIndex::near(&Mesh::default(), &region, 0.2);
    let uncovered = uncovered_area(&samples, &KdTree::new(&half), &nothing_kept, 0.075, 0.025);
    eprintln!("half-covered square: {uncovered:.3} m² uncovered of 4");
    // Samples within the 7.5 cm reach of the covered half count as covered.
    assert!(
        (uncovered - (2.0 - 2.0 * 0.075)).abs() < 0.05,
        "{uncovered} m² uncovered"
    );
    let whole: Vec<[f64; 3]> = samples.iter().map(|s| s.position.map(f64::from)).collect();
    let none = uncovered_area(&samples, &KdTree::new(&whole), &nothing_kept, 0.075, 0.025);
    assert_eq!(none, 0.0);
}

/// A parent of 4 m triangles: the ones the dent touches have their centroids in
/// other tiles than the dent's, so the region must grow over them.
#[test]
fn coarse_parent_triangles_are_rewritten_whole() {
    let parent = Mesh::plane(2, 8.0, 0.0);
    let fused = fuse(
        &parent,
        &dented_plane(),
        &[dent_box()],
        &FusionConfig::default(),
    )
    .unwrap();
    let bottom = height_at(&fused.mesh, DENT_CENTRE[0], DENT_CENTRE[1]).unwrap();
    eprintln!(
        "coarse parent: {} region tiles, changed {:?}, dent bottom {bottom:.4} m, \
         seam {} vertices snapped ≤ {:.4} m, normal jump {:.2}°, uncovered {:.4} m²",
        fused.region_tiles.len(),
        fused.changed_tiles,
        fused.seam_vertices,
        fused.seam_snap_max_m,
        fused.seam_normal_jump_deg,
        fused.uncovered_m2
    );
    let grown = (0..2).all(|x| (0..2).all(|y| fused.region_tiles.contains(&[x, y, 0])));
    assert!(grown, "the region must cover the touched triangles' tiles");
    // Only tiles the touched triangles span (give or take the tolerance) change.
    // No patch beyond the parent's open edges at x = 0 and y = 0.
    let spanned = |t: &[i32; 3]| (0..3).contains(&t[0]) && (0..3).contains(&t[1]);
    assert!(
        fused.changed_tiles.iter().all(spanned),
        "{:?}",
        fused.changed_tiles
    );
    assert!((bottom + DENT_DEPTH).abs() < 0.02, "dent bottom {bottom}");
    assert!(differing_outside(&parent, &fused.mesh, &fused.region_tiles).is_empty());
    assert!(
        fused.uncovered_m2 < 1e-3,
        "{} m² uncovered",
        fused.uncovered_m2
    );
    // The largest jump sits where the seam meets the parent's open edge, where the
    // Poisson surface curls by a millimetre or two.
    assert!(fused.seam_gap_max_m < 0.01 && fused.seam_normal_jump_deg < 10.0);
}

/// An update whose surface sits 2 cm off the parent's (a re-fitted field's bias)
/// must still meet the parent at the region's border, blending in between.
#[test]
fn an_offset_update_is_blended_into_the_parent() {
    let parent = Mesh::plane(8, 8.0, 0.0);
    let mut updated = dented_plane();
    updated.positions.iter_mut().for_each(|p| p[2] += 0.02);
    let fused = fuse(&parent, &updated, &[dent_box()], &FusionConfig::default()).unwrap();
    let bottom = height_at(&fused.mesh, DENT_CENTRE[0], DENT_CENTRE[1]).unwrap();
    eprintln!(
        "offset update: dent bottom {bottom:.4} m (update says {:.2}), seam snap {:.4} m, \
         normal jump {:.2}°",
        0.02 - DENT_DEPTH,
        fused.seam_snap_max_m,
        fused.seam_normal_jump_deg
    );
    assert!(
        (bottom - (0.02 - DENT_DEPTH)).abs() < 0.02,
        "dent bottom {bottom}"
    );
    assert!(
        fused.seam_snap_max_m < 0.01,
        "border {} m off the parent",
        fused.seam_snap_max_m
    );
    assert!(fused.seam_normal_jump_deg < 5.0);
    assert!(differing_outside(&parent, &fused.mesh, &fused.region_tiles).is_empty());
}
