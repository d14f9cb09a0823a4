//! The compliance page's tables: defects with deadlines and deductions,
//! next-state forecasts, Markov transitions per element, handback checks.

use std::fmt::Write as _;

use twinvault_diagnose::analytics::next_state::Outlook;
use twinvault_diagnose::compliance::ComplianceReport;

use super::svg::escape;

pub(super) fn opt(v: &Option<String>) -> &str {
    v.as_deref().unwrap_or("—")
}

pub(super) fn defects_table(r: &ComplianceReport) -> String {
    let mut t = String::from(
        "<table><tr><th>track</th><th>category</th><th>component</th><th>detected</th><th>worst CS</th>\
         <th>deadline</th><th>rectified</th><th>status</th><th>days overdue</th><th>deduction</th></tr>",
    );
    for d in &r.defects {
        let _ = write!(
            t,
            "<tr class='{}'><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>CS{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.2} {}</td></tr>",
            d.status.as_str(),
            d.track_id,
            escape(&d.category),
            escape(&d.component),
            d.detected,
            d.worst_condition_state,
            opt(&d.deadline),
            opt(&d.rectified_on),
            d.status.label(),
            d.days_overdue,
            d.deduction,
            escape(&r.currency)
        );
    }
    t.push_str("</table>");
    t
}

pub(super) fn forecast_table(r: &ComplianceReport) -> String {
    let mut t = String::from(
        "<table><tr><th>track</th><th>class</th><th>component</th><th>now</th><th>next</th>\
         <th>governing measure</th><th>last / bound</th><th>model, rate a year</th>\
         <th>predicted</th><th>95 % range</th></tr>",
    );
    for f in &r.forecasts {
        let bound = match (f.last_value, f.threshold) {
            (Some(v), Some(b)) => format!("{v:.2} / {b:.2}"),
            _ => "—".into(),
        };
        let model = match (f.model, f.rate_per_year) {
            (Some(m), Some(rate)) => format!("{} {rate:.3}", m.as_str()),
            _ => "—".into(),
        };
        let range = match (&f.earliest, &f.latest) {
            (Some(a), Some(b)) => format!("{a} – {b}"),
            (Some(a), None) => format!("from {a} (may never)"),
            _ => "—".into(),
        };
        let predicted = match f.outlook {
            Outlook::Predicted | Outlook::Reached => opt(&f.date).to_string(),
            other => other.as_str().replace('_', " "),
        };
        let _ = write!(
            t,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>CS{}</td><td>CS{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            f.track_id,
            escape(&f.class),
            escape(&f.component),
            f.current_state,
            f.next_state,
            escape(opt(&f.measure)),
            bound,
            model,
            predicted,
            range
        );
    }
    t.push_str("</table>");
    t
}

/// Each element's condition-state chain: one row per state, its probabilities
/// of being in each state one Markov step later.
pub(super) fn transitions_table(r: &ComplianceReport) -> String {
    let mut t = String::new();
    for m in &r.handback.transitions {
        let _ = write!(
            t,
            "<table><caption>element {} · {} inspection pairs · step {:.2} y</caption>\
             <tr><th>from \\ to</th><th>CS1</th><th>CS2</th><th>CS3</th><th>CS4</th><th>evidence</th></tr>",
            escape(&m.element),
            m.pairs,
            m.period_years
        );
        for (i, row) in m.matrix.iter().enumerate() {
            let cells: String = row.iter().map(|p| format!("<td>{p:.3}</td>")).collect();
            let evidence = if m.defaulted[i] {
                "no data: stays".to_string()
            } else {
                format!("{:.1} steps", m.exposure[i])
            };
            let _ = write!(t, "<tr><th>CS{}</th>{cells}<td>{evidence}</td></tr>", i + 1);
        }
        t.push_str("</table>");
    }
    t
}

pub(super) fn handback_table(r: &ComplianceReport) -> String {
    let mut t = String::from(
        "<table><tr><th>requirement</th><th>test</th><th>date</th><th>threshold</th><th>projected</th><th>met</th></tr>",
    );
    for c in &r.handback.checks {
        let _ = write!(
            t,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&c.description),
            escape(&c.test),
            c.date,
            c.threshold,
            c.projected_index.map_or("—".into(), |i| format!("{i:.1}")),
            match c.met {
                Some(true) => "yes",
                Some(false) => "no",
                None => "—",
            }
        );
    }
    t.push_str("</table>");
    t
}
