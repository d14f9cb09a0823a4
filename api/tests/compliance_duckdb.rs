//! The demo's Parquet exports (history tables and the compliance report's tables)
//! read back by DuckDB with a SQL trend query, checked against what the store says.
//! Needs Python with `duckdb` (`bash tools/setup.sh` makes ~/.cache/twinvault-venv);
//! without it the test fails and says so.

#[path = "cli_support/mod.rs"]
mod cli_support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use cli_support::ok_json;

/// Per component and epoch: defect count and total crack length.
const TREND_SQL: &str = "
SELECT d.component_id AS component, strftime(m.epoch_date, '%Y-%m-%d') AS date,
       count(*) AS defects,
       sum(CASE WHEN d.class = 'crack' THEN m.length_mm ELSE 0 END) AS crack_length_mm
FROM read_parquet('parquet/measurements.parquet') m
JOIN (SELECT DISTINCT asset, track_id, class, component_id
      FROM read_parquet('parquet/defects.parquet')) d USING (asset, track_id)
WHERE asset = 'demo-bridge'
GROUP BY ALL ORDER BY component, date";

const DEDUCTION_SQL: &str = "
SELECT sum(deduction) AS total, count(*) FILTER (WHERE status = 'overdue') AS overdue,
       (SELECT count(*) FROM read_parquet('compliance/condition_index.parquet') WHERE breached)
         AS breaches
FROM read_parquet('compliance/compliance_defects.parquet')";

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("TWINVAULT_PYTHON") {
        return p.into();
    }
    if let Some(venv) = std::env::var_os("TWINVAULT_VENV") {
        return Path::new(&venv).join("bin/python");
    }
    let home = std::env::var_os("HOME").expect("HOME");
    Path::new(&home).join(".cache/twinvault-venv/bin/python")
}

/// Runs `sql` in DuckDB from `dir`; the rows as JSON objects.
fn duckdb(dir: &Path, sql: &str) -> Vec<serde_json::Value> {
    let py = python();
    let script = "import duckdb, json, sys\n\
        con = duckdb.connect()\n\
        cur = con.execute(sys.argv[1])\n\
        names = [d[0] for d in cur.description]\n\
        print(json.dumps([dict(zip(names, r)) for r in cur.fetchall()]))\n";
    let out = Command::new(&py)
        .args(["-c", script, sql])
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| {
            panic!("{}: {e}; run `bash tools/setup.sh` (it makes the venv with duckdb) or set TWINVAULT_PYTHON", py.display())
        });
    assert!(
        out.status.success(),
        "DuckDB query failed ({}; `bash tools/setup.sh` installs duckdb): {}",
        py.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn parquet_exports_answer_a_trend_query_in_duckdb() {
    let tmp = tempfile::tempdir().unwrap();
    let demo = tmp.path().join("demo");
    // `demo` keeps its own store; the --store that ok_json passes goes unused.
    let summary = ok_json(
        tmp.path(),
        &["demo", "--quick", "--out", demo.to_str().unwrap()],
    );

    // What the store says, through the CLI: every track's measurements.
    let store = demo.join("store");
    let mut expected: BTreeMap<(String, String), (u64, f64)> = BTreeMap::new();
    for t in ok_json(&store, &["defects", "--asset", "demo-bridge"])
        .as_array()
        .unwrap()
    {
        let id = t["track"].to_string();
        let track = ok_json(
            &store,
            &["defects", "--asset", "demo-bridge", "--track", &id],
        );
        for m in track["measurements"].as_array().unwrap() {
            let key = (
                t["component"].as_str().unwrap().to_string(),
                m["epoch"].as_str().unwrap().to_string(),
            );
            let e = expected.entry(key).or_default();
            e.0 += 1;
            if t["class"] == "crack" {
                e.1 += m["length_mm"].as_f64().unwrap();
            }
        }
    }
    let rows = duckdb(&demo, TREND_SQL);
    let got: BTreeMap<(String, String), (u64, f64)> = rows
        .iter()
        .map(|r| {
            let key = (
                r["component"].as_str().unwrap().to_string(),
                r["date"].as_str().unwrap().to_string(),
            );
            (
                key,
                (
                    r["defects"].as_u64().unwrap(),
                    r["crack_length_mm"].as_f64().unwrap(),
                ),
            )
        })
        .collect();
    assert_eq!(got, expected);
    assert_eq!(got[&("deck".into(), "2027-07-15".into())], (2, 260.0));

    // The compliance report's own trend table says the same.
    let trends = duckdb(
        &demo,
        "SELECT component, strftime(date, '%Y-%m-%d') AS date, defects, crack_length_mm \
         FROM read_parquet('compliance/component_trends.parquet') ORDER BY component, date",
    );
    assert_eq!(trends, rows);

    let totals = &duckdb(&demo, DEDUCTION_SQL)[0];
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(demo.join("compliance/report.json")).unwrap())
            .unwrap();
    assert_eq!(totals["total"].as_f64(), report["total_deduction"].as_f64());
    assert_eq!(
        totals["total"].as_f64(),
        summary["total_deduction"].as_f64()
    );
    // Crack (CS2: 2027-01-15 + 120 d) 61 days and spall (CS2: 04-15 + 56 d) 35 days
    // overdue on 2027-07-15, at 1.0× and 2.0× the 4000 EUR daily charge.
    assert_eq!(
        totals["total"].as_f64(),
        Some(61.0 * 4000.0 + 35.0 * 2.0 * 4000.0)
    );
    assert_eq!(totals["overdue"].as_u64(), Some(2));
    assert_eq!(totals["breaches"].as_u64(), Some(1));

    // The next-state forecasts: the same rows as report.json, dates as dates.
    let forecasts = duckdb(
        &demo,
        "SELECT track_id, outlook, strftime(predicted, '%Y-%m-%d') AS predicted \
         FROM read_parquet('compliance/next_state_forecasts.parquet') ORDER BY track_id",
    );
    let expected: Vec<serde_json::Value> = report["forecasts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| serde_json::json!({"track_id": f["track_id"], "outlook": f["outlook"], "predicted": f["date"]}))
        .collect();
    assert!(
        !expected.is_empty(),
        "the demo's open defects have forecasts"
    );
    assert_eq!(forecasts, expected);
}
