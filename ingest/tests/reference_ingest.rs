//! Reference geometry through the store and back: a GLB and a PLY mesh keep their
//! triangles, a LAS and a PLY cloud keep their points, and each arrives as a new
//! version on `main` that inherits the rest of the twin.

use std::path::Path;

use twinvault_ingest::geometry::{glb, las, ply};
use twinvault_ingest::reference::ingest_reference;
use twinvault_schema::record::{AssetKind, PointSet};
use twinvault_schema::{Mesh, ObjectId, PointCloud};
use twinvault_store::Store;
use twinvault_store::tiles::read_mesh;

const ASSET: &str = "tunnel-9";

fn store(dir: &Path) -> Store {
    let store = Store::init(dir.join("store")).unwrap();
    store
        .create_asset(ASSET, AssetKind::Tunnel, "Tunnel 9", "test")
        .unwrap();
    store
}

/// A bent plate spanning several 2 m tiles.
fn mesh() -> Mesh {
    let mut m = Mesh::plane(12, 6.0, 0.0);
    for p in &mut m.positions {
        p[2] = 0.1 * p[0] * p[1];
    }
    m
}

fn cloud() -> PointCloud {
    let n = 50;
    PointCloud {
        positions: (0..n)
            .map(|i| {
                [
                    500_000.0 + i as f64 * 0.25,
                    5_000_000.0 + i as f64 * 0.125,
                    12.5,
                ]
            })
            .collect(),
        normals: Vec::new(),
        colors: (0..n).map(|i| [i as u8, 200, 255 - i as u8]).collect(),
    }
}

fn stored_mesh(store: &Store, version: &str) -> Mesh {
    let id: ObjectId = version.parse().unwrap();
    let v = store.version(&id).unwrap();
    let tree = ObjectId::from_ref(v.mesh.as_ref()).unwrap().unwrap();
    read_mesh(store.objects(), &tree).unwrap()
}

fn stored_points(store: &Store, version: &str) -> PointSet {
    let id: ObjectId = version.parse().unwrap();
    let v = store.version(&id).unwrap();
    let set = ObjectId::from_ref(v.points.as_ref()).unwrap().unwrap();
    store.objects().get_record(&set).unwrap()
}

#[test]
fn meshes_round_trip_through_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let original = mesh();
    let glb_path = dir.path().join("deck.glb");
    glb::write_glb(&original, &glb_path).unwrap();
    let r = ingest_reference(&store, ASSET, &glb_path, false, "2026-06-01", "survey").unwrap();
    assert!(r.mesh_tiles > 1, "{r:?}");
    let back = stored_mesh(&store, &r.version);
    assert_eq!(back.canonical_triangles(), original.canonical_triangles());

    // Out again as GLB and as PLY, then PLY in: still the same surface.
    let out = dir.path().join("out.glb");
    glb::write_glb(&back, &out).unwrap();
    assert_eq!(
        glb::read_gltf(&out).unwrap().canonical_triangles(),
        original.canonical_triangles()
    );
    let ply_path = dir.path().join("deck.ply");
    ply::write_ply_mesh(&back, &ply_path, true).unwrap();
    let r2 = ingest_reference(&store, ASSET, &ply_path, false, "2026-07-01", "survey").unwrap();
    assert_eq!(
        stored_mesh(&store, &r2.version).canonical_triangles(),
        original.canonical_triangles()
    );
    let log = store.log(ASSET, "main", 10).unwrap();
    assert_eq!(log.len(), 2);
    assert_eq!(
        log[0].1.parents.len(),
        1,
        "the second reference builds on the first"
    );
}

#[test]
fn point_clouds_round_trip_through_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let original = cloud();
    let las_path = dir.path().join("scan.las");
    las::write_las(&original, &las_path).unwrap();
    let r = ingest_reference(&store, ASSET, &las_path, true, "2026-06-01", "survey").unwrap();
    let set = stored_points(&store, &r.version);
    assert_eq!(set.positions.len(), 3 * original.len());
    for (stored, p) in set.positions.chunks(3).zip(&original.positions) {
        for a in 0..3 {
            assert!((stored[a] - p[a]).abs() < 1e-4, "{stored:?} vs {p:?}");
        }
    }
    let colors: Vec<u8> = original.colors.iter().flatten().copied().collect();
    assert_eq!(set.colors_rgb, colors);

    let ply_path = dir.path().join("scan.ply");
    ply::write_ply_points(&original, &ply_path).unwrap();
    let r = ingest_reference(&store, ASSET, &ply_path, true, "2026-06-02", "survey").unwrap();
    let set = stored_points(&store, &r.version);
    let positions: Vec<f64> = original.positions.iter().flatten().copied().collect();
    assert_eq!(set.positions, positions, "binary double PLY is exact");
    assert!(store.fsck().unwrap().is_clean());
}

#[test]
fn bad_reference_files_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let store = store(dir.path());
    let path = dir.path().join("bad.ply");
    std::fs::write(&path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    let before = store.objects().backend().list().unwrap().len();
    let err = ingest_reference(&store, ASSET, &path, false, "2026-06-01", "survey").unwrap_err();
    assert!(err.to_string().contains("bad.ply"), "{err}");
    // A GLB whose binary chunk ends before its accessor's data does.
    let glb_path = dir.path().join("short.glb");
    glb::write_glb(&mesh(), &glb_path).unwrap();
    let mut bytes = std::fs::read(&glb_path).unwrap();
    bytes.truncate(bytes.len() - 400);
    std::fs::write(&glb_path, &bytes).unwrap();
    let err =
        ingest_reference(&store, ASSET, &glb_path, false, "2026-06-01", "survey").unwrap_err();
    assert!(err.to_string().contains("short.glb"), "{err}");
    let err = ingest_reference(
        &store,
        ASSET,
        Path::new("scan.xyz"),
        true,
        "2026-06-01",
        "survey",
    )
    .unwrap_err();
    assert!(err.to_string().contains("extension"), "{err}");
    assert_eq!(store.objects().backend().list().unwrap().len(), before);
    assert!(
        store
            .get_ref(ASSET, twinvault_store::RefKind::Branch, "main")
            .unwrap()
            .is_none()
    );
    assert!(store.fsck().unwrap().is_clean());
}
