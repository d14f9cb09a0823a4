//! PLY meshes and point clouds: ascii and binary (little and big endian).
//!
//! Reading parses the header with ply-rs-bw and checks it before any payload is read
//! (vertex x/y/z are numbers, faces are integer lists, and the file is long enough to
//! hold every record the header declares, so a hostile count cannot make the reader
//! allocate more than the file could hold). Records are then read one at a time into a
//! small struct, so each refusal names its record ("face 12 vertex_indices").
//!
//! Vertex properties understood: `x y z` (any numeric type), optional `nx ny nz`, and
//! optional `red green blue` (or `diffuse_red …`; uchar as is, ushort scaled from 16
//! bits, float/double scaled from 0..1). Faces: a `vertex_indices` or `vertex_index`
//! list of any integer type; polygons with more than three corners are fan-triangulated.

use std::io::ErrorKind;
use std::path::Path;

use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult, PropertyType,
    ScalarType,
};
use twinvault_schema::{Mesh, PointCloud};

use super::checks::{check_cloud, check_mesh, read_file, write_file};
use crate::{IngestError, Result};

const VERTEX: &str = "vertex";
const FACE: &str = "face";
const FACE_LISTS: [&str; 2] = ["vertex_indices", "vertex_index"];
const AXES: [&str; 3] = ["x", "y", "z"];
const NORMALS: [&str; 3] = ["nx", "ny", "nz"];
const COLORS: [[&str; 2]; 3] = [
    ["red", "diffuse_red"],
    ["green", "diffuse_green"],
    ["blue", "diffuse_blue"],
];

/// Reads a PLY mesh (vertices and faces) from `path`.
pub fn read_ply_mesh(path: &Path) -> Result<Mesh> {
    read_ply_mesh_bytes(&read_file(path)?, path)
}

/// Reads a PLY mesh from bytes; `name` is the file named in errors.
pub fn read_ply_mesh_bytes(bytes: &[u8], name: &Path) -> Result<Mesh> {
    let ply = parse(bytes, name, true)?;
    let positions = mesh_positions(&ply.vertices, name)?;
    let normals = if ply.layout.has_normals {
        checked_normals(&ply.vertices, name)?
    } else {
        Vec::new()
    };
    let triangles = triangulate(&ply.faces, ply.vertices.len(), ply.layout.face_list, name)?;
    if triangles.is_empty() {
        return Err(IngestError::invalid(name, "element face", "has no faces"));
    }
    Ok(Mesh {
        positions,
        normals,
        triangles,
    })
}

/// Reads the vertices of a PLY file at `path` as a point cloud (faces, if any, are
/// not read).
pub fn read_ply_points(path: &Path) -> Result<PointCloud> {
    read_ply_points_bytes(&read_file(path)?, path)
}

/// Reads the vertices of PLY bytes as a point cloud; `name` is the file named in errors.
pub fn read_ply_points_bytes(bytes: &[u8], name: &Path) -> Result<PointCloud> {
    let ply = parse(bytes, name, false)?;
    let positions = point_positions(&ply.vertices, name)?;
    let normals = if ply.layout.has_normals {
        checked_normals(&ply.vertices, name)?
    } else {
        Vec::new()
    };
    let colors = if ply.layout.has_colors {
        ply.vertices.iter().map(|v| v.color).collect()
    } else {
        Vec::new()
    };
    Ok(PointCloud {
        positions,
        normals,
        colors,
    })
}

/// Writes `mesh` as PLY: binary little-endian when `binary`, else ascii. Vertices
/// are `float x y z` (and `nx ny nz` when the mesh has normals), faces a
/// `list uchar uint vertex_indices` of three corners.
pub fn write_ply_mesh(mesh: &Mesh, path: &Path, binary: bool) -> Result<()> {
    check_mesh(mesh, path)?;
    let has_normals = !mesh.normals.is_empty();
    let mut vertex_props = vec![("float", "x"), ("float", "y"), ("float", "z")];
    if has_normals {
        vertex_props.extend([("float", "nx"), ("float", "ny"), ("float", "nz")]);
    }
    let format = if binary {
        "binary_little_endian"
    } else {
        "ascii"
    };
    let header = header_text(
        format,
        mesh.positions.len(),
        &vertex_props,
        Some(mesh.triangles.len()),
    );
    let mut out = header.into_bytes();
    if binary {
        push_mesh_binary(&mut out, mesh);
    } else {
        out.extend_from_slice(mesh_ascii_body(mesh).as_bytes());
    }
    write_file(path, &out)
}

/// Writes `cloud` as binary little-endian PLY: x y z as double, then nx ny nz as
/// float and red green blue as uchar when the cloud has them.
pub fn write_ply_points(cloud: &PointCloud, path: &Path) -> Result<()> {
    check_cloud(cloud, path)?;
    let n = cloud.len();
    let has_normals = !cloud.normals.is_empty();
    let has_colors = !cloud.colors.is_empty();
    let mut vertex_props = vec![("double", "x"), ("double", "y"), ("double", "z")];
    if has_normals {
        vertex_props.extend([("float", "nx"), ("float", "ny"), ("float", "nz")]);
    }
    if has_colors {
        vertex_props.extend([("uchar", "red"), ("uchar", "green"), ("uchar", "blue")]);
    }
    let header = header_text("binary_little_endian", n, &vertex_props, None);
    let mut out = Vec::with_capacity(n * 39 + header.len());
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
    write_file(path, &out)
}

fn header_text(
    format: &str,
    vertices: usize,
    vertex_props: &[(&str, &str)],
    faces: Option<usize>,
) -> String {
    let mut h = format!("ply\nformat {format} 1.0\ncomment twinvault\nelement vertex {vertices}\n");
    for (ty, name) in vertex_props {
        h.push_str(&format!("property {ty} {name}\n"));
    }
    if let Some(faces) = faces {
        h.push_str(&format!(
            "element face {faces}\nproperty list uchar uint vertex_indices\n"
        ));
    }
    h.push_str("end_header\n");
    h
}

fn push_mesh_binary(out: &mut Vec<u8>, mesh: &Mesh) {
    for (i, p) in mesh.positions.iter().enumerate() {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(n) = mesh.normals.get(i) {
            for v in n {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for v in t {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// Ascii records; `{}` prints the shortest text that parses back to the same f32.
fn mesh_ascii_body(mesh: &Mesh) -> String {
    let mut s = String::with_capacity(mesh.positions.len() * 40 + mesh.triangles.len() * 20);
    for (i, p) in mesh.positions.iter().enumerate() {
        s.push_str(&format!("{} {} {}", p[0], p[1], p[2]));
        if let Some(n) = mesh.normals.get(i) {
            s.push_str(&format!(" {} {} {}", n[0], n[1], n[2]));
        }
        s.push('\n');
    }
    for t in &mesh.triangles {
        s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
    }
    s
}

// ---------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------

/// One PLY record, vertex or face: only the properties twinvault reads are kept.
#[derive(Debug, Default)]
struct Record {
    position: [f64; 3],
    normal: [f32; 3],
    color: [u8; 3],
    indices: Vec<i64>,
}

impl PropertyAccess for Record {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if let Some(k) = AXES.iter().position(|&a| a == name) {
            return store(scalar_f64(&property), |v| self.position[k] = v);
        }
        if let Some(k) = NORMALS.iter().position(|&a| a == name) {
            return store(scalar_f64(&property), |v| self.normal[k] = v as f32);
        }
        if let Some(k) = COLORS.iter().position(|names| names.contains(&name)) {
            return store(color_u8(&property), |v| self.color[k] = v);
        }
        if FACE_LISTS.contains(&name) {
            return store(int_list(property), |v| self.indices = v);
        }
        PropertyAccessResult::Ignored
    }
}

/// Stores a value of a usable type; any other is ignored, not refused: the header
/// checks already refused wrong types where they matter (the vertex coordinates, the
/// face lists of a mesh), and elsewhere (faces of a file read as points) they do not.
fn store<T>(value: Option<T>, set: impl FnOnce(T)) -> PropertyAccessResult {
    match value {
        Some(v) => {
            set(v);
            PropertyAccessResult::Set
        }
        None => PropertyAccessResult::Ignored,
    }
}

fn scalar_f64(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v.into(),
        Property::UChar(v) => v.into(),
        Property::Short(v) => v.into(),
        Property::UShort(v) => v.into(),
        Property::Int(v) => v.into(),
        Property::UInt(v) => v.into(),
        Property::Float(v) => v.into(),
        Property::Double(v) => v,
        _ => return None,
    })
}

/// A colour channel as 8 bits: 16-bit values rounded down from 0..65535, floats
/// scaled from 0..1, anything else clamped.
fn color_u8(p: &Property) -> Option<u8> {
    let clamp = |v: f64| v.clamp(0.0, 255.0).round() as u8;
    Some(match *p {
        Property::UChar(v) => v,
        Property::UShort(v) => ((u32::from(v) + 128) / 257) as u8,
        Property::Float(v) => clamp(f64::from(v) * 255.0),
        Property::Double(v) => clamp(v * 255.0),
        _ => clamp(scalar_f64(p)?),
    })
}

fn int_list(p: Property) -> Option<Vec<i64>> {
    fn widen<T: Into<i64>>(v: Vec<T>) -> Vec<i64> {
        v.into_iter().map(Into::into).collect()
    }
    Some(match p {
        Property::ListChar(v) => widen(v),
        Property::ListUChar(v) => widen(v),
        Property::ListShort(v) => widen(v),
        Property::ListUShort(v) => widen(v),
        Property::ListInt(v) => widen(v),
        Property::ListUInt(v) => widen(v),
        _ => return None,
    })
}

/// What the header says the vertices and faces carry.
#[derive(Debug)]
struct Layout {
    has_normals: bool,
    has_colors: bool,
    /// The name of the face index list, when faces are read.
    face_list: &'static str,
}

/// The records twinvault reads from one PLY file.
#[derive(Debug)]
struct ParsedPly {
    layout: Layout,
    vertices: Vec<Record>,
    faces: Vec<Record>,
}

fn parse(bytes: &[u8], name: &Path, want_faces: bool) -> Result<ParsedPly> {
    if !bytes.starts_with(b"ply\n") && !bytes.starts_with(b"ply\r\n") {
        return Err(IngestError::invalid(
            name,
            "header: magic",
            "does not start with a 'ply' line; this is not a PLY file",
        ));
    }
    let parser = Parser::<Record>::new();
    let mut reader = Reader::new(bytes);
    let header = parser
        .read_header(&mut reader)
        .map_err(|e| IngestError::invalid(name, "header", one_line(&e.to_string())))?;
    let mut body: &[u8] = reader.into_inner();
    let layout = check_header(&header, name, want_faces)?;
    let wanted: &[&str] = if want_faces {
        &[VERTEX, FACE]
    } else {
        &[VERTEX]
    };
    check_counts_fit(&header, wanted, body.len(), name)?;

    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for def in header
        .elements
        .values()
        .take(last_wanted(&header, wanted) + 1)
    {
        let records = read_element(&parser, &mut body, def, header.encoding, name)?;
        match def.name.as_str() {
            VERTEX => vertices = records,
            FACE if want_faces => faces = records,
            _ => {}
        }
    }
    Ok(ParsedPly {
        layout,
        vertices,
        faces,
    })
}

/// The header position of the last element twinvault reads; elements after it are
/// never read (nor checked).
fn last_wanted(header: &Header, wanted: &[&str]) -> usize {
    wanted
        .iter()
        .filter_map(|w| header.elements.get_index_of(*w))
        .max()
        .unwrap_or(0)
}

fn check_header(header: &Header, name: &Path, want_faces: bool) -> Result<Layout> {
    let vertex = header
        .elements
        .get(VERTEX)
        .ok_or_else(|| IngestError::invalid(name, "header: element vertex", "is missing"))?;
    for axis in AXES {
        match vertex.properties.get(axis).map(|p| &p.data_type) {
            None => {
                return Err(IngestError::invalid(
                    name,
                    "header: element vertex",
                    format!("has no property {axis}"),
                ));
            }
            Some(PropertyType::List(..)) => {
                return Err(IngestError::invalid(
                    name,
                    format!("header: element vertex property {axis}"),
                    "is a list; a coordinate must be a number",
                ));
            }
            Some(PropertyType::Scalar(_)) => {}
        }
    }
    let is_scalar = |n: &str| {
        matches!(
            vertex.properties.get(n).map(|p| &p.data_type),
            Some(PropertyType::Scalar(_))
        )
    };
    let has_normals = NORMALS.iter().all(|n| is_scalar(n));
    let has_colors = COLORS
        .iter()
        .all(|names| names.iter().any(|n| is_scalar(n)));
    let face_list = if want_faces {
        check_face_header(header, name)?
    } else {
        FACE_LISTS[0]
    };
    Ok(Layout {
        has_normals,
        has_colors,
        face_list,
    })
}

fn check_face_header(header: &Header, name: &Path) -> Result<&'static str> {
    let face = header.elements.get(FACE).ok_or_else(|| {
        IngestError::invalid(
            name,
            "header: element face",
            "is missing; a mesh needs faces (read the file as a point cloud instead)",
        )
    })?;
    let Some((list, def)) = FACE_LISTS
        .iter()
        .find_map(|&l| face.properties.get(l).map(|d| (l, d)))
    else {
        return Err(IngestError::invalid(
            name,
            "header: element face",
            "has no vertex_indices (or vertex_index) list",
        ));
    };
    match &def.data_type {
        PropertyType::List(_, item) if is_integer(item) => Ok(list),
        other => Err(IngestError::invalid(
            name,
            format!("header: element face property {list}"),
            format!("must be a list of integers, not {other:?}"),
        )),
    }
}

fn is_integer(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// The fewest bytes one record of `def` can take: binary scalars at their size and
/// lists at their count's size (an empty list); ascii a digit and a separator per
/// property. Never zero, so a record count can never exceed the file's length.
fn min_record_bytes(def: &ElementDef, encoding: Encoding) -> usize {
    let bytes: usize = match encoding {
        Encoding::Ascii => 2 * def.properties.len(),
        Encoding::BinaryBigEndian | Encoding::BinaryLittleEndian => def
            .properties
            .values()
            .map(|p| match &p.data_type {
                PropertyType::Scalar(t) | PropertyType::List(t, _) => scalar_size(t),
            })
            .sum(),
    };
    bytes.max(1)
}

/// Refuses a header whose element counts, up to the last element read, need more
/// bytes than follow the header: checked before reading so nothing is allocated for
/// records that cannot be there.
fn check_counts_fit(header: &Header, wanted: &[&str], available: usize, name: &Path) -> Result<()> {
    let mut needed: usize = 0;
    for def in header
        .elements
        .values()
        .take(last_wanted(header, wanted) + 1)
    {
        let bytes = def
            .count
            .checked_mul(min_record_bytes(def, header.encoding))
            .and_then(|b| b.checked_add(needed));
        // An ascii file may lack its final newline.
        let slack = usize::from(header.encoding == Encoding::Ascii);
        match bytes {
            Some(b) if b <= available.saturating_add(slack) => needed = b,
            _ => {
                return Err(IngestError::invalid(
                    name,
                    format!("header: element {}", def.name),
                    format!(
                        "declares {} records, more than the {available} bytes after the header can hold",
                        def.count
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn read_element(
    parser: &Parser<Record>,
    body: &mut &[u8],
    def: &ElementDef,
    encoding: Encoding,
    name: &Path,
) -> Result<Vec<Record>> {
    // The count was checked against the file's length, so this cannot be absurd.
    let mut records = Vec::with_capacity(def.count);
    for i in 0..def.count {
        let record = read_record(parser, body, def, encoding)
            .map_err(|reason| IngestError::invalid(name, format!("{} {i}", def.name), reason))?;
        records.push(record);
    }
    Ok(records)
}

fn read_record(
    parser: &Parser<Record>,
    body: &mut &[u8],
    def: &ElementDef,
    encoding: Encoding,
) -> std::result::Result<Record, String> {
    match encoding {
        Encoding::Ascii => {
            let line = take_line(body);
            if line.is_empty() {
                return Err("the file ends before this record (truncated)".into());
            }
            let text = std::str::from_utf8(line).map_err(|_| "is not UTF-8 text".to_string())?;
            parser.read_ascii_element(text, def).map_err(describe)
        }
        Encoding::BinaryLittleEndian => parser
            .read_little_endian_element(body, def)
            .map_err(describe),
        Encoding::BinaryBigEndian => parser.read_big_endian_element(body, def).map_err(describe),
    }
}

/// Splits the next line (with its line break) off `body`.
fn take_line<'a>(body: &mut &'a [u8]) -> &'a [u8] {
    let end = body
        .iter()
        .position(|&b| b == b'\n')
        .map_or(body.len(), |i| i + 1);
    let (line, rest) = body.split_at(end);
    *body = rest;
    line
}

fn describe(e: ParseError) -> String {
    if e.kind() == ErrorKind::UnexpectedEof {
        "the file ends inside this record (truncated)".into()
    } else {
        one_line(&e.to_string())
    }
}

/// The parser's messages span lines; one line reads better in an error.
fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn check_finite(v: f64, name: &Path, vertex: usize, prop: &str) -> Result<()> {
    if v.is_finite() {
        return Ok(());
    }
    let what = if v.is_nan() { "is NaN" } else { "is infinite" };
    Err(IngestError::invalid(
        name,
        format!("vertex {vertex} {prop}"),
        what,
    ))
}

fn point_positions(vertices: &[Record], name: &Path) -> Result<Vec<[f64; 3]>> {
    for (i, v) in vertices.iter().enumerate() {
        for (k, axis) in AXES.iter().enumerate() {
            check_finite(v.position[k], name, i, axis)?;
        }
    }
    Ok(vertices.iter().map(|v| v.position).collect())
}

fn mesh_positions(vertices: &[Record], name: &Path) -> Result<Vec<[f32; 3]>> {
    let mut out = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let mut p = [0f32; 3];
        for (k, axis) in AXES.iter().enumerate() {
            check_finite(v.position[k], name, i, axis)?;
            p[k] = v.position[k] as f32;
            if !p[k].is_finite() {
                return Err(IngestError::invalid(
                    name,
                    format!("vertex {i} {axis}"),
                    format!("{} does not fit a 32-bit float", v.position[k]),
                ));
            }
        }
        out.push(p);
    }
    Ok(out)
}

fn checked_normals(vertices: &[Record], name: &Path) -> Result<Vec<[f32; 3]>> {
    for (i, v) in vertices.iter().enumerate() {
        for (k, prop) in NORMALS.iter().enumerate() {
            check_finite(f64::from(v.normal[k]), name, i, prop)?;
        }
    }
    Ok(vertices.iter().map(|v| v.normal).collect())
}

/// Faces as triangles, polygons fanned from their first corner; every index checked.
fn triangulate(
    faces: &[Record],
    vertex_count: usize,
    list: &str,
    name: &Path,
) -> Result<Vec<[u32; 3]>> {
    let mut triangles = Vec::with_capacity(faces.len());
    for (i, face) in faces.iter().enumerate() {
        let field = || format!("face {i} {list}");
        if face.indices.len() < 3 {
            return Err(IngestError::invalid(
                name,
                field(),
                format!(
                    "has {} vertices; a face needs at least 3",
                    face.indices.len()
                ),
            ));
        }
        let mut corners = Vec::with_capacity(face.indices.len());
        for &index in &face.indices {
            match u32::try_from(index) {
                Ok(v) if (v as usize) < vertex_count => corners.push(v),
                _ => {
                    return Err(IngestError::invalid(
                        name,
                        field(),
                        format!(
                            "index {index} is out of range (the file has {vertex_count} vertices)"
                        ),
                    ));
                }
            }
        }
        for k in 1..corners.len() - 1 {
            triangles.push([corners[0], corners[k], corners[k + 1]]);
        }
    }
    Ok(triangles)
}
