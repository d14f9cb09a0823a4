//! Meshes as spatial tiles: each triangle goes to the cube of edge `tile_size` that
//! holds its centroid, each tile is its own object, and a [`MeshTree`] lists them by
//! key. A change confined to a region rewrites only that region's tiles.

use std::collections::BTreeMap;

use twinvault_schema::record::{Bounds, MeshTile, MeshTileRef, MeshTree, Vec3};
use twinvault_schema::{Mesh, ObjectId, encode_record};

use crate::{Objects, Result, StoreError};

fn vec3(v: [f32; 3]) -> Vec3 {
    Vec3 {
        x: v[0] as f64,
        y: v[1] as f64,
        z: v[2] as f64,
    }
}

fn bounds_of(points: impl Iterator<Item = [f32; 3]>) -> Bounds {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    Bounds {
        min: Some(vec3(lo)),
        max: Some(vec3(hi)),
    }
}

/// Cuts `mesh` into tiles keyed by integer cube coordinates, in key order. Vertices
/// shared across a tile border are repeated in each tile.
pub fn cut_tiles(mesh: &Mesh, tile_size: f64) -> BTreeMap<[i32; 3], MeshTile> {
    let mut tiles: BTreeMap<[i32; 3], (MeshTile, BTreeMap<u32, u32>)> = BTreeMap::new();
    for tri in &mesh.triangles {
        let corners = tri.map(|i| mesh.positions[i as usize]);
        let key: [i32; 3] = std::array::from_fn(|a| {
            let centroid = (corners[0][a] + corners[1][a] + corners[2][a]) as f64 / 3.0;
            (centroid / tile_size).floor() as i32
        });
        let (tile, remap) = tiles.entry(key).or_insert_with(|| {
            (
                MeshTile {
                    key: key.to_vec(),
                    ..Default::default()
                },
                BTreeMap::new(),
            )
        });
        for &vertex in tri {
            let next = remap.len() as u32;
            let local = *remap.entry(vertex).or_insert_with(|| {
                tile.positions
                    .extend_from_slice(&mesh.positions[vertex as usize]);
                if let Some(n) = mesh.normals.get(vertex as usize) {
                    tile.normals.extend_from_slice(n);
                }
                next
            });
            tile.indices.push(local);
        }
    }
    tiles.into_iter().map(|(k, (tile, _))| (k, tile)).collect()
}

/// Writes `mesh` as tiles plus a tree; returns the tree's id and the tree.
pub fn write_mesh(objects: &Objects, mesh: &Mesh, tile_size: f64) -> Result<(ObjectId, MeshTree)> {
    if tile_size.is_nan() || tile_size <= 0.0 {
        return Err(StoreError::invalid(
            "tile_size",
            format!("{tile_size} is not positive"),
        ));
    }
    if let Some(bad) = mesh
        .triangles
        .iter()
        .flatten()
        .find(|&&i| i as usize >= mesh.positions.len())
    {
        return Err(StoreError::invalid(
            "mesh.triangles",
            format!("index {bad} with {} vertices", mesh.positions.len()),
        ));
    }
    let tiles = cut_tiles(mesh, tile_size);
    let encoded: Vec<Vec<u8>> = tiles.values().map(encode_record).collect();
    let ids = objects.put_many(encoded.iter().map(Vec::as_slice))?;
    let refs = tiles
        .iter()
        .zip(ids)
        .map(|((key, tile), id)| MeshTileRef {
            key: key.to_vec(),
            tile: Some(id.to_ref()),
            bounds: Some(bounds_of(
                tile.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]),
            )),
            triangles: (tile.indices.len() / 3) as u32,
        })
        .collect();
    let tree = MeshTree {
        tile_size,
        tiles: refs,
        bounds: Some(bounds_of(mesh.positions.iter().copied())),
    };
    let id = objects.put_record(&tree)?;
    Ok((id, tree))
}

/// The tile ids a tree lists, in key order.
pub fn tile_ids(tree: &MeshTree) -> Result<Vec<ObjectId>> {
    tree.tiles
        .iter()
        .map(|t| {
            ObjectId::from_ref(t.tile.as_ref())?
                .ok_or_else(|| StoreError::invalid("MeshTileRef.tile", "unset"))
        })
        .collect()
}

/// Reassembles the mesh of the tree `tree_id`, tile after tile.
pub fn read_mesh(objects: &Objects, tree_id: &ObjectId) -> Result<Mesh> {
    let tree: MeshTree = objects.get_record(tree_id)?;
    let mut mesh = Mesh::default();
    for id in tile_ids(&tree)? {
        let tile: MeshTile = objects.get_record(&id)?;
        let base = mesh.positions.len() as u32;
        let count = tile.positions.len() / 3;
        if !tile.positions.len().is_multiple_of(3)
            || (!tile.normals.is_empty() && tile.normals.len() != tile.positions.len())
            || !tile.indices.len().is_multiple_of(3)
            || tile.indices.iter().any(|&i| i as usize >= count)
        {
            return Err(StoreError::Corrupt {
                id,
                location: "MeshTile".into(),
                reason: "positions, normals and indices disagree".into(),
            });
        }
        mesh.positions
            .extend(tile.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        mesh.normals
            .extend(tile.normals.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        mesh.triangles.extend(
            tile.indices
                .chunks_exact(3)
                .map(|c| [c[0] + base, c[1] + base, c[2] + base]),
        );
    }
    Ok(mesh)
}

/// Tile keys present in only one tree or holding different tiles.
pub fn changed_tiles(a: &MeshTree, b: &MeshTree) -> Vec<[i32; 3]> {
    let index = |t: &MeshTree| -> BTreeMap<Vec<i32>, Option<Vec<u8>>> {
        t.tiles
            .iter()
            .map(|r| (r.key.clone(), r.tile.as_ref().map(|o| o.hash.clone())))
            .collect()
    };
    let (ia, ib) = (index(a), index(b));
    let mut keys: Vec<&Vec<i32>> = ia.keys().chain(ib.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| ia.get(*k) != ib.get(*k))
        .filter_map(|k| <[i32; 3]>::try_from(k.as_slice()).ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::backend::LocalBackend;

    #[test]
    fn tiles_round_trip_and_local_edits_touch_local_tiles() {
        let dir = tempfile::tempdir().unwrap();
        let objects = Objects::new(Arc::new(LocalBackend::open(dir.path()).unwrap()));
        let mesh = Mesh::plane(8, 8.0, 0.0);
        let (id, tree) = write_mesh(&objects, &mesh, 2.0).unwrap();
        assert_eq!(tree.tiles.len(), 16);
        let back = read_mesh(&objects, &id).unwrap();
        assert_eq!(back.canonical_triangles(), mesh.canonical_triangles());
        assert_eq!(back.normals.len(), back.positions.len());

        let mut dented = mesh.clone();
        dented.positions[10][2] = 0.1; // vertex (1, 1): tile (0, 0, 0) only
        let before = objects.stats().objects();
        let (_, dented_tree) = write_mesh(&objects, &dented, 2.0).unwrap();
        assert_eq!(changed_tiles(&tree, &dented_tree), vec![[0, 0, 0]]);
        assert_eq!(objects.stats().objects() - before, 2, "one tile + one tree");
    }

    #[test]
    fn bad_indices_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let objects = Objects::new(Arc::new(LocalBackend::open(dir.path()).unwrap()));
        let mut mesh = Mesh::plane(1, 1.0, 0.0);
        mesh.triangles.push([0, 1, 99]);
        let err = write_mesh(&objects, &mesh, 1.0).unwrap_err().to_string();
        assert!(
            err.contains("mesh.triangles") && err.contains("99"),
            "{err}"
        );
    }
}
