//! Growing the region over coarse parent triangles: a triangle the change touches
//! must be rewritten, so its tile joins the region, and so do the tiles it spans,
//! or removing it would open a hole where the patch (confined to the region's
//! tiles) cannot reach. Groups that grow into each other are merged.

use twinvault_schema::Mesh;

use super::region::{MAX_REGION_TILES, Region, tile_of, tile_range};
use crate::{ComputeError, Result};

/// The groups grown over `parent` and merged where they come within a tile of
/// each other, and their union. `tolerance`: how far a vertex may stick out of the
/// region without its triangle counting as reaching out.
pub(crate) fn grow_regions(
    mut groups: Vec<Region>,
    parent: &Mesh,
    tolerance: f64,
) -> Result<(Vec<Region>, Region)> {
    for group in &mut groups {
        grow_over(group, parent, tolerance)?;
    }
    while let Some((a, b)) = first_near_pair(&groups) {
        let absorbed = groups.remove(b);
        groups[a].tiles.extend(absorbed.tiles);
        groups[a].changed.extend(absorbed.changed);
        grow_over(&mut groups[a], parent, tolerance)?;
    }
    let mut union = Region {
        tile_size: groups.first().map_or(1.0, |g| g.tile_size),
        tiles: Default::default(),
        changed: Vec::new(),
    };
    for group in &groups {
        union.tiles.extend(group.tiles.iter().copied());
        union.changed.extend_from_slice(&group.changed);
    }
    Ok((groups, union))
}

/// Adds tiles until every parent triangle the changed boxes touch has its tile in
/// the region and lies within it (give or take `tolerance`).
fn grow_over(region: &mut Region, parent: &Mesh, tolerance: f64) -> Result<()> {
    loop {
        let mut grown = false;
        for tri in &parent.triangles {
            let corners = tri.map(|v| parent.positions[v as usize]);
            let wide = corners.map(|c| c.map(f64::from));
            if !region.touches_changed(&wide) {
                continue;
            }
            grown |= region.tiles.insert(tile_of(corners, region.tile_size));
            if wide.iter().any(|&c| !region.meets(c, tolerance, true)) {
                // Grown by the tolerance: a triangle lying on a tile face gets the
                // tiles on both sides, as its patch may fall on either.
                let lo = std::array::from_fn(|k| {
                    wide.iter().map(|c| c[k]).fold(f64::INFINITY, f64::min) - tolerance
                });
                let hi = std::array::from_fn(|k| {
                    wide.iter().map(|c| c[k]).fold(f64::NEG_INFINITY, f64::max) + tolerance
                });
                let [from, to] = tile_range([lo, hi], region.tile_size);
                let count: i64 = (0..3)
                    .map(|k| i64::from(to[k]) - i64::from(from[k]) + 1)
                    .product();
                if region.tiles.len() as i64 + count > MAX_REGION_TILES as i64 {
                    return Err(ComputeError::invalid(
                        "parent",
                        format!(
                            "a triangle the change touches spans more than {MAX_REGION_TILES} tiles"
                        ),
                    ));
                }
                for x in from[0]..=to[0] {
                    for y in from[1]..=to[1] {
                        for z in from[2]..=to[2] {
                            grown |= region.tiles.insert([x, y, z]);
                        }
                    }
                }
            }
        }
        if !grown {
            return Ok(());
        }
    }
}

/// The first two groups (by index) with tiles within one tile of each other.
fn first_near_pair(groups: &[Region]) -> Option<(usize, usize)> {
    for a in 0..groups.len() {
        for b in a + 1..groups.len() {
            let near = groups[a].tiles.iter().any(|t| {
                (0..27i32).any(|c| {
                    let d = [c % 3, (c / 3) % 3, c / 9].map(|o| o - 1);
                    groups[b]
                        .tiles
                        .contains(&std::array::from_fn(|k| t[k].saturating_add(d[k])))
                })
            });
            if near {
                return Some((a, b));
            }
        }
    }
    None
}
