//! Dense grids as bricks: a grid is cut into `B³`-voxel bricks, each its own object,
//! listed in z, y, x order by a [`FieldTree`]. Identical bricks are one object, so a
//! version that changes k bricks of its parent writes k brick objects and one tree.

use twinvault_schema::record::{Brick, FieldConfig, FieldTree, GridGeometry, Vec3};
use twinvault_schema::{Grid, ObjectId, encode_record};

use crate::{Objects, Result, StoreError};

/// Brick edge in voxels of the fields jobs write: 8³ (1.2 m at the fine
/// 0.15 m voxel), where the design's example is 16³, because a local update
/// writes every brick its change touches, so the brick bounds how small a
/// version can be (`bench update`, full-size bridge, a 5 % window: the new
/// bricks hold 10.2 % of the field's bytes at 16³, 4.9 % at 8³).
pub const DEFAULT_BRICK_SIZE: usize = 8;

fn brick_counts(dims: [usize; 3], b: usize) -> [usize; 3] {
    dims.map(|d| d.div_ceil(b))
}

/// Cuts `grid` into bricks of edge `brick_size`, in z, y, x brick order.
pub fn cut_bricks(grid: &Grid, brick_size: usize) -> Vec<Brick> {
    let counts = brick_counts(grid.dims, brick_size);
    let mut bricks = Vec::with_capacity(counts.iter().product());
    for bz in 0..counts[2] {
        for by in 0..counts[1] {
            for bx in 0..counts[0] {
                let origin = [bx * brick_size, by * brick_size, bz * brick_size];
                let extent: [usize; 3] =
                    std::array::from_fn(|a| brick_size.min(grid.dims[a] - origin[a]));
                let mut values =
                    Vec::with_capacity(extent.iter().product::<usize>() * grid.channels * 4);
                for z in origin[2]..origin[2] + extent[2] {
                    for y in origin[1]..origin[1] + extent[1] {
                        let row = grid.offset(origin[0], y, z);
                        for v in &grid.data[row..row + extent[0] * grid.channels] {
                            values.extend_from_slice(&v.to_le_bytes());
                        }
                    }
                }
                bricks.push(Brick {
                    origin: origin.map(|o| o as u32).to_vec(),
                    extent: extent.map(|e| e as u32).to_vec(),
                    channels: grid.channels as u32,
                    values_f32_le: values,
                });
            }
        }
    }
    bricks
}

/// Writes `grid` as bricks plus a tree; returns the tree's id and the tree.
pub fn write_grid(
    objects: &Objects,
    grid: &Grid,
    brick_size: usize,
    config: FieldConfig,
) -> Result<(ObjectId, FieldTree)> {
    if brick_size == 0 || grid.data.len() != grid.voxel_count() * grid.channels {
        return Err(StoreError::invalid(
            "grid",
            format!(
                "{} values for dims {:?} x {} channels, brick size {brick_size}",
                grid.data.len(),
                grid.dims,
                grid.channels
            ),
        ));
    }
    let encoded: Vec<Vec<u8>> = cut_bricks(grid, brick_size)
        .iter()
        .map(encode_record)
        .collect();
    let ids = objects.put_many(encoded.iter().map(Vec::as_slice))?;
    let tree = FieldTree {
        geometry: Some(GridGeometry {
            origin: Some(Vec3 {
                x: grid.origin[0],
                y: grid.origin[1],
                z: grid.origin[2],
            }),
            voxel_size: grid.voxel_size,
            dims: grid.dims.map(|d| d as u32).to_vec(),
        }),
        brick_size: brick_size as u32,
        bricks: ids.iter().map(ObjectId::to_ref).collect(),
        config: Some(FieldConfig {
            channels: grid.channels as u32,
            ..config
        }),
    };
    let id = objects.put_record(&tree)?;
    Ok((id, tree))
}

/// The brick ids a tree lists, in order.
pub fn brick_ids(tree: &FieldTree) -> Result<Vec<ObjectId>> {
    tree.bricks
        .iter()
        .map(|r| ObjectId::from_slice(&r.hash).map_err(StoreError::from))
        .collect()
}

fn tree_dims(tree_id: &ObjectId, tree: &FieldTree) -> Result<([usize; 3], [f64; 3], f64)> {
    let bad = |reason: String| StoreError::Corrupt {
        id: *tree_id,
        location: "FieldTree".into(),
        reason,
    };
    let geometry = tree
        .geometry
        .as_ref()
        .ok_or_else(|| bad("geometry is unset".into()))?;
    let dims: [u32; 3] = geometry.dims.as_slice().try_into().map_err(|_| {
        bad(format!(
            "geometry.dims has {} entries, not 3",
            geometry.dims.len()
        ))
    })?;
    let dims = dims.map(|d| d as usize);
    let b = tree.brick_size as usize;
    let expected: usize = if b == 0 {
        0
    } else {
        brick_counts(dims, b).iter().product()
    };
    if b == 0 || tree.bricks.len() != expected {
        return Err(bad(format!(
            "{} bricks listed, {expected} expected for dims {dims:?} and brick_size {b}",
            tree.bricks.len()
        )));
    }
    let o = geometry.origin.unwrap_or_default();
    Ok((dims, [o.x, o.y, o.z], geometry.voxel_size))
}

/// Reassembles the grid of the tree `tree_id`.
pub fn read_grid(objects: &Objects, tree_id: &ObjectId) -> Result<Grid> {
    let tree: FieldTree = objects.get_record(tree_id)?;
    let (dims, origin, voxel_size) = tree_dims(tree_id, &tree)?;
    let channels = tree.config.as_ref().map_or(1, |c| c.channels as usize);
    let mut grid = Grid::zeros(dims, channels, origin, voxel_size);
    for id in brick_ids(&tree)? {
        let brick: Brick = objects.get_record(&id)?;
        paste_brick(&mut grid, &brick).map_err(|reason| StoreError::Corrupt {
            id,
            location: "Brick".into(),
            reason,
        })?;
    }
    Ok(grid)
}

fn paste_brick(grid: &mut Grid, brick: &Brick) -> Result<(), String> {
    let (Ok(origin), Ok(extent)) = (
        <[u32; 3]>::try_from(brick.origin.as_slice()),
        <[u32; 3]>::try_from(brick.extent.as_slice()),
    ) else {
        return Err("origin and extent must have 3 entries".into());
    };
    let (origin, extent) = (origin.map(|v| v as usize), extent.map(|v| v as usize));
    if (0..3).any(|a| origin[a] + extent[a] > grid.dims[a])
        || brick.channels as usize != grid.channels
    {
        return Err(format!(
            "brick at {origin:?} size {extent:?} does not fit the grid"
        ));
    }
    let row_len = extent[0] * grid.channels;
    if brick.values_f32_le.len() != row_len * extent[1] * extent[2] * 4 {
        return Err(format!(
            "{} value bytes for extent {extent:?}",
            brick.values_f32_le.len()
        ));
    }
    let mut values = brick
        .values_f32_le
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    for z in origin[2]..origin[2] + extent[2] {
        for y in origin[1]..origin[1] + extent[1] {
            let row = grid.offset(origin[0], y, z);
            for slot in &mut grid.data[row..row + row_len] {
                *slot = values.next().unwrap_or_default();
            }
        }
    }
    Ok(())
}

/// Indices (in tree order) of the bricks that differ between two trees of the same
/// geometry; `None` when the geometries differ and bricks do not correspond.
pub fn changed_bricks(a: &FieldTree, b: &FieldTree) -> Option<Vec<u32>> {
    if a.geometry != b.geometry || a.brick_size != b.brick_size || a.bricks.len() != b.bricks.len()
    {
        return None;
    }
    Some(
        a.bricks
            .iter()
            .zip(&b.bricks)
            .enumerate()
            .filter(|(_, (x, y))| x != y)
            .map(|(i, _)| i as u32)
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::backend::LocalBackend;

    fn test_grid(dims: [usize; 3]) -> Grid {
        let mut g = Grid::zeros(dims, 2, [1.0, 2.0, 3.0], 0.05);
        for (i, v) in g.data.iter_mut().enumerate() {
            *v = (i as f32 * 0.37).sin();
        }
        g
    }

    #[test]
    fn round_trip_with_partial_edge_bricks() {
        let dir = tempfile::tempdir().unwrap();
        let objects = Objects::new(Arc::new(LocalBackend::open(dir.path()).unwrap()));
        let grid = test_grid([20, 17, 9]);
        let (id, tree) = write_grid(&objects, &grid, 8, FieldConfig::default()).unwrap();
        assert_eq!(tree.bricks.len(), 3 * 3 * 2);
        assert_eq!(read_grid(&objects, &id).unwrap(), grid);
    }

    #[test]
    fn k_changed_bricks_write_k_objects() {
        let dir = tempfile::tempdir().unwrap();
        let objects = Objects::new(Arc::new(LocalBackend::open(dir.path()).unwrap()));
        let grid = test_grid([32, 32, 32]);
        let (_, parent) = write_grid(&objects, &grid, 8, FieldConfig::default()).unwrap();
        let before = objects.stats().objects();
        let mut child = grid.clone();
        // Touch one voxel in each of three bricks.
        for (x, y, z) in [(0, 0, 0), (9, 0, 0), (31, 31, 31)] {
            child.voxel_mut(x, y, z)[0] += 1.0;
        }
        let (_, tree) = write_grid(&objects, &child, 8, FieldConfig::default()).unwrap();
        assert_eq!(
            objects.stats().objects() - before,
            3 + 1,
            "3 bricks + 1 tree"
        );
        assert_eq!(changed_bricks(&parent, &tree).unwrap(), vec![0, 1, 63]);
    }
}
