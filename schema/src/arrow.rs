//! Arrow schemas of the history tables that `twinvault export parquet` writes, one
//! function per table, so that DataFusion, Spark, Trino or DuckDB read the same
//! columns whatever wrote them.

use std::sync::Arc;

use arrow_schema::{DataType, Field, Fields, Schema, SchemaRef, TimeUnit};

fn utc_seconds() -> DataType {
    DataType::Timestamp(TimeUnit::Second, Some("UTC".into()))
}

fn utf8(name: &str, nullable: bool) -> Field {
    Field::new(name, DataType::Utf8, nullable)
}

/// Every exported table, by file stem.
pub const TABLES: [&str; 6] = [
    "versions",
    "epochs",
    "defects",
    "measurements",
    "jobs",
    "audit",
];

/// The schema of the exported table `name`, one of [`TABLES`].
pub fn table_schema(name: &str) -> Option<SchemaRef> {
    Some(match name {
        "versions" => versions(),
        "epochs" => epochs(),
        "defects" => defects(),
        "measurements" => measurements(),
        "jobs" => jobs(),
        "audit" => audit(),
        _ => return None,
    })
}

/// The struct of one entry of `versions.metrics`.
pub fn metric_fields() -> Fields {
    Fields::from(vec![
        utf8("name", false),
        Field::new("value", DataType::Float64, false),
        utf8("unit", false),
    ])
}

/// One row per twin version.
pub fn versions() -> SchemaRef {
    let metric = metric_fields();
    Arc::new(Schema::new(vec![
        utf8("asset", false),
        utf8("version_id", false),
        Field::new(
            "parents",
            DataType::List(Arc::new(Field::new("item", DataType::Utf8, false))),
            false,
        ),
        utf8("epoch_id", true),
        Field::new("valid_time", utc_seconds(), false),
        utf8("author", false),
        utf8("message", false),
        utf8("job_kind", true),
        utf8("code_version", true),
        utf8("field_id", true),
        utf8("mesh_id", true),
        utf8("defects_id", true),
        Field::new(
            "metrics",
            DataType::List(Arc::new(Field::new(
                "item",
                DataType::Struct(metric),
                false,
            ))),
            false,
        ),
        utf8("signed_by", true),
    ]))
}

/// One row per inspection epoch.
pub fn epochs() -> SchemaRef {
    Arc::new(Schema::new(vec![
        utf8("asset", false),
        utf8("epoch_id", false),
        Field::new("date", DataType::Date32, false),
        Field::new("images", DataType::UInt32, false),
        utf8("source", false),
        Field::new("ingested_at", utc_seconds(), false),
    ]))
}

/// One row per defect observation recorded in a version's defect set.
pub fn defects() -> SchemaRef {
    Arc::new(Schema::new(vec![
        utf8("asset", false),
        utf8("version_id", false),
        Field::new("epoch_date", DataType::Date32, false),
        Field::new("track_id", DataType::UInt64, false),
        utf8("class", false),
        utf8("component_id", false),
        utf8("source_image", false),
        utf8("mask_id", true),
    ]))
}

/// One row per measurement of a defect track at an epoch.
pub fn measurements() -> SchemaRef {
    let f64_col = |name: &str| Field::new(name, DataType::Float64, false);
    Arc::new(Schema::new(vec![
        utf8("asset", false),
        Field::new("track_id", DataType::UInt64, false),
        Field::new("epoch_date", DataType::Date32, false),
        f64_col("length_mm"),
        f64_col("max_width_mm"),
        f64_col("mean_width_mm"),
        f64_col("area_m2"),
        f64_col("depth_mm"),
        f64_col("volume_m3"),
        Field::new("condition_state", DataType::UInt32, false),
        f64_col("x_m"),
        f64_col("y_m"),
        f64_col("z_m"),
    ]))
}

/// One row per compute job.
pub fn jobs() -> SchemaRef {
    Arc::new(Schema::new(vec![
        utf8("job_id", false),
        utf8("asset", false),
        utf8("kind", false),
        utf8("state", false),
        Field::new("submitted_at", utc_seconds(), false),
        Field::new("finished_at", utc_seconds(), true),
        utf8("output_version", true),
        utf8("error", true),
        utf8("submitted_by", false),
        utf8("code_version", false),
        Field::new("seed", DataType::UInt64, false),
    ]))
}

/// One row per audit-chain entry.
pub fn audit() -> SchemaRef {
    Arc::new(Schema::new(vec![
        Field::new("seq", DataType::UInt64, false),
        Field::new("recorded_at", utc_seconds(), false),
        utf8("actor", false),
        utf8("action", false),
        utf8("subject", false),
        utf8("detail", false),
        utf8("prev_hash", false),
        utf8("entry_hash", false),
        utf8("signed_by", true),
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_has_a_schema() {
        for name in TABLES {
            let schema = table_schema(name).unwrap();
            assert!(schema.fields().len() >= 6, "{name}");
        }
        assert!(table_schema("nope").is_none());
    }
}
