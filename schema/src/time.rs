//! Dates and instants as twinvault spells them: ISO 8601 dates for epochs, RFC 3339
//! or a bare date for instants, seconds since the Unix epoch (UTC) in records.

use chrono::{DateTime, NaiveDate, NaiveTime, Utc};

use crate::error::{Result, SchemaError};

/// Parses an ISO 8601 calendar date (`2027-04-01`).
pub fn parse_date(s: &str) -> Result<NaiveDate> {
    NaiveDate::parse_from_str(s, "%Y-%m-%d").map_err(|e| SchemaError::Invalid {
        field: "date",
        value: s.to_string(),
        reason: format!("{e} (expected YYYY-MM-DD)"),
    })
}

/// Seconds since the Unix epoch of midnight UTC on `date`.
pub fn date_to_unix(date: NaiveDate) -> i64 {
    date.and_time(NaiveTime::MIN).and_utc().timestamp()
}

/// Parses an instant: RFC 3339 (`2027-04-01T12:00:00Z`) or a bare date, read as the
/// end of that day so that "as of 2027-04-01" includes what happened on it.
pub fn parse_instant(s: &str) -> Result<i64> {
    if let Ok(t) = DateTime::parse_from_rfc3339(s) {
        return Ok(t.timestamp());
    }
    let date = parse_date(s).map_err(|_| SchemaError::Invalid {
        field: "time",
        value: s.to_string(),
        reason: "expected an RFC 3339 time or a YYYY-MM-DD date".into(),
    })?;
    Ok(date_to_unix(date) + 86_399)
}

/// Formats seconds since the Unix epoch as RFC 3339 UTC.
pub fn format_unix(seconds: i64) -> String {
    DateTime::<Utc>::from_timestamp(seconds, 0)
        .map(|t| t.to_rfc3339_opts(chrono::SecondsFormat::Secs, true))
        .unwrap_or_else(|| format!("@{seconds}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_and_instants() {
        let d = parse_date("2027-04-01").unwrap();
        assert_eq!(format_unix(date_to_unix(d)), "2027-04-01T00:00:00Z");
        assert_eq!(
            parse_instant("2027-04-01").unwrap(),
            date_to_unix(d) + 86_399
        );
        assert_eq!(
            parse_instant("2027-04-01T00:00:10Z").unwrap(),
            date_to_unix(d) + 10
        );
        let err = parse_date("01/04/2027").unwrap_err().to_string();
        assert!(err.contains("date") && err.contains("YYYY-MM-DD"), "{err}");
    }
}
