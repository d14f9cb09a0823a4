//! Reference geometry into the twin: a mesh (GLB/glTF, PLY) or a point cloud
//! (PLY, LAS) becomes a new version on `main` that carries it, everything else
//! inherited from the version before.

use std::path::Path;

use serde::Serialize;
use twinvault_schema::record::{PointSet, TwinVersion};
use twinvault_schema::time::{date_to_unix, parse_date};
use twinvault_schema::{Mesh, ObjectId, PointCloud};
use twinvault_store::tiles::write_mesh;
use twinvault_store::{NewVersion, RefKind, Store};

use crate::geometry::{glb, las, ply};
use crate::{IngestError, Result};

/// Mesh tiles are cubes of this edge, metres: a girder bay, a tunnel ring.
pub const MESH_TILE_M: f64 = 2.0;

fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Reads a mesh by extension: `.glb`, `.gltf` or `.ply`.
pub fn read_mesh_file(path: &Path) -> Result<Mesh> {
    match extension(path).as_str() {
        "glb" | "gltf" => glb::read_gltf(path),
        "ply" => ply::read_ply_mesh(path),
        other => Err(IngestError::invalid(
            path,
            "extension",
            format!("{other:?}: meshes are .glb, .gltf or .ply"),
        )),
    }
}

/// Reads a point cloud by extension: `.ply`, `.las` or `.laz`.
pub fn read_points_file(path: &Path) -> Result<PointCloud> {
    match extension(path).as_str() {
        "ply" => ply::read_ply_points(path),
        "las" | "laz" => las::read_las(path),
        other => Err(IngestError::invalid(
            path,
            "extension",
            format!("{other:?}: point clouds are .ply, .las or .laz"),
        )),
    }
}

/// The record of a point cloud.
pub fn point_set(cloud: &PointCloud, source: &str) -> PointSet {
    PointSet {
        positions: cloud.positions.iter().flatten().copied().collect(),
        normals: cloud.normals.iter().flatten().copied().collect(),
        colors_rgb: cloud.colors.iter().flatten().copied().collect(),
        source: source.to_string(),
    }
}

/// What a reference ingest committed.
#[derive(Debug, Clone, Serialize)]
pub struct ReferenceReport {
    pub asset: String,
    pub version: String,
    pub vertices: usize,
    pub triangles: usize,
    pub points: usize,
    pub mesh_tiles: usize,
}

enum Geometry {
    Mesh(Mesh),
    Points(PointCloud),
}

/// Commits `file` as the reference geometry of `asset` on `date` (the survey's date).
pub fn ingest_reference(
    store: &Store,
    asset: &str,
    file: &Path,
    points: bool,
    date: &str,
    actor: &str,
) -> Result<ReferenceReport> {
    let valid_time = date_to_unix(
        parse_date(date).map_err(|e| IngestError::invalid(file, "--date", e.to_string()))?,
    );
    let geometry = if points {
        Geometry::Points(read_points_file(file)?)
    } else {
        Geometry::Mesh(read_mesh_file(file)?)
    };
    let head = store.get_ref(asset, RefKind::Branch, "main")?;
    let mut version = match head {
        Some(id) => store.version(&id)?,
        None => TwinVersion::default(),
    };
    version.parents = head.iter().map(ObjectId::to_ref).collect();
    // Not an inspection: it absorbs no epoch and was made by no job.
    version.epoch = None;
    version.job = None;
    version.metrics.clear();
    version.change_masks.clear();
    version.registrations.clear();
    version.valid_time = valid_time;
    version.author = actor.to_string();
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut report = ReferenceReport {
        asset: asset.to_string(),
        version: String::new(),
        vertices: 0,
        triangles: 0,
        points: 0,
        mesh_tiles: 0,
    };
    match &geometry {
        Geometry::Mesh(mesh) => {
            let (tree_id, tree) = write_mesh(store.objects(), mesh, MESH_TILE_M)?;
            version.mesh = Some(tree_id.to_ref());
            version.message = format!("reference mesh from {name}");
            report.vertices = mesh.positions.len();
            report.triangles = mesh.triangles.len();
            report.mesh_tiles = tree.tiles.len();
        }
        Geometry::Points(cloud) => {
            let id = store.objects().put_record(&point_set(cloud, &name))?;
            version.points = Some(id.to_ref());
            version.message = format!("reference point cloud from {name}");
            report.points = cloud.len();
        }
    }
    let committed = store.commit(NewVersion {
        asset,
        version,
        branch: Some("main"),
        defects: None,
        actor,
    })?;
    report.version = committed.id.to_hex();
    Ok(report)
}
