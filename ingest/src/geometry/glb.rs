//! glTF 2.0 meshes: `.gltf` (JSON with external or base64 `data:` buffers) and `.glb`.
//!
//! Reading merges every TRIANGLES primitive of every node of the default scene (or
//! of every scene when none is default, or of every root node when there are no
//! scenes) into one mesh, with node transforms composed down the hierarchy: positions
//! by the full matrix, normals by the inverse-transpose of its 3×3 part, renormalised,
//! and winding flipped under a mirroring transform. Normals are kept only if every
//! primitive has them.
//!
//! The gltf crate parses and validates the JSON, but it trusts the rest: the GLB
//! container, the buffers and every accessor's byte range are checked here, before
//! any byte is read, and buffers are loaded here too (its importer can panic on some
//! URIs). Writing makes a GLB of one mesh with one primitive, which Blender opens.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use gltf::accessor::{DataType, Dimensions};
use gltf::buffer::Source;
use gltf::json::mesh::Semantic as JsonSemantic;
use gltf::json::validation::Checked;
use gltf::mesh::Mode;
use gltf::scene::Transform;
use gltf::{Accessor, Document, Node, Primitive, Semantic};
use twinvault_schema::Mesh;

use super::checks::{check_mesh, read_file, write_file};
use crate::{IngestError, Result};

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: &[u8; 4] = b"JSON";
const CHUNK_BIN: &[u8; 4] = b"BIN\0";
const GLB_HEADER_LEN: usize = 12;
const CHUNK_HEADER_LEN: usize = 8;
// glTF enums written by `write_glb`.
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const TRIANGLES: u32 = 4;

/// A column-major 4×4 matrix (`m[column][row]`), as glTF stores them.
type Mat4 = [[f64; 4]; 4];

const IDENTITY: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// Reads a `.gltf` or `.glb` file (told apart by content, not extension) as one mesh.
/// External buffers are resolved against the file's folder.
pub fn read_gltf(path: &Path) -> Result<Mesh> {
    let bytes = read_file(path)?;
    read(&bytes, path, Some(path.parent().unwrap_or(Path::new(""))))
}

/// Reads glTF JSON or GLB bytes as one mesh; `name` is the file named in errors.
/// Buffers must be in the GLB BIN chunk or `data:` URIs: there is no folder to
/// resolve external files against.
pub fn read_gltf_bytes(bytes: &[u8], name: &Path) -> Result<Mesh> {
    read(bytes, name, None)
}

/// Writes `mesh` as a GLB: one node, one mesh, one TRIANGLES primitive with POSITION
/// (with the min/max the spec requires), NORMAL when the mesh has normals, and u32
/// indices.
pub fn write_glb(mesh: &Mesh, path: &Path) -> Result<()> {
    check_mesh(mesh, path)?;
    if mesh.triangles.is_empty() {
        return Err(IngestError::invalid(
            path,
            "mesh triangles",
            "is empty; a GLB needs at least one triangle",
        ));
    }
    let bin = bin_chunk(mesh);
    let json = serde_json::to_vec(&gltf_json(mesh))
        .map_err(|e| IngestError::invalid(path, "JSON", e.to_string()))?;
    let glb = glb_container(json, bin)
        .ok_or_else(|| IngestError::invalid(path, "mesh", "is too large for a GLB (over 4 GiB)"))?;
    write_file(path, &glb)
}

// ---------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------

/// Positions, then normals, then indices: every part a multiple of 4 bytes long, so
/// every bufferView starts aligned.
fn bin_chunk(mesh: &Mesh) -> Vec<u8> {
    let floats = mesh.positions.iter().chain(&mesh.normals).flatten();
    let indices = mesh.triangles.iter().flatten();
    let mut bin = Vec::with_capacity(
        (mesh.positions.len() + mesh.normals.len()) * 12 + mesh.triangles.len() * 12,
    );
    for v in floats {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    for i in indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin
}

fn gltf_json(mesh: &Mesh) -> serde_json::Value {
    let n = mesh.positions.len();
    let vec3_bytes = n * 12;
    let index_bytes = mesh.triangles.len() * 12;
    let (min, max) = bounds(&mesh.positions);
    let mut views = vec![serde_json::json!({
        "buffer": 0, "byteOffset": 0, "byteLength": vec3_bytes, "target": ARRAY_BUFFER
    })];
    let mut accessors = vec![serde_json::json!({
        "bufferView": 0, "componentType": FLOAT, "count": n, "type": "VEC3",
        "min": min, "max": max
    })];
    let mut attributes = serde_json::json!({ "POSITION": 0 });
    let mut offset = vec3_bytes;
    if !mesh.normals.is_empty() {
        views.push(serde_json::json!({
            "buffer": 0, "byteOffset": offset, "byteLength": vec3_bytes, "target": ARRAY_BUFFER
        }));
        accessors.push(serde_json::json!({
            "bufferView": 1, "componentType": FLOAT, "count": n, "type": "VEC3"
        }));
        attributes["NORMAL"] = serde_json::json!(1);
        offset += vec3_bytes;
    }
    views.push(serde_json::json!({
        "buffer": 0, "byteOffset": offset, "byteLength": index_bytes,
        "target": ELEMENT_ARRAY_BUFFER
    }));
    accessors.push(serde_json::json!({
        "bufferView": views.len() - 1, "componentType": UNSIGNED_INT,
        "count": mesh.triangles.len() * 3, "type": "SCALAR"
    }));
    serde_json::json!({
        "asset": { "version": "2.0", "generator": "twinvault" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [{ "primitives": [{
            "attributes": attributes, "indices": accessors.len() - 1, "mode": TRIANGLES
        }]}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{ "byteLength": offset + index_bytes }],
    })
}

fn bounds(positions: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    (min, max)
}

/// The GLB container: 12-byte header, JSON chunk padded with spaces, BIN chunk padded
/// with zeros, every chunk 4-byte aligned; `None` past the format's 4 GiB limit.
fn glb_container(mut json: Vec<u8>, mut bin: Vec<u8>) -> Option<Vec<u8>> {
    pad_to_4(&mut json, b' ');
    pad_to_4(&mut bin, 0);
    let total = GLB_HEADER_LEN + 2 * CHUNK_HEADER_LEN + json.len() + bin.len();
    let total_u32 = u32::try_from(total).ok()?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(GLB_MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total_u32.to_le_bytes());
    for (kind, data) in [(CHUNK_JSON, &json), (CHUNK_BIN, &bin)] {
        // Each chunk is shorter than the total, which fits.
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
    }
    Some(out)
}

fn pad_to_4(bytes: &mut Vec<u8>, fill: u8) {
    while !bytes.len().is_multiple_of(4) {
        bytes.push(fill);
    }
}

// ---------------------------------------------------------------------------
// Reading: container, document, buffers
// ---------------------------------------------------------------------------

fn read(bytes: &[u8], name: &Path, base: Option<&Path>) -> Result<Mesh> {
    let (json, bin) = split_container(bytes, name)?;
    let document = parse_document(json, name)?;
    let buffers = load_buffers(&document, bin, base, name)?;
    let mesh = merge_scene(&document, &buffers, name)?;
    if mesh.triangles.is_empty() {
        return Err(IngestError::invalid(
            name,
            "meshes",
            "the scene has no triangles (no TRIANGLES primitive with faces)",
        ));
    }
    Ok(mesh)
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// The JSON text and the BIN chunk, if any. Bytes not starting with the GLB magic
/// are taken as `.gltf` JSON.
fn split_container<'a>(bytes: &'a [u8], name: &Path) -> Result<(&'a [u8], Option<&'a [u8]>)> {
    if !bytes.starts_with(GLB_MAGIC) {
        return Ok((bytes, None));
    }
    let header = |field: &str, reason: String| {
        IngestError::invalid(name, format!("GLB header: {field}"), reason)
    };
    let (Some(version), Some(length)) = (u32_at(bytes, 4), u32_at(bytes, 8)) else {
        return Err(header(
            "length",
            "the file ends inside the 12-byte header".into(),
        ));
    };
    if version != 2 {
        return Err(header(
            "version",
            format!("is {version}; only glTF 2.0 GLB is read"),
        ));
    }
    let length = length as usize;
    if length > bytes.len() || length < GLB_HEADER_LEN {
        return Err(header(
            "length",
            format!("declares {length} bytes, but the file has {}", bytes.len()),
        ));
    }
    let mut body = &bytes[GLB_HEADER_LEN..length];
    let (kind, json) = next_chunk(&mut body, 0, name)?;
    if kind != CHUNK_JSON {
        return Err(IngestError::invalid(
            name,
            "GLB chunk 0: type",
            format!(
                "is {:?}; the first chunk must be JSON",
                String::from_utf8_lossy(kind)
            ),
        ));
    }
    // The first BIN chunk holds buffer 0; chunks of other types are skipped (spec).
    let mut bin = None;
    let mut index = 1;
    while !body.is_empty() {
        let (kind, data) = next_chunk(&mut body, index, name)?;
        if kind == CHUNK_BIN && bin.is_none() {
            bin = Some(data);
        }
        index += 1;
    }
    Ok((json, bin))
}

/// Splits the next chunk (type, data) off `body`.
fn next_chunk<'a>(body: &mut &'a [u8], index: usize, name: &Path) -> Result<(&'a [u8], &'a [u8])> {
    let field = || format!("GLB chunk {index}: length");
    let Some(length) = u32_at(body, 0) else {
        return Err(IngestError::invalid(
            name,
            field(),
            "the file ends inside the chunk header",
        ));
    };
    let end = CHUNK_HEADER_LEN.checked_add(length as usize);
    let (Some(kind), Some(data)) = (
        body.get(4..CHUNK_HEADER_LEN),
        end.and_then(|e| body.get(CHUNK_HEADER_LEN..e)),
    ) else {
        return Err(IngestError::invalid(
            name,
            field(),
            format!(
                "declares {length} bytes, but only {} follow the chunk header",
                body.len().saturating_sub(CHUNK_HEADER_LEN)
            ),
        ));
    };
    *body = &body[CHUNK_HEADER_LEN + data.len()..];
    Ok((kind, data))
}

fn parse_document(json: &[u8], name: &Path) -> Result<Document> {
    let root: gltf::json::Root = gltf::json::deserialize::from_slice(json)
        .map_err(|e| IngestError::invalid(name, "JSON", e.to_string()))?;
    check_position_indices(&root, name)?;
    Document::from_json(root).map_err(|e| match e {
        gltf::Error::Validation(errors) => validation_error(&errors, name),
        other => IngestError::invalid(name, "JSON", other.to_string()),
    })
}

/// gltf-json's validator looks up every POSITION accessor without a bounds check
/// (it panics on a bad index), so those indices are checked first.
fn check_position_indices(root: &gltf::json::Root, name: &Path) -> Result<()> {
    let key = Checked::Valid(JsonSemantic::Positions);
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let Some(index) = primitive.attributes.get(&key) else {
                continue;
            };
            if index.value() >= root.accessors.len() {
                return Err(IngestError::invalid(
                    name,
                    format!("meshes[{m}].primitives[{p}].attributes.POSITION"),
                    format!(
                        "accessor {} does not exist (the file has {})",
                        index.value(),
                        root.accessors.len()
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn validation_error(
    errors: &[(gltf::json::Path, gltf::json::validation::Error)],
    name: &Path,
) -> IngestError {
    let Some((path, error)) = errors.first() else {
        return IngestError::invalid(name, "JSON", "failed validation");
    };
    let more = match errors.len() {
        1 => String::new(),
        n => format!(" (and {} more problems)", n - 1),
    };
    IngestError::invalid(name, path.as_str(), format!("{error}{more}"))
}

/// Every buffer's bytes: the BIN chunk, a decoded `data:` URI, or an external file.
/// A buffer shorter than its declared byteLength is kept as is: the accessor checks
/// refuse whatever reads past its end, naming the accessor.
fn load_buffers<'a>(
    document: &Document,
    bin: Option<&'a [u8]>,
    base: Option<&Path>,
    name: &Path,
) -> Result<Vec<Cow<'a, [u8]>>> {
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let field = || format!("buffer {}", buffer.index());
        let data = match buffer.source() {
            Source::Bin => Cow::Borrowed(bin.ok_or_else(|| {
                IngestError::invalid(
                    name,
                    field(),
                    "refers to the GLB BIN chunk, but the file has none",
                )
            })?),
            Source::Uri(uri) => {
                Cow::Owned(read_uri(uri, buffer.source(), base).map_err(|reason| {
                    IngestError::invalid(name, format!("{} uri", field()), reason)
                })?)
            }
        };
        buffers.push(data);
    }
    Ok(buffers)
}

fn read_uri(
    uri: &str,
    source: Source<'_>,
    base: Option<&Path>,
) -> std::result::Result<Vec<u8>, String> {
    if uri.starts_with("data:") {
        // Only data URIs go to the gltf crate: it never touches the file system for them.
        return gltf::buffer::Data::from_source(source, None)
            .map(|d| d.0)
            .map_err(|e| format!("is not a valid base64 data URI: {e}"));
    }
    if uri.contains(':') {
        return Err(
            "has an unsupported scheme; only relative paths and data: URIs are read".into(),
        );
    }
    let Some(base) = base else {
        return Err(format!(
            "refers to the external file {uri:?}, which bytes alone cannot resolve"
        ));
    };
    let file: PathBuf = base.join(percent_decode(uri)?);
    std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))
}

/// Decodes `%XX` escapes in a relative URI (RFC 3986); the result must be UTF-8.
fn percent_decode(uri: &str) -> std::result::Result<String, String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let escaped = bytes
            .get(i + 1..i + 3)
            .filter(|_| bytes[i] == b'%')
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match escaped {
            Some(b) => {
                out.push(b);
                i += 3;
            }
            None => {
                out.push(bytes[i]);
                i += 1;
            }
        }
    }
    String::from_utf8(out).map_err(|_| format!("{uri:?} does not decode to UTF-8"))
}

// ---------------------------------------------------------------------------
// Reading: accessors
// ---------------------------------------------------------------------------

/// The bytes one accessor reads, checked to lie inside its buffer: `count` elements
/// of `elem` bytes each, `stride` apart, from `start`.
#[derive(Debug)]
struct Span<'a> {
    data: &'a [u8],
    start: usize,
    stride: usize,
    count: usize,
    elem: usize,
}

impl<'a> Span<'a> {
    fn elements(&self) -> impl Iterator<Item = &'a [u8]> + '_ {
        (0..self.count).filter_map(move |i| {
            let at = self.start + i * self.stride;
            self.data.get(at..at + self.elem)
        })
    }
}

fn accessor_field(accessor: &Accessor<'_>, role: &str) -> String {
    format!("accessor {} ({role})", accessor.index())
}

/// Checks that `accessor` reads only bytes its bufferView and its buffer hold.
fn accessor_span<'a>(
    accessor: &Accessor<'_>,
    role: &str,
    buffers: &'a [Cow<'a, [u8]>],
    name: &Path,
) -> Result<Span<'a>> {
    let refuse =
        |reason: String| IngestError::invalid(name, accessor_field(accessor, role), reason);
    if accessor.sparse().is_some() {
        return Err(refuse("is sparse; sparse accessors are not read".into()));
    }
    let Some(view) = accessor.view() else {
        return Err(refuse(
            "has no bufferView; zero-filled accessors are not read".into(),
        ));
    };
    let elem = accessor.size();
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(refuse(format!(
            "bufferView {} has byteStride {stride}, less than one {elem}-byte element",
            view.index()
        )));
    }
    let (offset, count) = (accessor.offset(), accessor.count());
    let needed = match count {
        0 => Some(0),
        n => (n - 1)
            .checked_mul(stride)
            .and_then(|b| b.checked_add(elem))
            .and_then(|b| b.checked_add(offset)),
    };
    let Some(needed) = needed.filter(|&b| b <= view.length()) else {
        return Err(refuse(format!(
            "byteOffset {offset} + count {count} × stride {stride} does not fit bufferView {} ({} bytes)",
            view.index(),
            view.length()
        )));
    };
    let buffer_index = view.buffer().index();
    let data: &[u8] = buffers.get(buffer_index).map_or(&[], |b| b);
    let start = view.offset().checked_add(offset);
    let end = view.offset().checked_add(needed);
    match (start, end) {
        (Some(start), Some(end)) if end <= data.len() => Ok(Span {
            data,
            start,
            stride,
            count,
            elem,
        }),
        _ => Err(refuse(format!(
            "byteOffset {offset} + count {count} × stride {stride} in bufferView {} needs bytes up to {} of buffer {buffer_index}, but the buffer holds only {}",
            view.index(),
            view.offset().saturating_add(needed),
            data.len()
        ))),
    }
}

fn read_vec3_f32(
    accessor: &Accessor<'_>,
    role: &str,
    buffers: &[Cow<'_, [u8]>],
    name: &Path,
) -> Result<Vec<[f32; 3]>> {
    if accessor.data_type() != DataType::F32 || accessor.dimensions() != Dimensions::Vec3 {
        return Err(IngestError::invalid(
            name,
            accessor_field(accessor, role),
            format!(
                "is {:?} {:?}; {role} must be float VEC3",
                accessor.data_type(),
                accessor.dimensions()
            ),
        ));
    }
    let span = accessor_span(accessor, role, buffers, name)?;
    let f = |b: &[u8], k: usize| f32::from_le_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
    let values: Vec<[f32; 3]> = span
        .elements()
        .map(|b| [f(b, 0), f(b, 4), f(b, 8)])
        .collect();
    if let Some(i) = values.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(IngestError::invalid(
            name,
            accessor_field(accessor, role),
            format!("element {i} is not finite"),
        ));
    }
    Ok(values)
}

fn read_indices(
    accessor: &Accessor<'_>,
    buffers: &[Cow<'_, [u8]>],
    name: &Path,
) -> Result<Vec<u32>> {
    let refuse =
        |reason: String| IngestError::invalid(name, accessor_field(accessor, "indices"), reason);
    let decode: fn(&[u8]) -> u32 = match accessor.data_type() {
        DataType::U8 => |b| u32::from(b[0]),
        DataType::U16 => |b| u32::from(u16::from_le_bytes([b[0], b[1]])),
        DataType::U32 => |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        other => {
            return Err(refuse(format!(
                "has component type {other:?}; indices must be u8, u16 or u32"
            )));
        }
    };
    if accessor.dimensions() != Dimensions::Scalar {
        return Err(refuse(format!(
            "is {:?}; indices must be SCALAR",
            accessor.dimensions()
        )));
    }
    let span = accessor_span(accessor, "indices", buffers, name)?;
    Ok(span.elements().map(decode).collect())
}

// ---------------------------------------------------------------------------
// Reading: primitives and the scene
// ---------------------------------------------------------------------------

/// One primitive's geometry, in its own coordinates and vertex numbering.
#[derive(Debug)]
struct Part {
    positions: Vec<[f32; 3]>,
    normals: Option<Vec<[f32; 3]>>,
    triangles: Vec<[u32; 3]>,
}

/// The primitive's triangles, or `None` when it is not a TRIANGLES primitive.
fn read_primitive(
    primitive: &Primitive<'_>,
    mesh_index: usize,
    buffers: &[Cow<'_, [u8]>],
    name: &Path,
) -> Result<Option<Part>> {
    if primitive.mode() != Mode::Triangles {
        return Ok(None);
    }
    let Some(position_accessor) = primitive.get(&Semantic::Positions) else {
        return Err(IngestError::invalid(
            name,
            format!("mesh {mesh_index} primitive {}", primitive.index()),
            "has no POSITION attribute",
        ));
    };
    let positions = read_vec3_f32(&position_accessor, "POSITION", buffers, name)?;
    let normals = match primitive.get(&Semantic::Normals) {
        Some(accessor) => Some(read_normals(&accessor, positions.len(), buffers, name)?),
        None => None,
    };
    let triangles = match primitive.indices() {
        Some(accessor) => indexed_triangles(&accessor, positions.len(), buffers, name)?,
        None => sequential_triangles(&position_accessor, positions.len(), name)?,
    };
    Ok(Some(Part {
        positions,
        normals,
        triangles,
    }))
}

fn read_normals(
    accessor: &Accessor<'_>,
    vertex_count: usize,
    buffers: &[Cow<'_, [u8]>],
    name: &Path,
) -> Result<Vec<[f32; 3]>> {
    let normals = read_vec3_f32(accessor, "NORMAL", buffers, name)?;
    if normals.len() != vertex_count {
        return Err(IngestError::invalid(
            name,
            accessor_field(accessor, "NORMAL"),
            format!("has {} normals for {vertex_count} positions", normals.len()),
        ));
    }
    Ok(normals)
}

fn indexed_triangles(
    accessor: &Accessor<'_>,
    vertex_count: usize,
    buffers: &[Cow<'_, [u8]>],
    name: &Path,
) -> Result<Vec<[u32; 3]>> {
    let indices = read_indices(accessor, buffers, name)?;
    let refuse =
        |reason: String| IngestError::invalid(name, accessor_field(accessor, "indices"), reason);
    if !indices.len().is_multiple_of(3) {
        return Err(refuse(format!(
            "count {} is not a multiple of 3",
            indices.len()
        )));
    }
    if let Some((k, v)) = indices
        .iter()
        .enumerate()
        .find(|&(_, &v)| v as usize >= vertex_count)
    {
        return Err(refuse(format!(
            "index {v} at position {k} is out of range (the primitive has {vertex_count} vertices)"
        )));
    }
    Ok(indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect())
}

fn sequential_triangles(
    position_accessor: &Accessor<'_>,
    vertex_count: usize,
    name: &Path,
) -> Result<Vec<[u32; 3]>> {
    if !vertex_count.is_multiple_of(3) {
        return Err(IngestError::invalid(
            name,
            accessor_field(position_accessor, "POSITION"),
            format!(
                "count {vertex_count} is not a multiple of 3 for a non-indexed TRIANGLES primitive"
            ),
        ));
    }
    let Ok(n) = u32::try_from(vertex_count) else {
        return Err(IngestError::invalid(
            name,
            accessor_field(position_accessor, "POSITION"),
            format!("count {vertex_count} does not fit u32 indices"),
        ));
    };
    Ok((0..n / 3).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect())
}

/// The node lists to walk: the default scene's, else every scene's, else every node
/// that is no node's child.
fn scene_roots(document: &Document) -> Vec<Vec<Node<'_>>> {
    if let Some(scene) = document.default_scene() {
        return vec![scene.nodes().collect()];
    }
    if document.scenes().len() > 0 {
        return document.scenes().map(|s| s.nodes().collect()).collect();
    }
    let mut is_child = vec![false; document.nodes().len()];
    for node in document.nodes() {
        for child in node.children() {
            if let Some(flag) = is_child.get_mut(child.index()) {
                *flag = true;
            }
        }
    }
    vec![document.nodes().filter(|n| !is_child[n.index()]).collect()]
}

/// Merges what every node of the scene(s) draws into one mesh.
fn merge_scene(document: &Document, buffers: &[Cow<'_, [u8]>], name: &Path) -> Result<Mesh> {
    let mut merged = Merged::default();
    for roots in scene_roots(document) {
        // A node may sit in several scenes, but only once in each (the hierarchy is a
        // tree): a second visit means a cycle or a shared child, either one refused.
        let mut visited = vec![false; document.nodes().len()];
        // Pushed in reverse so nodes pop, and merge, in document pre-order.
        let mut stack: Vec<(Node<'_>, Mat4)> =
            roots.into_iter().rev().map(|n| (n, IDENTITY)).collect();
        while let Some((node, parent)) = stack.pop() {
            match visited.get_mut(node.index()) {
                Some(seen) if !*seen => *seen = true,
                _ => {
                    return Err(IngestError::invalid(
                        name,
                        format!("node {}", node.index()),
                        "is reached twice; the node hierarchy must be a tree",
                    ));
                }
            }
            let world = mat_mul(&parent, &local_matrix(&node.transform()));
            if !world.iter().flatten().all(|v| v.is_finite()) {
                return Err(IngestError::invalid(
                    name,
                    format!("node {}", node.index()),
                    "its transform is not finite",
                ));
            }
            if let Some(mesh) = node.mesh() {
                for primitive in mesh.primitives() {
                    if let Some(part) = read_primitive(&primitive, mesh.index(), buffers, name)? {
                        merged.add(part, &world, name)?;
                    }
                }
            }
            let children: Vec<Node<'_>> = node.children().collect();
            stack.extend(children.into_iter().rev().map(|c| (c, world)));
        }
    }
    Ok(merged.into_mesh())
}

/// The mesh being assembled; normals are kept only while every part has them.
#[derive(Debug)]
struct Merged {
    mesh: Mesh,
    all_have_normals: bool,
}

impl Default for Merged {
    fn default() -> Self {
        Self {
            mesh: Mesh::default(),
            all_have_normals: true,
        }
    }
}

impl Merged {
    fn add(&mut self, part: Part, world: &Mat4, name: &Path) -> Result<()> {
        let base = self.mesh.positions.len();
        let total = base
            .checked_add(part.positions.len())
            .filter(|&t| u32::try_from(t).is_ok());
        let Some(_) = total else {
            return Err(IngestError::invalid(
                name,
                "meshes",
                "the merged scene has more vertices than u32 indices can address",
            ));
        };
        let base = base as u32;
        let transform = (*world != IDENTITY).then(|| PartTransform::new(world));
        let flip = transform.as_ref().is_some_and(|t| t.mirrors);
        match &transform {
            Some(t) => self
                .mesh
                .positions
                .extend(part.positions.iter().map(|p| t.point(p))),
            None => self.mesh.positions.extend(part.positions),
        }
        match (part.normals, self.all_have_normals) {
            (Some(normals), true) => match &transform {
                Some(t) => self
                    .mesh
                    .normals
                    .extend(normals.iter().map(|n| t.normal(n))),
                None => self.mesh.normals.extend(normals),
            },
            (None, _) => {
                self.all_have_normals = false;
                self.mesh.normals.clear();
            }
            (Some(_), false) => {}
        }
        self.mesh.triangles.extend(part.triangles.iter().map(|t| {
            let [a, b, c] = t.map(|v| v + base);
            // A mirroring transform turns front faces back; swapping two corners undoes it.
            if flip { [a, c, b] } else { [a, b, c] }
        }));
        Ok(())
    }

    fn into_mesh(mut self) -> Mesh {
        if !self.all_have_normals {
            self.mesh.normals.clear();
        }
        self.mesh
    }
}

/// A node's world matrix split for use: the matrix for points, the cofactor matrix
/// (the inverse-transpose up to a positive factor, once the determinant's sign is
/// folded in) for normals.
#[derive(Debug)]
struct PartTransform {
    matrix: Mat4,
    normal_matrix: [[f64; 3]; 3],
    mirrors: bool,
}

impl PartTransform {
    fn new(m: &Mat4) -> Self {
        // a[r][c]: the upper-left 3×3 in row-major order.
        let a = |r: usize, c: usize| m[c][r];
        let cof = |r: usize, c: usize| {
            let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
            let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
            a(r1, c1) * a(r2, c2) - a(r1, c2) * a(r2, c1)
        };
        let det = a(0, 0) * cof(0, 0) + a(0, 1) * cof(0, 1) + a(0, 2) * cof(0, 2);
        let sign = if det < 0.0 { -1.0 } else { 1.0 };
        let mut normal_matrix = [[0.0; 3]; 3];
        for (r, row) in normal_matrix.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = sign * cof(r, c);
            }
        }
        Self {
            matrix: *m,
            normal_matrix,
            mirrors: det < 0.0,
        }
    }

    fn point(&self, p: &[f32; 3]) -> [f32; 3] {
        let m = &self.matrix;
        let p = p.map(f64::from);
        std::array::from_fn(|r| (m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r]) as f32)
    }

    fn normal(&self, n: &[f32; 3]) -> [f32; 3] {
        let n = n.map(f64::from);
        let t: [f64; 3] =
            std::array::from_fn(|r| (0..3).map(|c| self.normal_matrix[r][c] * n[c]).sum());
        let len = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        // A degenerate (zero-scale) transform leaves no direction to keep.
        if len > 0.0 && len.is_finite() {
            t.map(|v| (v / len) as f32)
        } else {
            [0.0; 3]
        }
    }
}

fn local_matrix(transform: &Transform) -> Mat4 {
    match transform {
        Transform::Matrix { matrix } => matrix.map(|col| col.map(f64::from)),
        Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => trs_matrix(translation, rotation, scale),
    }
}

/// T · R · S in f64, the quaternion (x, y, z, w) normalised first.
fn trs_matrix(t: &[f32; 3], q: &[f32; 4], s: &[f32; 3]) -> Mat4 {
    let [x, y, z, w] = q.map(f64::from);
    let norm2 = x * x + y * y + z * z + w * w;
    let k = if norm2 > 0.0 { 2.0 / norm2 } else { 0.0 };
    let rot = [
        [
            1.0 - k * (y * y + z * z),
            k * (x * y + z * w),
            k * (x * z - y * w),
        ],
        [
            k * (x * y - z * w),
            1.0 - k * (x * x + z * z),
            k * (y * z + x * w),
        ],
        [
            k * (x * z + y * w),
            k * (y * z - x * w),
            1.0 - k * (x * x + y * y),
        ],
    ];
    let mut m = IDENTITY;
    for c in 0..3 {
        for r in 0..3 {
            m[c][r] = rot[c][r] * f64::from(s[c]);
        }
        m[3][c] = f64::from(t[c]);
    }
    m
}

fn mat_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    std::array::from_fn(|c| std::array::from_fn(|r| (0..4).map(|k| a[k][r] * b[c][k]).sum()))
}
