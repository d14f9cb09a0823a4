//! What the Reports tests add to the fixture: requirements for both concessions
//! and `culvert-n`'s two epochs with a CS3 crack that stays unrepaired and
//! widens, so its compliance has one overdue defect with a deduction and a
//! next-state date worked out by hand, beside a spall outside the contract.

use twinvault_diagnose::compliance::spec::ConcessionSpec;
use twinvault_schema::api::{DiagnosisRequest, SearchRequest};
use twinvault_schema::record::{
    Defect, DefectClass, DefectSet, Epoch, Measurement, ObjectRef, TwinVersion,
};
use twinvault_store::NewVersion;

use super::{Fixture, OTHER, OWN, noon};

/// The crack's track on `culvert-n`.
pub const TRACK: u64 = 9;
/// The culvert's epochs: the crack is CS3 at both.
pub const EPOCHS: [&str; 2] = ["2027-01-01", "2027-03-01"];
/// Deadline 2027-01-01 + 28 days; overdue to 2027-03-01: 31 days × 1.5 × 1000.
pub const DEADLINE: &str = "2027-01-29";
pub const DAYS_OVERDUE: i64 = 31;
pub const DEDUCTION: f64 = 46_500.0;
/// The crack's width at each epoch: 0.2 mm in 59 days, 1.2381 mm a year.
pub const WIDTHS_MM: [f64; 2] = [0.6, 0.8];
/// 0.8 → 1.27 mm (MBEI 1130's CS3 bound) at that rate: 0.3796 years, 138.65
/// days after 2027-03-01, rounded to the day.
pub const CS3_ON: &str = "2027-07-18";
/// A spall on the barrel at the second epoch (spalling is not in the contract).
pub const SPALL: u64 = 10;

fn spec(id: &str) -> String {
    format!(
        r#"{{"id": "{id}", "start_date": "2027-01-01", "end_date": "2052-01-01",
        "currency": "EUR", "daily_availability_charge": 1000,
        "parties": [{{"name": "authority", "role": "authority"}}],
        "defect_requirements": [{{"category": "crack", "from_condition_state": 2,
            "response_days": 7, "rectification_days": 28, "deduction_factor": 1.5}}],
        "condition_floors": [], "handback": []}}"#
    )
}

/// Stores both concessions' requirements and the culvert's epochs.
pub fn seed(f: &Fixture) {
    for id in [OWN, OTHER] {
        let concession = ConcessionSpec::from_json(&spec(id), id).unwrap();
        f.store.put_concession(&concession, "setup").unwrap();
    }
    let mut parent: Option<ObjectRef> = None;
    for (date, width) in EPOCHS.into_iter().zip(WIDTHS_MM) {
        let epoch = Epoch {
            date: date.into(),
            ..Default::default()
        };
        f.store.add_epoch("culvert-n", &epoch, "setup").unwrap();
        let crack = Defect {
            track_id: TRACK,
            class: DefectClass::Crack as i32,
            component_id: "barrel".into(),
            measurement: Some(Measurement {
                length_mm: 400.0,
                max_width_mm: width,
                condition_state: 3,
                ..Default::default()
            }),
            ..Default::default()
        };
        let committed = f
            .store
            .commit(NewVersion {
                asset: "culvert-n",
                version: TwinVersion {
                    valid_time: noon(date),
                    parents: parent.iter().cloned().collect(),
                    ..Default::default()
                },
                branch: Some("main"),
                defects: Some(DefectSet {
                    epoch_date: date.into(),
                    defects: if date == EPOCHS[1] {
                        vec![crack, spall()]
                    } else {
                        vec![crack]
                    },
                }),
                actor: "setup",
            })
            .unwrap();
        parent = Some(committed.id.to_ref());
    }
}

fn spall() -> Defect {
    Defect {
        track_id: SPALL,
        class: DefectClass::Spalling as i32,
        component_id: "barrel".into(),
        measurement: Some(Measurement {
            length_mm: 120.0,
            depth_mm: 15.0,
            area_m2: 0.01,
            condition_state: 2,
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// Crack case `crack-rc-002` of the report cases: 0.3 mm wide, CS2 under MBEI 1130.
pub fn girder_crack() -> DiagnosisRequest {
    DiagnosisRequest {
        class: DefectClass::Crack as i32,
        material: "reinforced_concrete".into(),
        width_mm: Some(0.3),
        length_mm: Some(3100.0),
        component: "girder".into(),
        location: "web of girder G6, span 1, near the south bearing".into(),
        exposure: "XC2".into(),
        ..Default::default()
    }
}

/// A free-text search for the top `k`.
pub fn search(query: &str, k: u32) -> SearchRequest {
    SearchRequest {
        query: query.into(),
        k,
        ..Default::default()
    }
}
