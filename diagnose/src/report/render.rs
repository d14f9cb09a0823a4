//! Markdown and HTML of diagnoses (lengths in mm, as the design asks).

use std::fmt::Write;

use super::Diagnosis;
use super::parts::fmt_mm;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The table rows of a diagnosis; `text` renders a plain value, `code` an id.
fn fields(
    d: &Diagnosis,
    text: impl Fn(&str) -> String,
    code: impl Fn(&str) -> String,
) -> [(&'static str, String); 7] {
    let geometry: Vec<String> = d
        .geometry
        .iter()
        .map(|m| {
            // `width_mm` reads as "width"; the unit follows the rounded value.
            let name = m.name.strip_suffix("_mm").unwrap_or(&m.name);
            format!("{name} {} {}", fmt_mm(m.value), m.unit)
        })
        .collect();
    let cites: Vec<String> = d
        .citations
        .iter()
        .map(|c| {
            format!(
                "{} {} ({})",
                text(&c.standard),
                text(&c.clause),
                code(&c.id)
            )
        })
        .collect();
    let deadline = d
        .deadline_days
        .map_or("none".into(), |n| format!("{n} days"));
    [
        ("location", text(&d.location)),
        ("geometry", text(&geometry.join(", "))),
        ("condition state", d.condition_state_label()),
        ("risk", text(&d.risk)),
        ("citations", cites.join("; ")),
        ("action", text(&d.action)),
        ("deadline", deadline),
    ]
}

/// One Markdown section per diagnosis.
pub fn to_markdown(reports: &[Diagnosis]) -> String {
    let mut md = String::from("# Defect diagnosis\n");
    for d in reports {
        let _ = write!(
            md,
            "\n## {} — {} on the {}\n\n| field | value |\n|---|---|\n",
            d.defect_id,
            d.class.replace('_', " "),
            d.component.replace('_', " ")
        );
        for (k, v) in fields(d, |s| s.replace('|', "/"), |id| format!("`{id}`")) {
            let _ = writeln!(md, "| {k} | {v} |");
        }
        let _ = write!(md, "\n{}\n", d.text());
        for f in &d.flags {
            let _ = writeln!(md, "\n> verifier: {f}");
        }
    }
    md
}

/// A standalone HTML page of the diagnoses.
pub fn to_html(reports: &[Diagnosis]) -> String {
    let mut h = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Defect diagnosis</title></head><body><h1>Defect diagnosis</h1>\n",
    );
    for d in reports {
        let _ = write!(
            h,
            "<section><h2>{} — {} on the {}</h2><table>",
            escape(&d.defect_id),
            escape(&d.class),
            escape(&d.component)
        );
        for (k, v) in fields(d, escape, |id| format!("<code>{}</code>", escape(id))) {
            let _ = write!(h, "<tr><th>{k}</th><td>{v}</td></tr>");
        }
        let _ = write!(h, "</table><p>{}</p>", escape(&d.text()));
        for f in &d.flags {
            let _ = write!(h, "<p class=\"flag\">verifier: {}</p>", escape(f));
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body></html>\n");
    h
}
