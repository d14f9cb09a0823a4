//! PLY meshes and point clouds (ascii and binary).

use std::io::Write;
use std::path::Path;

use twinvault_schema::PointCloud;

use crate::{IngestError, Result};

/// Writes `cloud` as binary little-endian PLY: x y z as double, then nx ny nz as
/// float and red green blue as uchar when the cloud has them.
pub fn write_ply_points(cloud: &PointCloud, path: &Path) -> Result<()> {
    let n = cloud.len();
    let has_normals = cloud.normals.len() == n && n > 0;
    let has_colors = cloud.colors.len() == n && n > 0;
    let mut out = Vec::with_capacity(n * 40 + 256);
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment twinvault\nelement vertex {n}\n\
         property double x\nproperty double y\nproperty double z\n"
    );
    if has_normals {
        header.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if has_colors {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    header.push_str("end_header\n");
    out.extend_from_slice(header.as_bytes());
    for i in 0..n {
        for v in cloud.positions[i] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        if has_normals {
            for v in cloud.normals[i] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        if has_colors {
            out.extend_from_slice(&cloud.colors[i]);
        }
    }
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(&out))
        .map_err(|e| IngestError::io(path, e))
}
