//! The compliance report's tables as Parquet, one file per table, for DuckDB,
//! DataFusion or Spark: defects, condition index, component trends, growth
//! curves, handback checks, the projection, next-state forecasts and Markov transitions.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use arrow_array::{
    ArrayRef, BooleanArray, Date32Array, Float64Array, Int64Array, RecordBatch, StringArray,
    UInt32Array, UInt64Array,
};
use parquet::arrow::ArrowWriter;
use twinvault_diagnose::analytics::growth::Model;
use twinvault_diagnose::analytics::next_state::NextStateForecast;
use twinvault_diagnose::compliance::ComplianceReport;

use super::svg::day;

fn date32(d: &str) -> Option<i32> {
    day(d).map(|v| v as i32)
}

fn strings<'a>(v: impl Iterator<Item = &'a str>) -> ArrayRef {
    Arc::new(StringArray::from_iter_values(v))
}

fn floats(v: impl Iterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(v))
}

fn dates<'a>(v: impl Iterator<Item = Option<&'a str>>) -> ArrayRef {
    Arc::new(Date32Array::from_iter(v.map(|d| d.and_then(date32))))
}

fn opt_floats(v: impl Iterator<Item = Option<f64>>) -> ArrayRef {
    Arc::new(Float64Array::from_iter(v))
}

fn opt_strings<'a>(v: impl Iterator<Item = Option<&'a str>>) -> ArrayRef {
    Arc::new(StringArray::from_iter(v))
}

/// When each open defect reaches its next condition state, one row per defect.
fn forecasts(r: &ComplianceReport) -> anyhow::Result<RecordBatch> {
    let f = &r.forecasts;
    let state = |v: &dyn Fn(&NextStateForecast) -> u8| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(
            f.iter().map(|x| u32::from(v(x))),
        ))
    };
    Ok(RecordBatch::try_from_iter(vec![
        (
            "track_id",
            Arc::new(UInt64Array::from_iter_values(f.iter().map(|x| x.track_id))) as ArrayRef,
        ),
        ("class", strings(f.iter().map(|x| x.class.as_str()))),
        ("component", strings(f.iter().map(|x| x.component.as_str()))),
        ("current_state", state(&|x| x.current_state)),
        ("next_state", state(&|x| x.next_state)),
        ("outlook", strings(f.iter().map(|x| x.outlook.as_str()))),
        (
            "measure",
            opt_strings(f.iter().map(|x| x.measure.as_deref())),
        ),
        ("threshold", opt_floats(f.iter().map(|x| x.threshold))),
        ("last_value", opt_floats(f.iter().map(|x| x.last_value))),
        (
            "model",
            opt_strings(f.iter().map(|x| x.model.map(Model::as_str))),
        ),
        (
            "rate_per_year",
            opt_floats(f.iter().map(|x| x.rate_per_year)),
        ),
        ("predicted", dates(f.iter().map(|x| x.date.as_deref()))),
        ("earliest", dates(f.iter().map(|x| x.earliest.as_deref()))),
        ("latest", dates(f.iter().map(|x| x.latest.as_deref()))),
    ])?)
}

/// Every element's transition matrix, one row per (from, to) state pair.
fn transitions(r: &ComplianceReport) -> anyhow::Result<RecordBatch> {
    let rows: Vec<(&str, usize, usize, f64)> = r
        .handback
        .transitions
        .iter()
        .flat_map(|m| {
            m.matrix.iter().enumerate().flat_map(move |(i, row)| {
                row.iter()
                    .enumerate()
                    .map(move |(j, &p)| (m.element.as_str(), i + 1, j + 1, p))
            })
        })
        .collect();
    let state = |pick: fn(&(&str, usize, usize, f64)) -> usize| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|x| pick(x) as u32),
        ))
    };
    Ok(RecordBatch::try_from_iter(vec![
        ("element_code", strings(rows.iter().map(|x| x.0))),
        ("from_state", state(|x| x.1)),
        ("to_state", state(|x| x.2)),
        ("probability", floats(rows.iter().map(|x| x.3))),
    ])?)
}

/// `(table name, batch)` for every table of `r`.
fn batches(r: &ComplianceReport) -> anyhow::Result<Vec<(&'static str, RecordBatch)>> {
    let d = &r.defects;
    let defects = RecordBatch::try_from_iter(vec![
        ("asset", strings(d.iter().map(|_| r.asset.as_str()))),
        (
            "track_id",
            Arc::new(UInt64Array::from_iter_values(d.iter().map(|x| x.track_id))) as ArrayRef,
        ),
        ("category", strings(d.iter().map(|x| x.category.as_str()))),
        ("component", strings(d.iter().map(|x| x.component.as_str()))),
        (
            "detected",
            dates(d.iter().map(|x| Some(x.detected.as_str()))),
        ),
        (
            "worst_condition_state",
            Arc::new(UInt32Array::from_iter_values(
                d.iter().map(|x| x.worst_condition_state),
            )),
        ),
        ("deadline", dates(d.iter().map(|x| x.deadline.as_deref()))),
        (
            "rectified_on",
            dates(d.iter().map(|x| x.rectified_on.as_deref())),
        ),
        ("status", strings(d.iter().map(|x| x.status.as_str()))),
        (
            "days_overdue",
            Arc::new(Int64Array::from_iter_values(
                d.iter().map(|x| x.days_overdue),
            )),
        ),
        (
            "deduction_factor",
            floats(d.iter().map(|x| x.deduction_factor)),
        ),
        ("deduction", floats(d.iter().map(|x| x.deduction))),
    ])?;
    let c = &r.condition;
    let condition = RecordBatch::try_from_iter(vec![
        ("date", dates(c.iter().map(|x| Some(x.date.as_str())))),
        ("scope", strings(c.iter().map(|x| x.scope.as_str()))),
        ("condition_index", floats(c.iter().map(|x| x.index))),
        (
            "floor",
            Arc::new(Float64Array::from_iter(c.iter().map(|x| x.floor))) as ArrayRef,
        ),
        (
            "breached",
            Arc::new(BooleanArray::from_iter(c.iter().map(|x| Some(x.breached)))),
        ),
    ])?;
    let t = &r.trends;
    let trends = RecordBatch::try_from_iter(vec![
        ("component", strings(t.iter().map(|x| x.component.as_str()))),
        ("date", dates(t.iter().map(|x| Some(x.date.as_str())))),
        (
            "defects",
            Arc::new(UInt32Array::from_iter_values(t.iter().map(|x| x.count))) as ArrayRef,
        ),
        (
            "crack_length_mm",
            floats(t.iter().map(|x| x.crack_length_mm)),
        ),
        ("area_m2", floats(t.iter().map(|x| x.area_m2))),
        (
            "worst_condition_state",
            Arc::new(UInt32Array::from_iter_values(
                t.iter().map(|x| x.worst_condition_state),
            )),
        ),
    ])?;
    // Observed and fitted points of every curve, one row each.
    let rows: Vec<(
        &twinvault_diagnose::compliance::GrowthCurve,
        &str,
        &(String, f64),
    )> = r
        .growth
        .iter()
        .flat_map(|g| {
            let observed = g.points.iter().map(move |p| (g, "observed", p));
            observed.chain(g.fitted.iter().map(move |p| (g, "fitted", p)))
        })
        .collect();
    let growth = RecordBatch::try_from_iter(vec![
        (
            "track_id",
            Arc::new(UInt64Array::from_iter_values(
                rows.iter().map(|x| x.0.track_id),
            )) as ArrayRef,
        ),
        ("class", strings(rows.iter().map(|x| x.0.class.as_str()))),
        (
            "component",
            strings(rows.iter().map(|x| x.0.component.as_str())),
        ),
        (
            "quantity",
            strings(rows.iter().map(|x| x.0.quantity.as_str())),
        ),
        ("kind", strings(rows.iter().map(|x| x.1))),
        ("date", dates(rows.iter().map(|x| Some(x.2.0.as_str())))),
        ("value", floats(rows.iter().map(|x| x.2.1))),
    ])?;
    let h = &r.handback.checks;
    let handback = RecordBatch::try_from_iter(vec![
        (
            "description",
            strings(h.iter().map(|x| x.description.as_str())),
        ),
        ("test", strings(h.iter().map(|x| x.test.as_str()))),
        ("date", dates(h.iter().map(|x| Some(x.date.as_str())))),
        ("threshold", floats(h.iter().map(|x| x.threshold))),
        (
            "projected_index",
            Arc::new(Float64Array::from_iter(h.iter().map(|x| x.projected_index))) as ArrayRef,
        ),
        (
            "met",
            Arc::new(BooleanArray::from_iter(h.iter().map(|x| x.met))),
        ),
    ])?;
    let p = &r.handback.projection;
    let projection = RecordBatch::try_from_iter(vec![
        ("date", dates(p.iter().map(|x| Some(x.date.as_str())))),
        ("condition_index", floats(p.iter().map(|x| x.index))),
    ])?;
    Ok(vec![
        ("compliance_defects", defects),
        ("condition_index", condition),
        ("component_trends", trends),
        ("growth_curves", growth),
        ("handback_checks", handback),
        ("handback_projection", projection),
        ("next_state_forecasts", forecasts(r)?),
        ("markov_transitions", transitions(r)?),
    ])
}

/// Writes every table to `dir/<table>.parquet`; returns the file names.
pub fn write_all(dir: &Path, r: &ComplianceReport) -> anyhow::Result<Vec<String>> {
    let mut names = Vec::new();
    for (name, batch) in batches(r)? {
        let file_name = format!("{name}.parquet");
        let path = dir.join(&file_name);
        let file = File::create(&path).with_context(|| path.display().to_string())?;
        let mut writer = ArrowWriter::try_new(file, batch.schema(), None)?;
        writer.write(&batch)?;
        writer.close().with_context(|| path.display().to_string())?;
        names.push(file_name);
    }
    Ok(names)
}
