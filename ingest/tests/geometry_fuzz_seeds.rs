//! The fuzz seeds in `fuzz/seeds/` are files the readers accept, so fuzzing starts
//! from inputs that reach deep into each reader.

use std::path::{Path, PathBuf};

use twinvault_ingest::geometry::{glb, las, ply};

fn seeds(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/seeds")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no seeds in {}", dir.display());
    files
}

#[test]
fn ply_seeds_read_as_meshes_and_points() {
    for path in seeds("ply") {
        let mesh = ply::read_ply_mesh(&path).unwrap();
        assert!(!mesh.triangles.is_empty(), "{}", path.display());
        let cloud = ply::read_ply_points(&path).unwrap();
        assert_eq!(cloud.colors.len(), cloud.len(), "{}", path.display());
    }
}

#[test]
fn glb_seeds_read() {
    for path in seeds("glb") {
        let mesh = glb::read_gltf(&path).unwrap();
        assert_eq!(mesh.triangles.len(), 2, "{}", path.display());
        assert_eq!(mesh.normals.len(), 6, "{}", path.display());
    }
}

#[test]
fn las_seeds_read() {
    for path in seeds("las") {
        let cloud = las::read_las(&path).unwrap();
        assert_eq!(cloud.len(), 2, "{}", path.display());
        assert_eq!(cloud.colors, vec![[255, 0, 0], [0, 128, 255]]);
        assert!((cloud.positions[1][0] - 500_001.5).abs() < 1e-9);
    }
}
