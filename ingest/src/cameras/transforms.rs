//! `transforms.json` as nerfstudio, instant-ngp and the Blender NeRF data write it:
//! shared or per-frame intrinsics (`fl_x`, `fl_y`, `cx`, `cy`, `w`, `h`, or
//! `camera_angle_x`), OPENCV distortion `k1 k2 p1 p2`, frames with `file_path`
//! (with or without an extension) and a camera-to-world `transform_matrix` in the
//! OpenGL convention. A `transforms_prior.json` beside it supplies pose priors.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};
use twinvault_schema::camera::{Matrix4, check_rigid, opencv_to_opengl, opengl_to_opencv};
use twinvault_schema::record::Intrinsics;

use super::{CameraFrame, CameraSet};
use crate::{IngestError, Result};

/// Camera models this reader accepts; others are refused rather than misread.
const MODELS: [&str; 3] = ["OPENCV", "PINHOLE", "SIMPLE_PINHOLE"];
const EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// Python's `json` writes NaN and infinities as bare words, which JSON forbids;
/// quoting them lets the pose check name them instead of a parse error.
fn quote_non_finite(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_string = false;
    let mut escaped = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if in_string {
            in_string = c != '"' || escaped;
            escaped = c == '\\' && !escaped;
        } else if c == '"' {
            in_string = true;
        } else if let Some(word) = ["-Infinity", "Infinity", "NaN"]
            .iter()
            .find(|w| rest.starts_with(**w))
        {
            out.push('"');
            out.push_str(word);
            out.push('"');
            rest = &rest[word.len()..];
            continue;
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out
}

fn load(path: &Path) -> Result<Map<String, Value>> {
    let text = std::fs::read_to_string(path).map_err(|e| IngestError::io(path, e))?;
    parse_document(path, &text)
}

fn parse_document(path: &Path, text: &str) -> Result<Map<String, Value>> {
    match serde_json::from_str::<Value>(&quote_non_finite(text)) {
        Ok(Value::Object(map)) => Ok(map),
        Ok(_) => Err(IngestError::invalid(
            path,
            "document",
            "is not a JSON object",
        )),
        Err(e) => Err(IngestError::invalid(
            path,
            "document",
            format!("not valid JSON: {e}"),
        )),
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) if s == "NaN" => Some(f64::NAN),
        Value::String(s) if s == "Infinity" => Some(f64::INFINITY),
        Value::String(s) if s == "-Infinity" => Some(f64::NEG_INFINITY),
        _ => None,
    }
}

/// A frame's value of `key`, falling back to the file's shared one.
fn lookup<'a>(
    frame: &'a Map<String, Value>,
    shared: &'a Map<String, Value>,
    key: &str,
) -> Option<&'a Value> {
    frame.get(key).or_else(|| shared.get(key))
}

struct Ctx<'a> {
    file: &'a Path,
    field: String,
}

impl Ctx<'_> {
    fn bad(&self, what: &str, reason: impl Into<String>) -> IngestError {
        IngestError::invalid(self.file, format!("{}.{what}", self.field), reason)
    }

    fn optional_number(&self, v: Option<&Value>, what: &str) -> Result<Option<f64>> {
        match v {
            None | Some(Value::Null) => Ok(None),
            Some(v) => match number(v) {
                Some(x) if x.is_finite() => Ok(Some(x)),
                Some(x) => Err(self.bad(what, format!("is {x}"))),
                None => Err(self.bad(what, format!("is not a number: {v}"))),
            },
        }
    }

    fn matrix(&self, v: Option<&Value>) -> Result<Matrix4> {
        let rows = v
            .and_then(Value::as_array)
            .ok_or_else(|| self.bad("transform_matrix", "is missing or not a list of rows"))?;
        if !(rows.len() == 4 || rows.len() == 3) {
            return Err(self.bad(
                "transform_matrix",
                format!("has {} rows, expected 4", rows.len()),
            ));
        }
        let mut m = [
            [0.0, 0.0, 0.0, 0.0],
            [0.0; 4],
            [0.0; 4],
            [0.0, 0.0, 0.0, 1.0],
        ];
        for (r, row) in rows.iter().enumerate() {
            let cells = row
                .as_array()
                .filter(|c| c.len() == 4)
                .ok_or_else(|| self.bad("transform_matrix", format!("row {r} is not 4 numbers")))?;
            for (c, cell) in cells.iter().enumerate() {
                m[r][c] = number(cell).ok_or_else(|| {
                    self.bad(
                        "transform_matrix",
                        format!("[{r}][{c}] is not a number: {cell}"),
                    )
                })?;
            }
        }
        check_rigid(&m).map_err(|reason| self.bad("transform_matrix", reason))?;
        Ok(opengl_to_opencv(&m))
    }
}

/// The image a `file_path` names, relative to the JSON's folder; the Blender form
/// leaves the extension off.
fn resolve_image(dir: &Path, file_path: &str) -> Option<PathBuf> {
    let direct = dir.join(file_path);
    if direct.is_file() {
        return Some(direct);
    }
    EXTENSIONS
        .iter()
        .map(|ext| dir.join(format!("{file_path}.{ext}")))
        .find(|p| p.is_file())
}

fn frames_of<'a>(file: &Path, doc: &'a Map<String, Value>) -> Result<&'a Vec<Value>> {
    let frames = doc
        .get("frames")
        .and_then(Value::as_array)
        .ok_or_else(|| IngestError::invalid(file, "frames", "is missing or not a list"))?;
    if frames.is_empty() {
        return Err(IngestError::invalid(
            file,
            "frames",
            "is empty: an epoch needs at least one image",
        ));
    }
    Ok(frames)
}

fn file_path_of<'a>(ctx: &Ctx<'_>, frame: &'a Map<String, Value>) -> Result<&'a str> {
    frame
        .get("file_path")
        .and_then(Value::as_str)
        .ok_or_else(|| ctx.bad("file_path", "is missing or not a string"))
}

/// Reads `path` and, when present, the `transforms_prior.json` beside it.
pub fn read(path: &Path) -> Result<CameraSet> {
    read_document(path, load(path)?)
}

/// Reads `text` as the `transforms.json` at `path` (images and a prior are looked
/// up beside `path`); for fuzzing and for callers that hold the text already.
pub fn read_str(text: &str, path: &Path) -> Result<CameraSet> {
    read_document(path, parse_document(path, text)?)
}

fn read_document(path: &Path, doc: Map<String, Value>) -> Result<CameraSet> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let prior_path = dir.join("transforms_prior.json");
    let prior = if prior_path.is_file() && prior_path != path {
        let prior_doc = load(&prior_path)?;
        let mut poses = std::collections::HashMap::new();
        for (i, f) in frames_of(&prior_path, &prior_doc)?.iter().enumerate() {
            let ctx = Ctx {
                file: &prior_path,
                field: format!("frames[{i}]"),
            };
            let f = f
                .as_object()
                .ok_or_else(|| ctx.bad("", "is not an object"))?;
            poses.insert(
                file_path_of(&ctx, f)?.to_string(),
                ctx.matrix(f.get("transform_matrix"))?,
            );
        }
        Some((prior_path, poses))
    } else {
        None
    };

    let mut frames = Vec::new();
    for (i, f) in frames_of(path, &doc)?.iter().enumerate() {
        let ctx = Ctx {
            file: path,
            field: format!("frames[{i}]"),
        };
        let f = f
            .as_object()
            .ok_or_else(|| ctx.bad("", "is not an object"))?;
        let file_path = file_path_of(&ctx, f)?;
        let model = lookup(f, &doc, "camera_model")
            .and_then(Value::as_str)
            .unwrap_or("PINHOLE");
        if !MODELS.contains(&model) {
            return Err(ctx.bad(
                "camera_model",
                format!("{model:?} is not one of {MODELS:?}"),
            ));
        }
        let n = |key: &str| ctx.optional_number(lookup(f, &doc, key), key);
        let size = |key: &str| -> Result<u32> {
            match n(key)? {
                None => Ok(0),
                Some(v) if v >= 1.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX) => Ok(v as u32),
                Some(v) => {
                    Err(ctx.bad(key, format!("{v} is not a positive whole number of pixels")))
                }
            }
        };
        let intrinsics = Intrinsics {
            width: size("w")?,
            height: size("h")?,
            fx: n("fl_x")?.unwrap_or(0.0),
            fy: n("fl_y")?.unwrap_or(0.0),
            cx: n("cx")?.unwrap_or(0.0),
            cy: n("cy")?.unwrap_or(0.0),
            k1: n("k1")?.unwrap_or(0.0),
            k2: n("k2")?.unwrap_or(0.0),
            p1: n("p1")?.unwrap_or(0.0),
            p2: n("p2")?.unwrap_or(0.0),
        };
        let main_pose = ctx.matrix(f.get("transform_matrix"))?;
        // The image is looked up last: every field of the frame is checked first.
        let image_path = resolve_image(dir, file_path).ok_or_else(|| {
            ctx.bad(
                "file_path",
                format!("{file_path:?}: no such image beside {}", path.display()),
            )
        })?;
        let (pose, reference_pose) = match &prior {
            Some((prior_path, poses)) => {
                let p = poses.get(file_path).ok_or_else(|| {
                    IngestError::invalid(
                        prior_path,
                        "frames",
                        format!("has no frame with file_path {file_path:?}"),
                    )
                })?;
                (*p, Some(main_pose))
            }
            None => (main_pose, None),
        };
        let file_name = image_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        frames.push(CameraFrame {
            image_path,
            file_name,
            intrinsics,
            angle_x: n("camera_angle_x")?,
            angle_y: n("camera_angle_y")?,
            pose,
            reference_pose,
            described_in: path.to_path_buf(),
            field: ctx.field.clone(),
        });
    }
    Ok(CameraSet {
        format: "transforms.json",
        frames,
        points: None,
    })
}

/// Writes `frames` as a nerfstudio `transforms.json` (per-frame OPENCV intrinsics,
/// OpenGL camera-to-world), naming each image `images/<file_name>`; with
/// `reference` the reference poses are written where a frame has one.
pub fn write(frames: &[CameraFrame], path: &Path, reference: bool) -> Result<()> {
    let frames: Vec<Map<String, Value>> = frames
        .iter()
        .map(|f| {
            let pose = match (reference, f.reference_pose) {
                (true, Some(p)) => p,
                _ => f.pose,
            };
            frame_json(&f.file_name, &f.intrinsics, &pose)
        })
        .collect();
    write_document(path, frames, Map::new())
}

/// One frame as [`write`] writes it: image `images/<file_name>`, OPENCV
/// intrinsics `k`, and `c2w` (OpenCV axes) as an OpenGL `transform_matrix`.
pub fn frame_json(file_name: &str, k: &Intrinsics, c2w: &Matrix4) -> Map<String, Value> {
    use serde_json::json;
    [
        ("file_path", json!(format!("images/{file_name}"))),
        ("camera_model", json!("OPENCV")),
        ("w", json!(k.width)),
        ("h", json!(k.height)),
        ("fl_x", json!(k.fx)),
        ("fl_y", json!(k.fy)),
        ("cx", json!(k.cx)),
        ("cy", json!(k.cy)),
        ("k1", json!(k.k1)),
        ("k2", json!(k.k2)),
        ("p1", json!(k.p1)),
        ("p2", json!(k.p2)),
        ("transform_matrix", json!(opencv_to_opengl(c2w))),
    ]
    .into_iter()
    .map(|(key, value)| (key.to_string(), value))
    .collect()
}

/// Writes a `transforms.json` of `frames` (see [`frame_json`]) with the
/// document-level keys of `extra`, pretty-printed.
pub fn write_document(
    path: &Path,
    frames: Vec<Map<String, Value>>,
    mut extra: Map<String, Value>,
) -> Result<()> {
    extra.insert(
        "frames".into(),
        Value::Array(frames.into_iter().map(Value::Object).collect()),
    );
    let text = serde_json::to_string_pretty(&Value::Object(extra))
        .map_err(|e| IngestError::invalid(path, "document", e.to_string()))?;
    std::fs::write(path, text).map_err(|e| IngestError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bare_nan_and_infinity_are_quoted_outside_strings_only() {
        let text = r#"{"a": [NaN, -Infinity, 1], "s": "NaN \" Infinity"}"#;
        let v: Value = serde_json::from_str(&quote_non_finite(text)).unwrap();
        assert!(number(&v["a"][0]).unwrap().is_nan());
        assert_eq!(number(&v["a"][1]), Some(f64::NEG_INFINITY));
        assert_eq!(v["s"], "NaN \" Infinity");
    }
}
