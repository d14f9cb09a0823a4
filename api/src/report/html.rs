//! report.html: one self-contained page (inline SVG, no script) of a compliance report.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use twinvault_diagnose::compliance::ComplianceReport;

use super::html_tables::{defects_table, forecast_table, handback_table, opt, transitions_table};
use super::svg::{Chart, Series, day, escape};

fn dated(points: &[(String, f64)]) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter_map(|(d, v)| Some((day(d)?, *v)))
        .collect()
}

/// One solid, marked series per key.
fn observed(by: BTreeMap<&str, Vec<(String, f64)>>) -> Vec<Series> {
    by.into_iter()
        .map(|(name, pts)| Series {
            name: name.into(),
            points: dated(&pts),
            dashed: false,
            markers: true,
        })
        .collect()
}

/// Per component, one series of `value` over the trend points.
fn trend_chart(
    r: &ComplianceReport,
    title: &str,
    unit: &str,
    value: fn(&twinvault_diagnose::compliance::TrendPoint) -> f64,
) -> String {
    let mut by: BTreeMap<&str, Vec<(String, f64)>> = BTreeMap::new();
    for t in &r.trends {
        by.entry(&t.component)
            .or_default()
            .push((t.date.clone(), value(t)));
    }
    Chart {
        title: title.into(),
        y_label: unit.into(),
        series: observed(by),
        ..Default::default()
    }
    .render()
}

fn growth_chart(r: &ComplianceReport, quantity: &str, title: &str, unit: &str) -> Option<String> {
    let curves: Vec<_> = r.growth.iter().filter(|g| g.quantity == quantity).collect();
    if curves.is_empty() {
        return None;
    }
    let mut series = Vec::new();
    for g in curves {
        let name = format!("#{} {}", g.track_id, g.class);
        series.push(Series {
            name: name.clone(),
            points: dated(&g.points),
            dashed: false,
            markers: true,
        });
        if !g.fitted.is_empty() {
            let model = g
                .model
                .map_or("fit".into(), |m| format!("{m:?}").to_lowercase());
            series.push(Series {
                name: format!("{name} ({model})"),
                points: dated(&g.fitted),
                dashed: true,
                markers: false,
            });
        }
    }
    Some(
        Chart {
            title: title.into(),
            y_label: unit.into(),
            series,
            ..Default::default()
        }
        .render(),
    )
}

fn condition_chart(r: &ComplianceReport) -> String {
    let mut by: BTreeMap<&str, Vec<(String, f64)>> = BTreeMap::new();
    let mut limits = BTreeMap::new();
    for p in &r.condition {
        by.entry(&p.scope)
            .or_default()
            .push((p.date.clone(), p.index));
        if let Some(f) = p.floor {
            limits.insert(p.scope.clone(), f);
        }
    }
    Chart {
        title: "Condition index over time, against its floors".into(),
        y_label: "index (0–100)".into(),
        series: observed(by),
        limits: limits
            .into_iter()
            .map(|(scope, f)| (f, format!("floor {scope} {f}")))
            .collect(),
        markers: Vec::new(),
    }
    .render()
}

fn outlook_chart(r: &ComplianceReport) -> String {
    let h = &r.handback;
    let observed: Vec<(String, f64)> = r
        .condition
        .iter()
        .filter(|p| p.scope == "asset")
        .map(|p| (p.date.clone(), p.index))
        .collect();
    let projected: Vec<(String, f64)> = h
        .projection
        .iter()
        .map(|p| (p.date.clone(), p.index))
        .collect();
    Chart {
        title: "Handback outlook: asset condition index projected".into(),
        y_label: "index (0–100)".into(),
        series: vec![
            Series {
                name: "observed".into(),
                points: dated(&observed),
                dashed: false,
                markers: true,
            },
            Series {
                name: "projected".into(),
                points: dated(&projected),
                dashed: true,
                markers: false,
            },
        ],
        limits: h
            .checks
            .iter()
            .map(|c| (c.threshold, format!("{} ≥ {}", c.test, c.threshold)))
            .collect(),
        markers: day(&h.handback_date)
            .map(|d| (d, "handback".to_string()))
            .into_iter()
            .collect(),
    }
    .render()
}

/// The whole page.
pub fn page(r: &ComplianceReport) -> String {
    let mut body = format!(
        "<h1>Compliance of {} under concession {}</h1><p>Period {} – {} · epochs {} · total deduction \
         <b>{:.2} {}</b> (daily availability charge {:.2}) · {} condition points below their floor.</p>",
        escape(&r.asset),
        escape(&r.concession),
        r.from,
        r.to,
        r.epochs.join(", "),
        r.total_deduction,
        escape(&r.currency),
        r.daily_availability_charge,
        r.floor_breaches
    );
    let _ = write!(
        body,
        "<h2>Defects: deadlines and deductions</h2>{}",
        defects_table(r)
    );
    let _ = write!(
        body,
        "<h2>Trend per component</h2><div class='charts'>{}{}</div>",
        trend_chart(r, "Total crack length per component", "mm", |t| t
            .crack_length_mm),
        trend_chart(r, "Defect count per component", "defects", |t| f64::from(
            t.count
        ))
    );
    let growth: Vec<String> = [
        growth_chart(
            r,
            "length_mm",
            "Crack growth (observed, fitted dashed)",
            "length mm",
        ),
        growth_chart(
            r,
            "area_m2",
            "Area defect growth (observed, fitted dashed)",
            "area m²",
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    let _ = write!(
        body,
        "<h2>Defect growth curves</h2><div class='charts'>{}</div>",
        growth.concat()
    );
    let _ = write!(
        body,
        "<h2>When open defects reach their next condition state</h2><p>Growth fit of each \
         measure the provision table grades, run to the next state's bound; the earliest governs.</p>{}",
        forecast_table(r)
    );
    let _ = write!(body, "<h2>Condition index</h2>{}", condition_chart(r));
    let _ = write!(
        body,
        "<h2>Handback outlook</h2><p>Projected from {} with a Markov step of {:.2} years to the concession's end on {}.</p>{}{}",
        opt(&r.handback.basis_date),
        r.handback.markov_period_years,
        r.handback.handback_date,
        outlook_chart(r),
        handback_table(r)
    );
    if !r.handback.transitions.is_empty() {
        let _ = write!(
            body,
            "<h3>Condition-state transitions per element (Markov, no repair)</h3><div class='charts'>{}</div>",
            transitions_table(r)
        );
    }
    if !r.notes.is_empty() {
        let items: Vec<String> = r
            .notes
            .iter()
            .map(|n| format!("<li>{}</li>", escape(n)))
            .collect();
        let _ = write!(body, "<h2>Notes</h2><ul>{}</ul>", items.concat());
    }
    format!(
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>Compliance: {}</title>\
         <style>body{{font-family:sans-serif;max-width:70em;margin:1.5em auto;color:#222}}\
         table{{border-collapse:collapse;margin:.5em 0}}td,th{{border:1px solid #ccc;padding:2px 8px;font-size:13px}}\
         tr.overdue td,tr.rectified_late td{{background:#fde2e2}}tr.rectified_in_time td{{background:#e3f5e1}}\
         .charts{{display:flex;flex-wrap:wrap;gap:1em}}</style></head><body>{body}</body></html>",
        escape(&r.asset)
    )
}
