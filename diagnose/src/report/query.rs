//! The retrieval query (seed §3.4): defect class, material, component, location,
//! exposure and, unless left out, the measured geometry, fused into one text.
//! Geometry enters as the words the provisions grade on (width, depth, spacing,
//! section loss) with their values, so a lexical or an embedding backend can
//! match it.

use super::DefectInput;

/// The fused query text for `input`; `geometry = false` leaves the measurements out.
pub fn fused_query(input: &DefectInput, geometry: bool) -> String {
    let d = &input.defect;
    let mut parts = vec![
        d.class.replace('_', " "),
        d.material.replace('_', " "),
        input.component.replace('_', " "),
        input.location.clone(),
    ];
    if let Some(e) = &input.exposure {
        parts.push(format!("exposure {e}"));
    }
    if let Some(e) = &input.environment {
        parts.push(format!("environment {}", e.replace('_', " ")));
    }
    if geometry {
        let words = [
            ("width_mm", "crack width wide"),
            ("length_mm", "length long"),
            ("depth_mm", "depth deep"),
            ("extent_mm", "extent across"),
            ("spacing_mm", "spacing apart"),
        ];
        for (field, what) in words {
            if let Some(v) = d.number(field) {
                parts.push(format!("{what} {v} mm"));
            }
        }
        match d.section_loss {
            Some(true) => parts.push("measurable section loss".into()),
            Some(false) => parts.push("no measurable section loss".into()),
            None => {}
        }
    }
    parts.retain(|p| !p.is_empty());
    parts.join(" ")
}
