//! One measured defect to rate, as `twinvault report diagnosis --case FILE.json`
//! reads it. Every key is checked by hand so that an error names the field.

use serde::Serialize;
use serde_json::{Map, Value};

use crate::{DefectClass, Error, Result};

/// The classes a case may name, and the materials.
pub const CASE_CLASSES: [&str; 4] = ["crack", "spalling", "exposed_rebar", "corrosion"];
pub const MATERIALS: [&str; 3] = ["reinforced_concrete", "prestressed_concrete", "steel"];
const NUMBERS: [&str; 5] = [
    "width_mm",
    "length_mm",
    "depth_mm",
    "extent_mm",
    "spacing_mm",
];

/// A measured defect.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Case {
    pub class: String,
    pub material: String,
    /// AASHTO element number.
    pub element: Option<u32>,
    pub width_mm: Option<f64>,
    pub length_mm: Option<f64>,
    pub depth_mm: Option<f64>,
    pub extent_mm: Option<f64>,
    pub spacing_mm: Option<f64>,
    pub section_loss: Option<bool>,
}

impl Case {
    /// The numeric or yes/no measurement called `measure`, if present.
    pub fn number(&self, measure: &str) -> Option<f64> {
        match measure {
            "width_mm" => self.width_mm,
            "length_mm" => self.length_mm,
            "depth_mm" => self.depth_mm,
            "extent_mm" => self.extent_mm,
            "spacing_mm" => self.spacing_mm,
            _ => None,
        }
    }

    pub fn class(&self) -> DefectClass {
        DefectClass::parse(&self.class).expect("a parsed case has a known class")
    }

    /// Reads a case from JSON `text`; `input` names it in errors (the file).
    pub fn from_json(text: &str, input: &str) -> Result<Case> {
        let bad = |field: &str, reason: String| Error::invalid(input, field, reason);
        let value: Value =
            serde_json::from_str(text).map_err(|e| bad("json", format!("not valid JSON: {e}")))?;
        let Value::Object(map) = value else {
            return Err(bad("json", "is not a JSON object".into()));
        };
        for key in map.keys() {
            let known = ["class", "material", "element", "section_loss"].contains(&key.as_str())
                || NUMBERS.contains(&key.as_str());
            if !known {
                return Err(bad(key, "is not a case field".into()));
            }
        }
        let text_of = |field: &str, allowed: &[&str]| -> Result<String> {
            match map.get(field) {
                Some(Value::String(s)) if allowed.contains(&s.as_str()) => Ok(s.clone()),
                Some(Value::String(s)) => Err(bad(
                    field,
                    format!("{s:?} is not one of {}", allowed.join(", ")),
                )),
                Some(other) => Err(bad(field, format!("{other} is not a string"))),
                None => Err(bad(
                    field,
                    format!("is missing (one of {})", allowed.join(", ")),
                )),
            }
        };
        let mut case = Case {
            class: text_of("class", &CASE_CLASSES)?,
            material: text_of("material", &MATERIALS)?,
            ..Case::default()
        };
        case.element = match map.get("element") {
            None | Some(Value::Null) => None,
            Some(Value::Number(n)) if n.as_u64().is_some_and(|e| e <= u64::from(u32::MAX)) => {
                Some(n.as_u64().unwrap_or_default() as u32)
            }
            Some(other) => {
                return Err(bad(
                    "element",
                    format!("{other} is not an AASHTO element number"),
                ));
            }
        };
        for field in NUMBERS {
            let v = number(&map, field).map_err(|r| bad(field, r))?;
            match field {
                "width_mm" => case.width_mm = v,
                "length_mm" => case.length_mm = v,
                "depth_mm" => case.depth_mm = v,
                "extent_mm" => case.extent_mm = v,
                _ => case.spacing_mm = v,
            }
        }
        case.section_loss = match map.get("section_loss") {
            None | Some(Value::Null) => None,
            Some(Value::Bool(b)) => Some(*b),
            Some(other) => {
                return Err(bad("section_loss", format!("{other} is not true or false")));
            }
        };
        Ok(case)
    }
}

/// A non-negative finite number, or absent.
fn number(map: &Map<String, Value>, field: &str) -> std::result::Result<Option<f64>, String> {
    match map.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(v) if v.is_finite() && v >= 0.0 => Ok(Some(v)),
            _ => Err(format!("{n} is not a non-negative number of millimetres")),
        },
        Some(other) => Err(format!("{other} is not a number")),
    }
}
