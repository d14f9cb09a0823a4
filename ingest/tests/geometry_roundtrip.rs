//! Round trips through the geometry writers and readers (GLB, PLY mesh and points,
//! LAS), and a hand-built glTF node hierarchy whose merged mesh is checked by hand.

use std::path::Path;

use proptest::prelude::*;
use twinvault_ingest::geometry::{glb, las, ply};
use twinvault_schema::{Mesh, PointCloud};

/// Any finite f32, signed zeros and subnormals included: the writers must keep bits.
fn any_finite_f32() -> impl Strategy<Value = f32> + Clone {
    prop::num::f32::NORMAL | prop::num::f32::SUBNORMAL | prop::num::f32::ZERO
}

fn any_finite_f64() -> impl Strategy<Value = f64> + Clone {
    prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO
}

fn vec3<T: Strategy + Clone>(s: T) -> impl Strategy<Value = [T::Value; 3]> + Clone {
    [s.clone(), s.clone(), s]
}

/// Meshes of 3–40 vertices and 1–50 triangles, with or without normals.
fn any_mesh() -> impl Strategy<Value = Mesh> {
    (3usize..40, any::<bool>()).prop_flat_map(|(n, with_normals)| {
        let positions = prop::collection::vec(vec3(any_finite_f32()), n);
        let normals = prop::collection::vec(vec3(-1f32..1f32), if with_normals { n } else { 0 });
        let corner = 0..n as u32;
        let triangles = prop::collection::vec(vec3(corner), 1..50);
        (positions, normals, triangles).prop_map(|(positions, normals, triangles)| Mesh {
            positions,
            normals,
            triangles,
        })
    })
}

/// Clouds of up to 200 points, each with or without normals and colours.
fn any_cloud(
    position: impl Strategy<Value = [f64; 3]> + Clone,
) -> impl Strategy<Value = PointCloud> {
    (0usize..200, any::<bool>(), any::<bool>()).prop_flat_map(
        move |(n, with_normals, with_colors)| {
            let positions = prop::collection::vec(position.clone(), n);
            let normals =
                prop::collection::vec(vec3(any_finite_f32()), if with_normals { n } else { 0 });
            let colors = prop::collection::vec(any::<[u8; 3]>(), if with_colors { n } else { 0 });
            (positions, normals, colors).prop_map(|(positions, normals, colors)| PointCloud {
                positions,
                normals,
                colors,
            })
        },
    )
}

fn bits(v: &[[f32; 3]]) -> Vec<[u32; 3]> {
    v.iter().map(|p| p.map(f32::to_bits)).collect()
}

fn assert_normals_close(got: &[[f32; 3]], want: &[[f32; 3]], tolerance: f32) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        for k in 0..3 {
            assert!((g[k] - w[k]).abs() <= tolerance, "normal {g:?} vs {w:?}");
        }
    }
}

/// The mesh came back exactly: same triangles over bit-identical corners, normals kept.
fn assert_same_mesh(got: &Mesh, want: &Mesh) {
    assert_eq!(got.canonical_triangles(), want.canonical_triangles());
    assert_eq!(bits(&got.positions), bits(&want.positions));
    assert_eq!(got.triangles, want.triangles);
    assert_normals_close(&got.normals, &want.normals, 1e-6);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn glb_keeps_triangles_and_normals(mesh in any_mesh()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.glb");
        glb::write_glb(&mesh, &path).unwrap();
        let back = glb::read_gltf(&path).unwrap();
        assert_same_mesh(&back, &mesh);
    }

    #[test]
    fn ply_mesh_ascii_and_binary_keep_the_mesh(mesh in any_mesh()) {
        let dir = tempfile::tempdir().unwrap();
        for binary in [false, true] {
            let path = dir.path().join(format!("m-{binary}.ply"));
            ply::write_ply_mesh(&mesh, &path, binary).unwrap();
            let back = ply::read_ply_mesh(&path).unwrap();
            assert_same_mesh(&back, &mesh);
        }
    }

    #[test]
    fn ply_points_keep_positions_normals_and_colors(
        cloud in any_cloud(vec3(any_finite_f64()))
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.ply");
        ply::write_ply_points(&cloud, &path).unwrap();
        let back = ply::read_ply_points(&path).unwrap();
        let f64_bits = |c: &PointCloud| -> Vec<[u64; 3]> {
            c.positions.iter().map(|p| p.map(f64::to_bits)).collect()
        };
        prop_assert_eq!(f64_bits(&back), f64_bits(&cloud));
        prop_assert_eq!(bits(&back.normals), bits(&cloud.normals));
        prop_assert_eq!(back.colors, cloud.colors);
    }

    #[test]
    fn las_keeps_utm_positions_to_a_tenth_of_a_millimetre_and_colors_exactly(
        cloud in any_cloud([499_000.0..501_000.0f64, 4_999_000.0..5_001_000.0f64, -50.0..500.0f64])
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.las");
        las::write_las(&cloud, &path).unwrap();
        let back = las::read_las(&path).unwrap();
        prop_assert_eq!(back.len(), cloud.len());
        for (got, want) in back.positions.iter().zip(&cloud.positions) {
            for k in 0..3 {
                prop_assert!((got[k] - want[k]).abs() <= 1e-4, "{:?} vs {:?}", got, want);
            }
        }
        prop_assert_eq!(back.colors, cloud.colors);
        prop_assert!(back.normals.is_empty());
    }
}

#[test]
fn every_8_bit_colour_survives_las() {
    let colors: Vec<[u8; 3]> = (0..=255u8).map(|v| [v, 255 - v, v / 2]).collect();
    let cloud = PointCloud {
        positions: (0..256)
            .map(|i| [500_000.0 + f64::from(i), 5_000_000.0, 10.0])
            .collect(),
        normals: Vec::new(),
        colors: colors.clone(),
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.las");
    las::write_las(&cloud, &path).unwrap();
    assert_eq!(las::read_las(&path).unwrap().colors, colors);
}

#[test]
fn las_spanning_more_than_i32_tenths_of_a_millimetre_still_round_trips() {
    // 400 km does not fit i32 raw values at 0.1 mm; the writer coarsens the scale.
    let cloud = PointCloud {
        positions: vec![[100_000.0, 0.0, 0.0], [500_000.0, 1.0, 2.0]],
        ..PointCloud::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("wide.las");
    las::write_las(&cloud, &path).unwrap();
    let back = las::read_las(&path).unwrap();
    for (got, want) in back.positions.iter().zip(&cloud.positions) {
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() <= 1e-3, "{got:?} vs {want:?}");
        }
    }
}

#[test]
fn plane_round_trips_through_every_mesh_format() {
    let plane = Mesh::plane(4, 2.0, 0.5);
    let dir = tempfile::tempdir().unwrap();
    let glb_path = dir.path().join("plane.glb");
    glb::write_glb(&plane, &glb_path).unwrap();
    assert_same_mesh(&glb::read_gltf(&glb_path).unwrap(), &plane);
    let ply_path = dir.path().join("plane.ply");
    ply::write_ply_mesh(&plane, &ply_path, true).unwrap();
    assert_same_mesh(&ply::read_ply_mesh(&ply_path).unwrap(), &plane);
}

// ---------------------------------------------------------------------------
// A hand-built glTF hierarchy
// ---------------------------------------------------------------------------

fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// One triangle (0,0,0) (1,0,0) (0,1,0), all normals +X, u16 indices; plus a POINTS
/// primitive that must be skipped.
fn triangle_buffer() -> Vec<u8> {
    let mut b = Vec::new();
    for v in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        v.iter().for_each(|c| b.extend_from_slice(&c.to_le_bytes()));
    }
    for _ in 0..3 {
        [1f32, 0., 0.]
            .iter()
            .for_each(|c| b.extend_from_slice(&c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b
}

fn hierarchy_gltf(buffer_uri: &str, buffer_len: usize, child: &str) -> String {
    format!(
        r#"{{
  "asset": {{ "version": "2.0" }},
  "scene": 0,
  "scenes": [{{ "nodes": [0] }}],
  "nodes": [
    {{ "mesh": 0, "translation": [10, 0, 0], "children": [1] }},
    {{ "mesh": 0, {child} }}
  ],
  "meshes": [{{ "primitives": [
    {{ "attributes": {{ "POSITION": 0, "NORMAL": 1 }}, "indices": 2 }},
    {{ "attributes": {{ "POSITION": 0 }}, "mode": 0 }}
  ] }}],
  "accessors": [
    {{ "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
       "min": [0, 0, 0], "max": [1, 1, 0] }},
    {{ "bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3" }},
    {{ "bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR" }}
  ],
  "bufferViews": [
    {{ "buffer": 0, "byteOffset": 0, "byteLength": 72 }},
    {{ "buffer": 0, "byteOffset": 72, "byteLength": 6 }}
  ],
  "buffers": [{{ "uri": "{buffer_uri}", "byteLength": {buffer_len} }}]
}}"#
    )
}

const ROTATE_90_ABOUT_Z: &str = r#""rotation": [0, 0, 0.70710677, 0.70710677]"#;

fn assert_close(got: &[[f32; 3]], want: &[[f32; 3]]) {
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        for k in 0..3 {
            assert!((g[k] - w[k]).abs() < 1e-5, "{got:?} vs {want:?}");
        }
    }
}

fn check_hierarchy(mesh: &Mesh) {
    // Parent: translated by +10 x. Child: rotated 90° about Z ((x, y) → (−y, x)),
    // then translated by its parent.
    assert_close(
        &mesh.positions,
        &[
            [10., 0., 0.],
            [11., 0., 0.],
            [10., 1., 0.],
            [10., 0., 0.],
            [10., 1., 0.],
            [9., 0., 0.],
        ],
    );
    assert_close(
        &mesh.normals,
        &[
            [1., 0., 0.],
            [1., 0., 0.],
            [1., 0., 0.],
            [0., 1., 0.],
            [0., 1., 0.],
            [0., 1., 0.],
        ],
    );
    assert_eq!(mesh.triangles, vec![[0, 1, 2], [3, 4, 5]]);
}

#[test]
fn gltf_hierarchy_with_a_data_uri_composes_transforms() {
    let buffer = triangle_buffer();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&buffer));
    let json = hierarchy_gltf(&uri, buffer.len(), ROTATE_90_ABOUT_Z);
    let mesh = glb::read_gltf_bytes(json.as_bytes(), Path::new("tree.gltf")).unwrap();
    check_hierarchy(&mesh);
}

#[test]
fn gltf_hierarchy_with_an_external_buffer_composes_transforms() {
    let dir = tempfile::tempdir().unwrap();
    let buffer = triangle_buffer();
    std::fs::write(dir.path().join("tri angle.bin"), &buffer).unwrap();
    let json = hierarchy_gltf("tri%20angle.bin", buffer.len(), ROTATE_90_ABOUT_Z);
    let path = dir.path().join("tree.gltf");
    std::fs::write(&path, json).unwrap();
    check_hierarchy(&glb::read_gltf(&path).unwrap());
}

#[test]
fn a_mirroring_node_flips_winding_and_normals() {
    let buffer = triangle_buffer();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&buffer));
    let json = hierarchy_gltf(&uri, buffer.len(), r#""scale": [-1, 1, 1]"#);
    let mesh = glb::read_gltf_bytes(json.as_bytes(), Path::new("mirror.gltf")).unwrap();
    // Child: x negated, then +10 x: (10,0,0) (9,0,0) (10,1,0), wound the other way.
    assert_close(
        &mesh.positions[3..],
        &[[10., 0., 0.], [9., 0., 0.], [10., 1., 0.]],
    );
    assert_close(&mesh.normals[3..], &[[-1., 0., 0.]; 3]);
    assert_eq!(mesh.triangles[1], [3, 5, 4]);
}
