//! Enum values as people and exported tables spell them (`crack`, `bridge`,
//! `succeeded`), one spelling for the CLI, reports and Parquet alike.

use crate::record::{AssetKind, DefectClass, JobState};

fn label(name: Option<&str>, prefix: &str, value: i32) -> String {
    name.map_or_else(
        || format!("unknown-{value}"),
        |n| n.trim_start_matches(prefix).to_ascii_lowercase(),
    )
}

pub fn defect_class(value: i32) -> String {
    let name = DefectClass::try_from(value).ok().map(|c| c.as_str_name());
    label(name, "DEFECT_CLASS_", value)
}

pub fn asset_kind(value: i32) -> String {
    let name = AssetKind::try_from(value).ok().map(|k| k.as_str_name());
    label(name, "ASSET_KIND_", value)
}

pub fn job_state(value: i32) -> String {
    let name = JobState::try_from(value).ok().map(|s| s.as_str_name());
    label(name, "JOB_STATE_", value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels() {
        assert_eq!(
            defect_class(DefectClass::ExposedRebar as i32),
            "exposed_rebar"
        );
        assert_eq!(asset_kind(AssetKind::Bridge as i32), "bridge");
        assert_eq!(job_state(JobState::Succeeded as i32), "succeeded");
        assert_eq!(defect_class(99), "unknown-99");
    }
}
