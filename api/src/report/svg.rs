//! Inline SVG line charts over a date axis: series of points, dashed
//! projections, horizontal limit lines and vertical date markers.

use std::fmt::Write as _;

use twinvault_schema::time::{date_to_unix, format_unix, parse_date};

/// Days since 1970-01-01 of an ISO date; `None` when it does not parse.
pub fn day(date: &str) -> Option<f64> {
    parse_date(date)
        .ok()
        .map(|d| (date_to_unix(d) / 86_400) as f64)
}

fn date_label(day: f64) -> String {
    let t = format_unix(day.round() as i64 * 86_400);
    t.get(..10).unwrap_or(&t).to_string()
}

/// Text safe inside HTML and SVG.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('\'', "&#39;")
        .replace('"', "&quot;")
}

/// One line of a chart, `(day, value)` points.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
    pub markers: bool,
}

/// A chart: its series, limit lines `(value, label)` and date markers `(day, label)`.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub limits: Vec<(f64, String)>,
    pub markers: Vec<(f64, String)>,
}

const PALETTE: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];
const W: f64 = 640.0;
const H: f64 = 260.0;
const LEFT: f64 = 60.0;
const RIGHT: f64 = 150.0;
const TOP: f64 = 30.0;
const BOTTOM: f64 = 40.0;

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        (0.0, 1.0)
    } else if hi - lo < 1e-9 {
        (lo - 1.0, hi + 1.0)
    } else {
        let pad = (hi - lo) * 0.05;
        (lo - pad, hi + pad)
    }
}

impl Chart {
    /// The chart as an `<svg>` element.
    pub fn render(&self) -> String {
        let all = self.series.iter().flat_map(|s| s.points.iter());
        let (x0, x1) = bounds(
            all.clone()
                .map(|p| p.0)
                .chain(self.markers.iter().map(|m| m.0)),
        );
        let (y0, y1) = bounds(all.map(|p| p.1).chain(self.limits.iter().map(|l| l.0)));
        let sx = |x: f64| LEFT + (x - x0) / (x1 - x0) * (W - LEFT - RIGHT);
        let sy = |y: f64| H - BOTTOM - (y - y0) / (y1 - y0) * (H - TOP - BOTTOM);
        let mut s = format!(
            "<svg xmlns='http://www.w3.org/2000/svg' width='{W}' height='{H}' viewBox='0 0 {W} {H}' role='img'>\
             <text x='{LEFT}' y='18' font-size='13' font-weight='bold'>{}</text>\
             <text x='12' y='{}' font-size='11' transform='rotate(-90 12 {})' text-anchor='middle'>{}</text>",
            escape(&self.title),
            H / 2.0,
            H / 2.0,
            escape(&self.y_label)
        );
        let (bx, by) = (H - BOTTOM, W - RIGHT);
        let _ = write!(
            s,
            "<line x1='{LEFT}' y1='{bx}' x2='{by}' y2='{bx}' stroke='#444'/><line x1='{LEFT}' y1='{TOP}' x2='{LEFT}' y2='{bx}' stroke='#444'/>"
        );
        for i in 0..=4 {
            let y = y0 + (y1 - y0) * i as f64 / 4.0;
            let x = x0 + (x1 - x0) * i as f64 / 4.0;
            let _ = write!(
                s,
                "<text x='{}' y='{:.1}' font-size='10' text-anchor='end'>{}</text>\
                 <line x1='{LEFT}' y1='{:.1}' x2='{by}' y2='{:.1}' stroke='#eee'/>\
                 <text x='{:.1}' y='{}' font-size='10' text-anchor='middle'>{}</text>",
                LEFT - 4.0,
                sy(y) + 3.0,
                format_value(y),
                sy(y),
                sy(y),
                sx(x),
                bx + 14.0,
                date_label(x)
            );
        }
        for (value, label) in &self.limits {
            let y = sy(*value);
            let _ = write!(
                s,
                "<line x1='{LEFT}' y1='{y:.1}' x2='{by}' y2='{y:.1}' stroke='#b00' stroke-dasharray='6 3'/>\
                 <text x='{}' y='{:.1}' font-size='10' fill='#b00'>{}</text>",
                LEFT + 4.0,
                y - 4.0,
                escape(label),
            );
        }
        for (at, label) in &self.markers {
            let _ = write!(
                s,
                "<line x1='{x:.1}' y1='{TOP}' x2='{x:.1}' y2='{bx}' stroke='#777' stroke-dasharray='2 3'/>\
                 <text x='{x:.1}' y='{}' font-size='10' text-anchor='middle' fill='#555'>{}</text>",
                TOP - 2.0,
                escape(label),
                x = sx(*at)
            );
        }
        for (i, series) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts: Vec<String> = series
                .points
                .iter()
                .map(|p| format!("{:.1},{:.1}", sx(p.0), sy(p.1)))
                .collect();
            let dash = if series.dashed {
                " stroke-dasharray='5 4'"
            } else {
                ""
            };
            let _ = write!(
                s,
                "<polyline fill='none' stroke='{color}' stroke-width='2'{dash} points='{}'/>",
                pts.join(" ")
            );
            if series.markers {
                for p in &series.points {
                    let _ = write!(
                        s,
                        "<circle cx='{:.1}' cy='{:.1}' r='3' fill='{color}'/>",
                        sx(p.0),
                        sy(p.1)
                    );
                }
            }
            let ly = TOP + 14.0 * i as f64;
            let _ = write!(
                s,
                "<line x1='{}' y1='{ly}' x2='{}' y2='{ly}' stroke='{color}' stroke-width='2'{dash}/>\
                 <text x='{}' y='{}' font-size='10'>{}</text>",
                by + 4.0,
                by + 20.0,
                by + 24.0,
                ly + 3.0,
                escape(&series.name)
            );
        }
        s.push_str("</svg>");
        s
    }
}

fn format_value(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}
