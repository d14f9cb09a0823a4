//! The peer of the seed's Table 1: COLMAP 3.8 (Debian package `colmap`).
//! SIFT features of the training views, exhaustive matching, then
//! `point_triangulator` with the known poses; its sparse points are scored
//! exactly as the mesh samples are. Installed with apt on first use where
//! that is allowed; otherwise the row says why it is not available.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context;
use twinvault_compute::field::PinholeCamera;
use twinvault_compute::inputs::encode_png;
use twinvault_compute::reconstruct::InputView;

/// `colmap` on the PATH, installing the Debian package if it is missing;
/// `Err` says why the peer is not available.
pub fn colmap() -> Result<PathBuf, String> {
    let runs = || {
        Command::new("colmap")
            .arg("help")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if runs() {
        return Ok(PathBuf::from("colmap"));
    }
    eprintln!("bench reconstruct: installing the Debian package colmap for the peer");
    let root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.stdout.starts_with(b"0\n"));
    let (program, mut args) = if root {
        ("apt-get", vec![])
    } else {
        ("sudo", vec!["-n", "apt-get"])
    };
    args.extend(["install", "-y", "--no-install-recommends", "colmap"]);
    let installed = Command::new(program)
        .args(&args)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .status();
    match installed {
        Ok(s) if s.success() && runs() => Ok(PathBuf::from("colmap")),
        Ok(s) => Err(format!("{program} {} failed ({s})", args.join(" "))),
        Err(e) => Err(format!("{program} cannot run ({e})")),
    }
}

/// COLMAP's triangulated points for `views` (one shared pinhole camera) with
/// their known poses, working under `dir`.
pub fn triangulate(
    colmap: &Path,
    views: &[&InputView],
    dir: &Path,
) -> anyhow::Result<Vec<[f64; 3]>> {
    let cam = views.first().context("no views")?.camera;
    anyhow::ensure!(
        views.iter().all(|v| same_intrinsics(&v.camera, &cam)),
        "the COLMAP peer expects one camera model for all views"
    );
    let images = dir.join("images");
    let (sparse_in, sparse_out, text) = (dir.join("known"), dir.join("sparse"), dir.join("text"));
    for d in [&images, &sparse_in, &sparse_out, &text] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let names: Vec<String> = (0..views.len())
        .map(|i| format!("view_{i:02}.png"))
        .collect();
    for (v, name) in views.iter().zip(&names) {
        std::fs::write(
            images.join(name),
            encode_png(&v.image).map_err(anyhow::Error::msg)?,
        )?;
    }
    let db = dir.join("database.db");
    let _ = std::fs::remove_file(&db);
    let params = format!("{},{},{},{}", cam.fx, cam.fy, cam.cx, cam.cy);
    run(
        colmap,
        "feature_extractor",
        &[
            ("--database_path", db.as_os_str()),
            ("--image_path", images.as_os_str()),
            ("--ImageReader.camera_model", "PINHOLE".as_ref()),
            ("--ImageReader.single_camera", "1".as_ref()),
            ("--ImageReader.camera_params", params.as_ref()),
            ("--SiftExtraction.use_gpu", "0".as_ref()),
        ],
    )?;
    run(
        colmap,
        "exhaustive_matcher",
        &[
            ("--database_path", db.as_os_str()),
            ("--SiftMatching.use_gpu", "0".as_ref()),
        ],
    )?;
    let (ids, verified_pairs) = read_database(&db)?;
    if verified_pairs == 0 {
        // point_triangulator aborts on an empty model: no match, no point.
        eprintln!("bench reconstruct: COLMAP verified no image pair; it triangulates nothing");
        return Ok(Vec::new());
    }
    let mut known = String::new();
    for (v, name) in views.iter().zip(&names) {
        let id = ids
            .get(name)
            .with_context(|| format!("{}: no image {name}", db.display()))?;
        let (q, t) = world_to_camera(&v.camera);
        known += &format!(
            "{id} {} {} {} {} {} {} {} 1 {name}\n\n",
            q[0], q[1], q[2], q[3], t[0], t[1], t[2]
        );
    }
    std::fs::write(sparse_in.join("images.txt"), known)?;
    std::fs::write(
        sparse_in.join("cameras.txt"),
        format!("1 PINHOLE {} {} {params}\n", cam.width, cam.height).replace(',', " "),
    )?;
    std::fs::write(sparse_in.join("points3D.txt"), "")?;
    run(
        colmap,
        "point_triangulator",
        &[
            ("--database_path", db.as_os_str()),
            ("--image_path", images.as_os_str()),
            ("--input_path", sparse_in.as_os_str()),
            ("--output_path", sparse_out.as_os_str()),
        ],
    )?;
    run(
        colmap,
        "model_converter",
        &[
            ("--input_path", sparse_out.as_os_str()),
            ("--output_path", text.as_os_str()),
            ("--output_type", "TXT".as_ref()),
        ],
    )?;
    read_points(&text.join("points3D.txt"))
}

fn run(colmap: &Path, command: &str, args: &[(&str, &std::ffi::OsStr)]) -> anyhow::Result<()> {
    let mut c = Command::new(colmap);
    c.arg(command).env("QT_QPA_PLATFORM", "offscreen");
    for (k, v) in args {
        c.arg(k).arg(v);
    }
    let out = c
        .output()
        .with_context(|| format!("running colmap {command}"))?;
    anyhow::ensure!(
        out.status.success(),
        "colmap {command} failed ({}): {}",
        out.status,
        // glog ends a fatal error with a stack trace: name the check instead.
        String::from_utf8_lossy(&out.stderr)
            .lines()
            .rfind(|l| !l.trim_start().starts_with('@') && !l.starts_with("***"))
            .unwrap_or("")
    );
    Ok(())
}

/// The database's image id of each image name (the known poses must carry
/// the ids the matches were stored under) and how many image pairs have
/// geometrically verified matches; read with Python's sqlite3.
fn read_database(db: &Path) -> anyhow::Result<(std::collections::HashMap<String, u64>, u64)> {
    let script = "import json, sqlite3, sys\n\
                  c = sqlite3.connect(sys.argv[1])\n\
                  ids = dict(c.execute('SELECT name, image_id FROM images').fetchall())\n\
                  pairs = c.execute('SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0').fetchone()[0]\n\
                  print(json.dumps([ids, pairs]))";
    let out = Command::new("python3")
        .args(["-c", script])
        .arg(db)
        .output()
        .context("running python3 to read the COLMAP database")?;
    anyhow::ensure!(
        out.status.success(),
        "reading {}: {}",
        db.display(),
        String::from_utf8_lossy(&out.stderr).trim()
    );
    serde_json::from_slice(&out.stdout)
        .with_context(|| format!("{}: image ids and verified pairs", db.display()))
}

fn same_intrinsics(a: &PinholeCamera, b: &PinholeCamera) -> bool {
    (a.fx, a.fy, a.cx, a.cy, a.width, a.height) == (b.fx, b.fy, b.cx, b.cy, b.width, b.height)
}

/// COLMAP's pose of a camera: the world-to-camera rotation as a unit
/// quaternion (w, x, y, z) and translation. Both use OpenCV's camera axes.
fn world_to_camera(cam: &PinholeCamera) -> ([f64; 4], [f64; 3]) {
    // The rotation's transpose takes world to camera.
    let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| cam.c2w[j][i]));
    let c = cam.centre();
    let t: [f64; 3] = std::array::from_fn(|i| -(0..3).map(|j| r[i][j] * c[j]).sum::<f64>());
    (quaternion(&r), t)
}

/// The unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method).
fn quaternion(r: &[[f64; 3]; 3]) -> [f64; 4] {
    let trace = r[0][0] + r[1][1] + r[2][2];
    let q = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        [
            s / 4.0,
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [
            (r[2][1] - r[1][2]) / s,
            s / 4.0,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [
            (r[0][2] - r[2][0]) / s,
            (r[0][1] + r[1][0]) / s,
            s / 4.0,
            (r[1][2] + r[2][1]) / s,
        ]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [
            (r[1][0] - r[0][1]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            s / 4.0,
        ]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// The XYZ of every point in a COLMAP `points3D.txt`.
fn read_points(path: &Path) -> anyhow::Result<Vec<[f64; 3]>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
        .map(|(n, l)| {
            let f: Vec<f64> = l
                .split_whitespace()
                .skip(1)
                .take(3)
                .map(str::parse)
                .collect::<Result<_, _>>()
                .with_context(|| format!("{} line {}: XYZ", path.display(), n + 1))?;
            anyhow::ensure!(f.len() == 3, "{} line {}: XYZ", path.display(), n + 1);
            Ok([f[0], f[1], f[2]])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quaternion_of_a_quarter_turn_about_z() {
        let r = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let q = quaternion(&r);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q[0] - h).abs() < 1e-12 && (q[3] - h).abs() < 1e-12 && q[1].abs() < 1e-12);
    }
}
