//! LAS 1.0–1.4 point clouds (uncompressed; LAZ is refused).
//!
//! Reading goes through the las crate, which applies each axis's scale and offset and
//! hands back world coordinates in f64. Its header reader trusts the point count and
//! the extended-VLR length (an absurd one overflows or allocates without bound), so
//! those are checked against the file's length here first; points are then read in
//! chunks. Colours come back as 8 bits: LAS stores 16, but many writers put 8-bit
//! values in them, so a cloud whose channels never exceed 255 is taken as is.
//!
//! Writing picks, per axis, an offset at the cloud's minimum (whole metres) and a
//! 0.1 mm scale (coarser only when the extent would overflow the i32 raw values), so
//! UTM-sized coordinates keep their precision; colours are widened `v * 257`.
//! Normals are not written: LAS has no standard field for them.

use std::fs::File;
use std::io::{BufReader, Cursor, Read, Seek, SeekFrom};
use std::path::Path;

use las::point::Format;
use las::{Builder, Color, Point, PointDataBuilder, Transform, Vector, Writer};
use twinvault_schema::PointCloud;

use super::checks::{check_cloud, write_file};
use crate::{IngestError, Result};

/// Points read per chunk: bounds the reader's buffer whatever the file's size.
const CHUNK_POINTS: u64 = 65_536;
/// Raw header offsets (LAS 1.4 R15, table 3).
const VERSION_AT: usize = 24;
const OFFSET_TO_POINTS_AT: usize = 96;
const RECORD_LENGTH_AT: usize = 105;
const LEGACY_COUNT_AT: usize = 107;
const EVLR_START_AT: usize = 235;
const EVLR_COUNT_AT: usize = 243;
const COUNT_AT: usize = 247;
/// The longest header these offsets reach into (1.4).
const HEADER_PREFIX: usize = 375;
/// An extended VLR's header: its data length is the u64 at byte 20.
const EVLR_HEADER_LEN: u64 = 60;
const FINEST_SCALE: f64 = 1e-4;

/// Reads a LAS file as a point cloud in world coordinates.
pub fn read_las(path: &Path) -> Result<PointCloud> {
    let file = File::open(path).map_err(|e| IngestError::io(path, e))?;
    let len = file.metadata().map_err(|e| IngestError::io(path, e))?.len();
    read_from(BufReader::new(file), len, path)
}

/// Reads LAS bytes as a point cloud; `name` is the file named in errors.
pub fn read_las_bytes(bytes: &[u8], name: &Path) -> Result<PointCloud> {
    // The las reader owns its source ('static), hence the copy.
    read_from(Cursor::new(bytes.to_vec()), bytes.len() as u64, name)
}

/// Writes `cloud` as LAS 1.2: point format 2 (with RGB) when the cloud has colours,
/// else format 0.
pub fn write_las(cloud: &PointCloud, path: &Path) -> Result<()> {
    check_cloud(cloud, path)?;
    let header = las_header(cloud, path)?;
    let refuse = |e: las::Error| IngestError::invalid(path, "points", e.to_string());
    // Into memory first: a Writer dropped unclosed (on an error path) closes itself
    // and panics if that fails, which an in-memory cursor cannot.
    let mut writer = Writer::new(Cursor::new(Vec::new()), header).map_err(refuse)?;
    for (i, p) in cloud.positions.iter().enumerate() {
        let color = cloud
            .colors
            .get(i)
            .map(|c| Color::new(widen(c[0]), widen(c[1]), widen(c[2])));
        let point = Point {
            x: p[0],
            y: p[1],
            z: p[2],
            color,
            ..Point::default()
        };
        writer
            .write_point(point)
            .map_err(|e| IngestError::invalid(path, format!("point {i}"), e.to_string()))?;
    }
    writer.close().map_err(refuse)?;
    let bytes = writer.into_inner().map_err(refuse)?.into_inner();
    write_file(path, &bytes)
}

/// 8 → 16 bits so that 255 becomes 65535 and `narrow` gives every value back.
fn widen(v: u8) -> u16 {
    u16::from(v) * 257
}

/// 16 → 8 bits, rounding: exact inverse of `widen`.
fn narrow(v: u16) -> u8 {
    ((u32::from(v) + 128) / 257) as u8
}

fn las_header(cloud: &PointCloud, path: &Path) -> Result<las::Header> {
    let refuse = |e: las::Error| IngestError::invalid(path, "header", e.to_string());
    let mut builder = Builder::from((1, 2));
    builder.point_format =
        Format::new(if cloud.colors.is_empty() { 0 } else { 2 }).map_err(refuse)?;
    builder.generating_software = "twinvault".into();
    builder.transforms = Vector {
        x: axis_transform(cloud, 0),
        y: axis_transform(cloud, 1),
        z: axis_transform(cloud, 2),
    };
    builder.into_header().map_err(refuse)
}

/// Offset at the axis's minimum (floored to a metre, for readable headers) and the
/// finest power-of-ten scale whose raw values fit an i32 over the axis's extent.
fn axis_transform(cloud: &PointCloud, axis: usize) -> Transform {
    let values = cloud.positions.iter().map(|p| p[axis]);
    let min = values.clone().fold(f64::INFINITY, f64::min);
    let max = values.fold(f64::NEG_INFINITY, f64::max);
    if !min.is_finite() {
        return Transform {
            scale: FINEST_SCALE,
            offset: 0.0,
        };
    }
    let offset = min.floor();
    let mut scale = FINEST_SCALE;
    // A margin below i32::MAX keeps rounding at the far end inside the range.
    while (max - offset) / scale > f64::from(i32::MAX) * 0.999 {
        scale *= 10.0;
    }
    Transform { scale, offset }
}

// ---------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------

fn read_from<R>(mut source: R, file_len: u64, name: &Path) -> Result<PointCloud>
where
    R: Read + Seek + Send + Sync + 'static,
{
    check_raw_header(&mut source, file_len, name)?;
    let mut reader = las::Reader::new(source).map_err(|e| refuse_header(e, name))?;
    let mut data = PointDataBuilder::new().for_header(reader.header()).build();
    let mut positions = Vec::new();
    let mut colors16 = Vec::new();
    loop {
        let n = reader.fill_points(CHUNK_POINTS, &mut data).map_err(|e| {
            IngestError::invalid(
                name,
                format!("points from {}", positions.len()),
                e.to_string(),
            )
        })?;
        if n == 0 {
            break;
        }
        let xyz = data.x().zip(data.y()).zip(data.z());
        positions.extend(xyz.map(|((x, y), z)| [x, y, z]));
        if let Some(rgb) = data.rgb() {
            colors16.extend(rgb.map(|(r, g, b)| [r, g, b]));
        }
    }
    let colors = eight_bit_colors(&colors16);
    if let Some(i) = positions
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(IngestError::invalid(
            name,
            format!("point {i}"),
            "position is not finite (check the header's scale and offset)",
        ));
    }
    Ok(PointCloud {
        positions,
        normals: Vec::new(),
        colors,
    })
}

/// A cloud whose channels never exceed 255 was written with 8-bit values; any
/// other is 16-bit and is narrowed.
fn eight_bit_colors(colors16: &[[u16; 3]]) -> Vec<[u8; 3]> {
    let max = colors16.iter().flatten().copied().max().unwrap_or(0);
    if max <= 255 {
        colors16.iter().map(|c| c.map(|v| v as u8)).collect()
    } else {
        colors16.iter().map(|c| c.map(narrow)).collect()
    }
}

fn refuse_header(e: las::Error, name: &Path) -> IngestError {
    let field = match e {
        las::Error::LaszipNotEnabled => "header: point format",
        _ => "header",
    };
    let reason = match e {
        las::Error::LaszipNotEnabled => "is compressed (LAZ); only uncompressed LAS is read".into(),
        other => other.to_string(),
    };
    IngestError::invalid(name, field, reason)
}

fn le_u16(b: &[u8], at: usize) -> Option<u64> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?).into())
}

fn le_u32(b: &[u8], at: usize) -> Option<u64> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?).into())
}

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?).into()
}

/// Refuses what the las crate would trust: a file that is not LAS, point records
/// that run past the end of the file, an extended VLR longer than the file. Leaves
/// `source` at its start.
fn check_raw_header<R: Read + Seek>(source: &mut R, file_len: u64, name: &Path) -> Result<()> {
    let io = |e: std::io::Error| IngestError::io(name, e);
    let mut head = Vec::with_capacity(HEADER_PREFIX);
    source
        .by_ref()
        .take(HEADER_PREFIX as u64)
        .read_to_end(&mut head)
        .map_err(io)?;
    if !head.starts_with(b"LASF") {
        return Err(IngestError::invalid(
            name,
            "header: file signature",
            "is not 'LASF'; this is not a LAS file",
        ));
    }
    let truncated = || IngestError::invalid(name, "header", "the file ends inside the header");
    let (major, minor) = match head.get(VERSION_AT..VERSION_AT + 2) {
        Some(&[major, minor]) => (major, minor),
        _ => return Err(truncated()),
    };
    let offset = le_u32(&head, OFFSET_TO_POINTS_AT).ok_or_else(truncated)?;
    let record_len = le_u16(&head, RECORD_LENGTH_AT).ok_or_else(truncated)?;
    let mut count = le_u32(&head, LEGACY_COUNT_AT).ok_or_else(truncated)?;
    let is_14 = (major, minor) >= (1, 4);
    if is_14 && count == 0 {
        count = le_u64(&head, COUNT_AT).ok_or_else(truncated)?;
    }
    let end = count
        .checked_mul(record_len)
        .and_then(|b| b.checked_add(offset));
    if end.is_none_or(|end| end > file_len) {
        return Err(IngestError::invalid(
            name,
            "header: number of point records",
            format!(
                "{count} records of {record_len} bytes from byte {offset} do not fit the file's {file_len} bytes"
            ),
        ));
    }
    if is_14 {
        check_first_evlr(source, &head, file_len, name)?;
    }
    source.seek(SeekFrom::Start(0)).map_err(io)?;
    Ok(())
}

fn check_first_evlr<R: Read + Seek>(
    source: &mut R,
    head: &[u8],
    file_len: u64,
    name: &Path,
) -> Result<()> {
    let (Some(start), Some(n)) = (le_u64(head, EVLR_START_AT), le_u32(head, EVLR_COUNT_AT)) else {
        return Err(IngestError::invalid(
            name,
            "header",
            "the file ends inside the header",
        ));
    };
    if start == 0 || n == 0 {
        return Ok(());
    }
    let refuse = |reason: String| IngestError::invalid(name, "header: start of first EVLR", reason);
    if start
        .checked_add(EVLR_HEADER_LEN)
        .is_none_or(|e| e > file_len)
    {
        return Err(refuse(format!(
            "is byte {start}, but the file has only {file_len} bytes"
        )));
    }
    let io = |e: std::io::Error| IngestError::io(name, e);
    let mut evlr = [0u8; EVLR_HEADER_LEN as usize];
    source.seek(SeekFrom::Start(start)).map_err(io)?;
    source.read_exact(&mut evlr).map_err(io)?;
    let length = le_u64(&evlr, 20).unwrap_or(u64::MAX);
    if length > file_len - start - EVLR_HEADER_LEN {
        return Err(refuse(format!(
            "its record declares {length} bytes, more than the file holds after byte {start}"
        )));
    }
    Ok(())
}
