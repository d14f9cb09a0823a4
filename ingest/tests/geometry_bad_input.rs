//! The geometry readers refuse bad files without panicking, and every refusal names
//! the file, the field and the reason.

use std::path::{Path, PathBuf};

use twinvault_ingest::geometry::{glb, las, ply};
use twinvault_schema::Mesh;

fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// The refusal's message names `path`'s file and contains every one of `parts`.
#[track_caller]
fn assert_refused<T: std::fmt::Debug>(
    result: twinvault_ingest::Result<T>,
    path: &Path,
    parts: &[&str],
) {
    let message = result
        .expect_err("the reader accepted a bad file")
        .to_string();
    let file = path.file_name().unwrap().to_str().unwrap();
    assert!(message.contains(file), "{message:?} does not name {file}");
    for part in parts {
        assert!(
            message.contains(part),
            "{message:?} does not mention {part:?}"
        );
    }
}

const TRIANGLE_PLY_HEADER: &str = "ply\nformat ascii 1.0\nelement vertex 3\n\
    property float x\nproperty float y\nproperty float z\n\
    element face 1\nproperty list uchar int vertex_indices\nend_header\n";

// ---------------------------------------------------------------------------
// PLY
// ---------------------------------------------------------------------------

#[test]
fn ply_face_index_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{TRIANGLE_PLY_HEADER}0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
    let path = write(&dir, "bad-index.ply", text.as_bytes());
    assert_refused(
        ply::read_ply_mesh(&path),
        &path,
        &[
            "face 0 vertex_indices",
            "index 7 is out of range",
            "3 vertices",
        ],
    );
}

#[test]
fn ply_negative_face_index() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{TRIANGLE_PLY_HEADER}0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
    let path = write(&dir, "negative.ply", text.as_bytes());
    assert_refused(
        ply::read_ply_mesh(&path),
        &path,
        &["face 0 vertex_indices", "-1"],
    );
}

#[test]
fn ply_face_with_two_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{TRIANGLE_PLY_HEADER}0 0 0\n1 0 0\n0 1 0\n2 0 1\n");
    let path = write(&dir, "two.ply", text.as_bytes());
    assert_refused(
        ply::read_ply_mesh(&path),
        &path,
        &["face 0 vertex_indices", "at least 3"],
    );
}

#[test]
fn ply_quads_are_fan_triangulated() {
    let dir = tempfile::tempdir().unwrap();
    let text = TRIANGLE_PLY_HEADER.replace("vertex 3", "vertex 4")
        + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
    let path = write(&dir, "quad.ply", text.as_bytes());
    let mesh = ply::read_ply_mesh(&path).unwrap();
    assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
}

fn binary_points_ply(xs: &[f32]) -> Vec<u8> {
    let mut bytes = format!(
        "ply\nformat binary_big_endian 1.0\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nend_header\n",
        xs.len()
    )
    .into_bytes();
    for x in xs {
        for v in [*x, 0.0, 0.0] {
            bytes.extend_from_slice(&v.to_be_bytes());
        }
    }
    bytes
}

#[test]
fn ply_big_endian_points_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "be.ply", &binary_points_ply(&[1.5, -2.0]));
    let cloud = ply::read_ply_points(&path).unwrap();
    assert_eq!(cloud.positions, vec![[1.5, 0.0, 0.0], [-2.0, 0.0, 0.0]]);
}

#[test]
fn ply_nan_coordinate() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "nan.ply", &binary_points_ply(&[1.0, f32::NAN]));
    assert_refused(ply::read_ply_points(&path), &path, &["vertex 1 x", "NaN"]);
}

#[test]
fn ply_infinite_coordinate() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "inf.ply", &binary_points_ply(&[f32::INFINITY]));
    assert_refused(
        ply::read_ply_points(&path),
        &path,
        &["vertex 0 x", "infinite"],
    );
}

#[test]
fn ply_ascii_nan_is_refused_naming_the_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{TRIANGLE_PLY_HEADER}0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n");
    let path = write(&dir, "ascii-nan.ply", text.as_bytes());
    assert_refused(ply::read_ply_mesh(&path), &path, &["vertex 1"]);
}

#[test]
fn ply_truncated_binary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.ply");
    ply::write_ply_mesh(&Mesh::plane(3, 1.0, 0.0), &path, true).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
    assert_refused(ply::read_ply_mesh(&path), &path, &["face 17", "truncated"]);
}

#[test]
fn ply_header_counting_more_records_than_the_file_holds() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = binary_points_ply(&[1.0]);
    let text = String::from_utf8_lossy(&bytes).replace("vertex 1\n", "vertex 4000000000\n");
    bytes = text.into_bytes();
    let path = write(&dir, "huge.ply", &bytes);
    assert_refused(
        ply::read_ply_points(&path),
        &path,
        &["header: element vertex", "4000000000"],
    );
}

#[test]
fn ply_missing_z() {
    let dir = tempfile::tempdir().unwrap();
    let text = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n";
    let path = write(&dir, "no-z.ply", text.as_bytes());
    assert_refused(
        ply::read_ply_points(&path),
        &path,
        &["header: element vertex", "no property z"],
    );
}

#[test]
fn ply_mesh_without_faces() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "points-only.ply", &binary_points_ply(&[1.0]));
    assert_refused(
        ply::read_ply_mesh(&path),
        &path,
        &["header: element face", "missing"],
    );
}

#[test]
fn not_a_ply_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "fake.ply", b"solid cube\nfacet normal 0 0 1\n");
    assert_refused(
        ply::read_ply_mesh(&path),
        &path,
        &["header: magic", "not a PLY file"],
    );
}

#[test]
fn ply_bad_format_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        &dir,
        "format.ply",
        b"ply\nformat binary_middle_endian 1.0\nend_header\n",
    );
    assert_refused(ply::read_ply_points(&path), &path, &["header"]);
}

// ---------------------------------------------------------------------------
// GLB / glTF
// ---------------------------------------------------------------------------

fn u32_at(b: &[u8], at: usize) -> usize {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize
}

fn set_u32(b: &mut [u8], at: usize, v: usize) {
    b[at..at + 4].copy_from_slice(&(v as u32).to_le_bytes());
}

/// A valid GLB of a 4×4 plane (with normals) and the offset of its BIN chunk header.
fn plane_glb() -> (Vec<u8>, usize) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plane.glb");
    glb::write_glb(&Mesh::plane(4, 1.0, 0.0), &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let bin_at = 12 + 8 + u32_at(&bytes, 12);
    assert_eq!(&bytes[bin_at + 4..bin_at + 8], b"BIN\0");
    (bytes, bin_at)
}

/// Keeps only `keep` bytes of the BIN chunk, fixing the chunk and file lengths so
/// the container is consistent and only the accessor check can catch it.
fn truncate_bin(mut glb: Vec<u8>, bin_at: usize, keep: usize) -> Vec<u8> {
    glb.truncate(bin_at + 8 + keep);
    set_u32(&mut glb, bin_at, keep);
    let total = glb.len();
    set_u32(&mut glb, 8, total);
    glb
}

#[test]
fn glb_whose_buffer_is_shorter_than_its_accessor() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, bin_at) = plane_glb();
    // 25 positions take 300 bytes; keep 200.
    let path = write(&dir, "short.glb", &truncate_bin(bytes, bin_at, 200));
    assert_refused(
        glb::read_gltf(&path),
        &path,
        &["accessor 0 (POSITION)", "buffer 0", "holds only 200"],
    );
}

#[test]
fn glb_whose_indices_run_past_the_buffer() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, bin_at) = plane_glb();
    let bin_len = u32_at(&bytes, bin_at);
    let path = write(
        &dir,
        "short-indices.glb",
        &truncate_bin(bytes, bin_at, bin_len - 12),
    );
    assert_refused(
        glb::read_gltf(&path),
        &path,
        &["accessor 2 (indices)", "buffer 0"],
    );
}

#[test]
fn glb_index_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let (mut bytes, bin_at) = plane_glb();
    // The first index sits right after 25 positions and 25 normals.
    set_u32(&mut bytes, bin_at + 8 + 600, 9999);
    let path = write(&dir, "index.glb", &bytes);
    assert_refused(
        glb::read_gltf(&path),
        &path,
        &["accessor 2 (indices)", "index 9999", "out of range"],
    );
}

fn glb_with_json(json: &[u8]) -> Vec<u8> {
    let mut json = json.to_vec();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((12 + 8 + json.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out
}

#[test]
fn glb_with_garbage_json() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        &dir,
        "garbage.glb",
        &glb_with_json(b"{\"asset\": [1, 2, oops"),
    );
    assert_refused(glb::read_gltf(&path), &path, &["JSON"]);
}

#[test]
fn glb_declaring_more_bytes_than_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (mut bytes, _) = plane_glb();
    set_u32(&mut bytes, 8, 1 << 30);
    let path = write(&dir, "long.glb", &bytes);
    assert_refused(glb::read_gltf(&path), &path, &["GLB header: length"]);
}

#[test]
fn glb_header_length_shorter_than_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "tiny.glb", b"glTF\x02\0\0\0\x04\0\0\0");
    assert_refused(glb::read_gltf(&path), &path, &["GLB header: length"]);
}

const ZEROED_BUFFER: &str = r#""buffers": [{ "byteLength": 12, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAA" }],
  "bufferViews": [{ "buffer": 0, "byteLength": 12 }]"#;

#[test]
fn gltf_with_integer_positions() {
    let dir = tempfile::tempdir().unwrap();
    let json = format!(
        r#"{{ "asset": {{ "version": "2.0" }}, {ZEROED_BUFFER},
  "accessors": [{{ "bufferView": 0, "componentType": 5123, "count": 2, "type": "VEC3",
                  "min": [0, 0, 0], "max": [0, 0, 0] }}],
  "meshes": [{{ "primitives": [{{ "attributes": {{ "POSITION": 0 }} }}] }}],
  "nodes": [{{ "mesh": 0 }}] }}"#
    );
    let path = write(&dir, "ints.gltf", json.as_bytes());
    assert_refused(
        glb::read_gltf(&path),
        &path,
        &["accessor 0 (POSITION)", "float VEC3"],
    );
}

#[test]
fn gltf_position_accessor_that_does_not_exist() {
    // gltf-json's validator would index this without a bounds check.
    let dir = tempfile::tempdir().unwrap();
    let json = r#"{ "asset": { "version": "2.0" },
  "meshes": [{ "primitives": [{ "attributes": { "POSITION": 5 } }] }] }"#;
    let path = write(&dir, "dangling.gltf", json.as_bytes());
    assert_refused(
        glb::read_gltf(&path),
        &path,
        &["attributes.POSITION", "accessor 5"],
    );
}

#[test]
fn gltf_without_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let json = format!(
        r#"{{ "asset": {{ "version": "2.0" }}, {ZEROED_BUFFER},
  "accessors": [{{ "bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC3",
                  "min": [0, 0, 0], "max": [0, 0, 0] }}],
  "meshes": [{{ "primitives": [{{ "attributes": {{ "POSITION": 0 }}, "mode": 0 }}] }}],
  "nodes": [{{ "mesh": 0 }}] }}"#
    );
    let path = write(&dir, "points.gltf", json.as_bytes());
    assert_refused(glb::read_gltf(&path), &path, &["meshes", "no triangles"]);
}

#[test]
fn gltf_with_a_node_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let json = r#"{ "asset": { "version": "2.0" }, "scene": 0, "scenes": [{ "nodes": [0] }],
  "nodes": [{ "children": [1] }, { "children": [0] }] }"#;
    let path = write(&dir, "cycle.gltf", json.as_bytes());
    assert_refused(glb::read_gltf(&path), &path, &["node 0", "reached twice"]);
}

#[test]
fn gltf_bytes_cannot_follow_an_external_buffer() {
    let json = r#"{ "asset": { "version": "2.0" },
  "buffers": [{ "byteLength": 12, "uri": "elsewhere.bin" }],
  "bufferViews": [{ "buffer": 0, "byteLength": 12 }],
  "accessors": [{ "bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC3",
                  "min": [0, 0, 0], "max": [0, 0, 0] }],
  "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 } }] }],
  "nodes": [{ "mesh": 0 }] }"#;
    let name = Path::new("inline.gltf");
    assert_refused(
        glb::read_gltf_bytes(json.as_bytes(), name),
        name,
        &["buffer 0 uri", "elsewhere.bin"],
    );
}

// ---------------------------------------------------------------------------
// LAS
// ---------------------------------------------------------------------------

#[test]
fn not_a_las_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        &dir,
        "notes.las",
        b"this is a text file, not a point cloud\n",
    );
    assert_refused(
        las::read_las(&path),
        &path,
        &["header: file signature", "not a LAS file"],
    );
}

#[test]
fn las_with_fewer_points_than_its_header_declares() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.las");
    let cloud = twinvault_schema::PointCloud {
        positions: (0..10)
            .map(|i| [500_000.0 + f64::from(i), 5_000_000.0, 0.0])
            .collect(),
        ..Default::default()
    };
    las::write_las(&cloud, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 7]).unwrap();
    assert_refused(
        las::read_las(&path),
        &path,
        &["header: number of point records", "10 records"],
    );
}

#[test]
fn las_with_an_empty_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "empty.las", b"");
    assert_refused(las::read_las(&path), &path, &["header: file signature"]);
}
