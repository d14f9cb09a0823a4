//! Checks the geometry writers share: what goes out must be self-consistent, so a
//! file twinvault writes is one its own readers (and other tools) accept.

use std::path::Path;

use twinvault_schema::{Mesh, PointCloud};

use crate::{IngestError, Result};

/// Refuses a mesh whose normals do not match its vertices, whose triangles point past
/// its vertices, or whose positions are not finite.
pub(crate) fn check_mesh(mesh: &Mesh, path: &Path) -> Result<()> {
    let n = mesh.positions.len();
    if !mesh.normals.is_empty() && mesh.normals.len() != n {
        return Err(IngestError::invalid(
            path,
            "mesh normals",
            format!("has {} normals for {n} vertices", mesh.normals.len()),
        ));
    }
    if u32::try_from(n).is_err() {
        return Err(IngestError::invalid(
            path,
            "mesh positions",
            format!("has {n} vertices; at most {} fit u32 indices", u32::MAX),
        ));
    }
    for (i, p) in mesh.positions.iter().enumerate() {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(IngestError::invalid(
                path,
                format!("mesh vertex {i}"),
                format!("position {p:?} is not finite"),
            ));
        }
    }
    for (i, t) in mesh.triangles.iter().enumerate() {
        if let Some(&bad) = t.iter().find(|&&v| v as usize >= n) {
            return Err(IngestError::invalid(
                path,
                format!("mesh triangle {i}"),
                format!("index {bad} is out of range (the mesh has {n} vertices)"),
            ));
        }
    }
    Ok(())
}

/// Refuses a cloud whose normals or colours do not match its points, or whose
/// positions are not finite.
pub(crate) fn check_cloud(cloud: &PointCloud, path: &Path) -> Result<()> {
    let n = cloud.len();
    for (field, len) in [
        ("point cloud normals", cloud.normals.len()),
        ("point cloud colors", cloud.colors.len()),
    ] {
        if len != 0 && len != n {
            return Err(IngestError::invalid(
                path,
                field,
                format!("has {len} entries for {n} points"),
            ));
        }
    }
    for (i, p) in cloud.positions.iter().enumerate() {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(IngestError::invalid(
                path,
                format!("point {i}"),
                format!("position {p:?} is not finite"),
            ));
        }
    }
    Ok(())
}

/// Reads a whole file, naming it on failure.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| IngestError::io(path, e))
}

/// Writes a whole file, naming it on failure.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| IngestError::io(path, e))
}
