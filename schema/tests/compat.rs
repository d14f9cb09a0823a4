//! Year-30 compatibility: field numbers are never reused, and records written by an
//! older schema still decode.
//!
//! `protos/FIELDS.lock` lists every published field as `message.field = number`.
//! Run with `TWINVAULT_BLESS=1` to append fields you added; changing or removing a
//! line is what this test exists to refuse.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use prost::Message;
use prost_types::FileDescriptorSet;
use twinvault_schema::record::{
    DefectClass, DefectSet, Measurement, ObjectRef, RecordKind, TwinVersion,
};
use twinvault_schema::{FILE_DESCRIPTOR_SET, SCHEMA_VERSION, decode_record, encode_record};

fn manifest_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

struct MessageFields {
    fields: BTreeMap<String, i32>,
    reserved_numbers: Vec<(i32, i32)>,
    reserved_names: BTreeSet<String>,
}

fn current_messages() -> BTreeMap<String, MessageFields> {
    let set = FileDescriptorSet::decode(FILE_DESCRIPTOR_SET).unwrap();
    let mut out = BTreeMap::new();
    for file in set.file {
        let package = file.package().to_string();
        for message in file.message_type {
            let name = format!("{package}.{}", message.name());
            out.insert(
                name,
                MessageFields {
                    fields: message
                        .field
                        .iter()
                        .map(|f| (f.name().to_string(), f.number()))
                        .collect(),
                    reserved_numbers: message
                        .reserved_range
                        .iter()
                        .map(|r| (r.start(), r.end()))
                        .collect(),
                    reserved_names: message.reserved_name.iter().cloned().collect(),
                },
            );
        }
    }
    out
}

fn current_lock_lines(messages: &BTreeMap<String, MessageFields>) -> Vec<String> {
    let mut lines = Vec::new();
    for (message, m) in messages {
        for (field, number) in &m.fields {
            lines.push(format!("{message}.{field} = {number}"));
        }
    }
    lines
}

fn parse_lock_line(line: &str) -> (String, String, i32) {
    let (path, number) = line.split_once(" = ").expect("lock line: `msg.field = n`");
    let (message, field) = path.rsplit_once('.').expect("lock line names a field");
    (
        message.to_string(),
        field.to_string(),
        number.parse().expect("field number"),
    )
}

#[test]
fn field_numbers_are_never_reused() {
    let lock_path = manifest_path("protos/FIELDS.lock");
    let lock = std::fs::read_to_string(&lock_path).unwrap_or_default();
    let locked: Vec<&str> = lock
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .collect();
    let messages = current_messages();
    let mut problems = Vec::new();
    let mut numbers_seen = BTreeMap::new();
    for line in &locked {
        let (message, field, number) = parse_lock_line(line);
        if let Some(other) = numbers_seen.insert((message.clone(), number), field.clone()) {
            problems.push(format!(
                "{message}: number {number} locked twice ({other}, {field})"
            ));
        }
        let Some(m) = messages.get(&message) else {
            problems.push(format!(
                "{message} was removed; keep it (deprecated) instead"
            ));
            continue;
        };
        match m.fields.get(&field) {
            Some(n) if *n == number => {}
            Some(n) => problems.push(format!("{message}.{field} renumbered {number} -> {n}")),
            None => {
                let reserved = m
                    .reserved_numbers
                    .iter()
                    .any(|(start, end)| (*start..*end).contains(&number));
                if !(reserved && m.reserved_names.contains(&field)) {
                    problems.push(format!(
                        "{message}.{field} = {number} removed without `reserved {number}; reserved \"{field}\";`"
                    ));
                }
            }
        }
    }
    // A current field whose number was locked under another name is a reuse.
    for (message, m) in &messages {
        for (field, number) in &m.fields {
            if let Some(locked_name) = numbers_seen.get(&(message.clone(), *number))
                && locked_name != field
            {
                problems.push(format!(
                    "{message}: number {number} reused by {field} (was {locked_name})"
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "schema compatibility broken:\n{}",
        problems.join("\n")
    );

    let locked_set: BTreeSet<&str> = locked.iter().copied().collect();
    let missing: Vec<String> = current_lock_lines(&messages)
        .into_iter()
        .filter(|l| !locked_set.contains(l.as_str()))
        .collect();
    if missing.is_empty() {
        return;
    }
    if std::env::var_os("TWINVAULT_BLESS").is_some() {
        let mut text = lock;
        if text.is_empty() {
            text.push_str("# Every published field of the stored records and API. Append only.\n");
        }
        for line in &missing {
            text.push_str(line);
            text.push('\n');
        }
        std::fs::write(&lock_path, text).unwrap();
    } else {
        panic!(
            "new fields are not in protos/FIELDS.lock; rerun with TWINVAULT_BLESS=1 to add:\n{}",
            missing.join("\n")
        );
    }
}

/// The version record of the first schema release, as the fixture holds it.
fn fixture_version() -> TwinVersion {
    TwinVersion {
        asset_id: vec![7; 16],
        parents: vec![ObjectRef { hash: vec![1; 32] }],
        epoch: Some(ObjectRef { hash: vec![2; 32] }),
        field: Some(ObjectRef { hash: vec![3; 32] }),
        author: "inspector@authority".into(),
        valid_time: 1_806_537_600,
        message: "epoch 2027-04-01 absorbed".into(),
        ..Default::default()
    }
}

fn fixture_defects() -> DefectSet {
    DefectSet {
        epoch_date: "2027-04-01".into(),
        defects: vec![twinvault_schema::record::Defect {
            track_id: 42,
            class: DefectClass::Crack as i32,
            component_id: "deck-1".into(),
            measurement: Some(Measurement {
                track_id: 42,
                epoch_date: "2027-04-01".into(),
                length_mm: 812.5,
                max_width_mm: 0.35,
                condition_state: 2,
                ..Default::default()
            }),
            ..Default::default()
        }],
    }
}

#[test]
fn records_of_schema_v1_still_decode() {
    let dir = manifest_path("tests/fixtures");
    let cases: [(&str, Vec<u8>); 2] = [
        ("twin_version.v1.bin", encode_record(&fixture_version())),
        ("defect_set.v1.bin", encode_record(&fixture_defects())),
    ];
    if std::env::var_os("TWINVAULT_BLESS").is_some() {
        for (name, bytes) in &cases {
            let path = dir.join(name);
            if !path.exists() {
                std::fs::write(path, bytes).unwrap();
            }
        }
    }
    let version_bytes = std::fs::read(dir.join("twin_version.v1.bin")).unwrap();
    let version: TwinVersion = decode_record(&version_bytes).unwrap();
    assert_eq!(version, fixture_version());
    let defect_bytes = std::fs::read(dir.join("defect_set.v1.bin")).unwrap();
    let defects: DefectSet = decode_record(&defect_bytes).unwrap();
    assert_eq!(defects, fixture_defects());
}

#[test]
fn unknown_fields_of_a_newer_minor_writer_are_skipped() {
    // A writer that added field 99 to Epoch within the same schema version.
    let mut body = twinvault_schema::record::Epoch {
        date: "2030-01-01".into(),
        ..Default::default()
    }
    .encode_to_vec();
    prost::encoding::string::encode(99, &"future".to_string(), &mut body);
    let bytes = twinvault_schema::record::Record {
        schema_version: SCHEMA_VERSION,
        kind: RecordKind::Epoch as i32,
        body,
    }
    .encode_to_vec();
    let epoch: twinvault_schema::record::Epoch = decode_record(&bytes).unwrap();
    assert_eq!(epoch.date, "2030-01-01");
}
