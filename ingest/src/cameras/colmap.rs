//! COLMAP text models: `cameras.txt` (intrinsics), `images.txt` (world-to-camera
//! poses as quaternion + translation, already in the OpenCV axes), `points3D.txt`
//! (sparse points). Images are looked up in `images/` beside or above the model.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use twinvault_schema::PointCloud;
use twinvault_schema::camera::{Matrix4, check_rigid};
use twinvault_schema::record::Intrinsics;

use super::{CameraFrame, CameraSet};
use crate::{IngestError, Result};

/// Data lines of a COLMAP text file: comments and blank lines dropped, numbered
/// from 1 as editors count them.
fn data_lines(path: &Path) -> Result<Vec<(usize, String)>> {
    let text = std::fs::read_to_string(path).map_err(|e| IngestError::io(path, e))?;
    Ok(text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim_start().starts_with('#'))
        .map(|(i, l)| (i + 1, l.trim().to_string()))
        .collect())
}

fn parse<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    what: &str,
    token: Option<&str>,
) -> Result<T> {
    let token = token
        .ok_or_else(|| IngestError::invalid(path, format!("line {line} {what}"), "is missing"))?;
    token.parse().map_err(|_| {
        IngestError::invalid(
            path,
            format!("line {line} {what}"),
            format!("{token:?} is not a number"),
        )
    })
}

/// Intrinsics from a COLMAP camera model and its parameters.
fn intrinsics(
    path: &Path,
    line: usize,
    model: &str,
    w: u32,
    h: u32,
    p: &[f64],
) -> Result<Intrinsics> {
    let expect = |n: usize| -> Result<()> {
        if p.len() == n {
            Ok(())
        } else {
            Err(IngestError::invalid(
                path,
                format!("line {line} params"),
                format!("{model} takes {n} parameters, found {}", p.len()),
            ))
        }
    };
    let base = Intrinsics {
        width: w,
        height: h,
        ..Default::default()
    };
    let k = match model {
        "SIMPLE_PINHOLE" => {
            expect(3)?;
            Intrinsics {
                fx: p[0],
                fy: p[0],
                cx: p[1],
                cy: p[2],
                ..base
            }
        }
        "PINHOLE" => {
            expect(4)?;
            Intrinsics {
                fx: p[0],
                fy: p[1],
                cx: p[2],
                cy: p[3],
                ..base
            }
        }
        "SIMPLE_RADIAL" => {
            expect(4)?;
            Intrinsics {
                fx: p[0],
                fy: p[0],
                cx: p[1],
                cy: p[2],
                k1: p[3],
                ..base
            }
        }
        "RADIAL" => {
            expect(5)?;
            Intrinsics {
                fx: p[0],
                fy: p[0],
                cx: p[1],
                cy: p[2],
                k1: p[3],
                k2: p[4],
                ..base
            }
        }
        "OPENCV" => {
            expect(8)?;
            Intrinsics {
                fx: p[0],
                fy: p[1],
                cx: p[2],
                cy: p[3],
                k1: p[4],
                k2: p[5],
                p1: p[6],
                p2: p[7],
                ..base
            }
        }
        other => {
            return Err(IngestError::invalid(
                path,
                format!("line {line} model"),
                format!(
                    "unknown camera model {other:?}; accepted: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV"
                ),
            ));
        }
    };
    Ok(k)
}

fn read_cameras(path: &Path) -> Result<HashMap<u32, Intrinsics>> {
    let mut cameras = HashMap::new();
    for (line, text) in data_lines(path)? {
        let mut t = text.split_whitespace();
        let Some(first) = t.next() else { continue };
        let id: u32 = parse(path, line, "CAMERA_ID", Some(first))?;
        let model = t.next().unwrap_or_default().to_string();
        let w: u32 = parse(path, line, "WIDTH", t.next())?;
        let h: u32 = parse(path, line, "HEIGHT", t.next())?;
        let params = t
            .map(|s| parse::<f64>(path, line, "params", Some(s)))
            .collect::<Result<Vec<_>>>()?;
        cameras.insert(id, intrinsics(path, line, &model, w, h, &params)?);
    }
    Ok(cameras)
}

/// Camera-to-world of a COLMAP world-to-camera pose (unit quaternion w x y z, t).
fn camera_to_world(q: [f64; 4], t: [f64; 3]) -> Matrix4 {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let [w, x, y, z] = q.map(|v| v / n);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    // Inverse of [R | t]: [Rᵀ | −Rᵀ t].
    let mut m = [[0.0; 4], [0.0; 4], [0.0; 4], [0.0, 0.0, 0.0, 1.0]];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[j][i];
        }
        m[i][3] = -(0..3).map(|k| r[k][i] * t[k]).sum::<f64>();
    }
    m
}

fn image_folder(model: &Path) -> PathBuf {
    let mut dir = Some(model);
    while let Some(d) = dir {
        if d.join("images").is_dir() {
            return d.join("images");
        }
        dir = d.parent();
    }
    model.join("images")
}

fn read_points(path: &Path) -> Result<PointCloud> {
    let mut cloud = PointCloud::default();
    for (line, text) in data_lines(path)? {
        let mut t = text.split_whitespace();
        if t.next().is_none() {
            continue;
        }
        let mut xyz = [0.0f64; 3];
        for (v, name) in xyz.iter_mut().zip(["X", "Y", "Z"]) {
            *v = parse(path, line, name, t.next())?;
            if !v.is_finite() {
                return Err(IngestError::invalid(
                    path,
                    format!("line {line} {name}"),
                    "is not finite",
                ));
            }
        }
        let mut rgb = [0u8; 3];
        for (v, name) in rgb.iter_mut().zip(["R", "G", "B"]) {
            *v = parse(path, line, name, t.next())?;
        }
        cloud.positions.push(xyz);
        cloud.colors.push(rgb);
    }
    Ok(cloud)
}

/// Reads the text model in the folder `model`.
pub fn read(model: &Path) -> Result<CameraSet> {
    let cameras_path = model.join("cameras.txt");
    let images_path = model.join("images.txt");
    let cameras = read_cameras(&cameras_path)?;
    let images_dir = image_folder(model);
    let lines = data_lines(&images_path)?;
    let mut frames = Vec::new();
    // Each image takes two lines: the pose, then its 2-D points (which may be empty).
    for pair in lines.chunks(2) {
        let (line, text) = &pair[0];
        let mut t = text.split_whitespace();
        if t.clone().next().is_none() {
            continue;
        }
        let _id: u32 = parse(&images_path, *line, "IMAGE_ID", t.next())?;
        let mut q = [0.0f64; 4];
        for (v, name) in q.iter_mut().zip(["QW", "QX", "QY", "QZ"]) {
            *v = parse(&images_path, *line, name, t.next())?;
        }
        let mut tr = [0.0f64; 3];
        for (v, name) in tr.iter_mut().zip(["TX", "TY", "TZ"]) {
            *v = parse(&images_path, *line, name, t.next())?;
        }
        let camera_id: u32 = parse(&images_path, *line, "CAMERA_ID", t.next())?;
        let name = t.next().ok_or_else(|| {
            IngestError::invalid(&images_path, format!("line {line} NAME"), "is missing")
        })?;
        let intrinsics = cameras.get(&camera_id).cloned().ok_or_else(|| {
            IngestError::invalid(
                &images_path,
                format!("line {line} CAMERA_ID"),
                format!("camera {camera_id} is not in cameras.txt"),
            )
        })?;
        let field = format!("line {line}");
        let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !qn.is_finite() || qn < 1e-9 || tr.iter().any(|v| !v.is_finite()) {
            return Err(IngestError::invalid(
                &images_path,
                format!("{field} pose"),
                "holds NaN, infinity or a zero quaternion",
            ));
        }
        let pose = camera_to_world(q, tr);
        check_rigid(&pose)
            .map_err(|r| IngestError::invalid(&images_path, format!("{field} pose"), r))?;
        let image_path = images_dir.join(name);
        if !image_path.is_file() {
            return Err(IngestError::invalid(
                &images_path,
                format!("{field} NAME"),
                format!("{name:?}: no such image in {}", images_dir.display()),
            ));
        }
        frames.push(CameraFrame {
            image_path,
            file_name: Path::new(name)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            intrinsics,
            angle_x: None,
            angle_y: None,
            pose,
            reference_pose: None,
            described_in: images_path.clone(),
            field,
        });
    }
    if frames.is_empty() {
        return Err(IngestError::invalid(
            &images_path,
            "images",
            "lists no image",
        ));
    }
    let points_path = model.join("points3D.txt");
    let points = if points_path.is_file() {
        Some(read_points(&points_path)?)
    } else {
        None
    };
    Ok(CameraSet {
        format: "colmap-text",
        frames,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_pose_inverts_to_the_camera_centre() {
        // 90° about Z: q = (cos 45°, 0, 0, sin 45°); camera centre C = −Rᵀ t.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let m = camera_to_world([h, 0.0, 0.0, h], [1.0, 2.0, 3.0]);
        check_rigid(&m).unwrap();
        let centre = [m[0][3], m[1][3], m[2][3]];
        // R = [[0,-1,0],[1,0,0],[0,0,1]]; Rᵀ t = (2, -1, 3).
        for (a, b) in centre.iter().zip([-2.0, 1.0, -3.0]) {
            assert!((a - b).abs() < 1e-12, "{centre:?}");
        }
    }
}
