//! Trends on loopback: per component and class, per epoch, with growth rates,
//! filtered and paginated, and refreshed after a commit.

mod server_support;

use server_support::{OWN, authed, fixture, noon};
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::*;
use twinvault_schema::record::{Defect, DefectClass, DefectSet, Measurement, TwinVersion};
use twinvault_store::{NewVersion, RefKind, Role};

fn defect(track_id: u64, class: DefectClass, component: &str, length_mm: f64) -> Defect {
    Defect {
        track_id,
        class: class as i32,
        component_id: component.into(),
        measurement: Some(Measurement {
            length_mm,
            condition_state: 2,
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn trends_of(asset: &str) -> TrendsRequest {
    TrendsRequest {
        asset: asset.into(),
        ..Default::default()
    }
}

#[tokio::test]
async fn trends_per_component_and_class_paginate_and_follow_new_epochs() {
    let f = fixture(None).await;
    let token = f.token(OWN, Role::Auditor);
    let mut history = HistoryClient::new(f.channel().await);
    let got = history
        .trends(authed(trends_of("bridge-n"), token))
        .await
        .unwrap()
        .into_inner();
    // The fixture's one deck crack: 10, 20, 30 mm a quarter apart.
    let [deck] = got.trends.as_slice() else {
        panic!("{got:#?}")
    };
    assert_eq!(
        (deck.component_id.as_str(), deck.class()),
        ("deck", DefectClass::Crack)
    );
    let lengths: Vec<f64> = deck.epochs.iter().map(|e| e.total_length_mm).collect();
    assert_eq!(lengths, [10.0, 20.0, 30.0]);
    assert!(deck.epochs.iter().all(|e| e.count == 1));
    let growth = deck.growth.unwrap();
    assert_eq!(growth.tracks_fitted, 1);
    // 20 mm over 181 days.
    let rate = 20.0 / (181.0 / 365.2425);
    assert!(
        (growth.median_length_mm_per_year - rate).abs() < 0.01,
        "{growth:?}"
    );
    assert!(
        (growth.total_length_mm_per_year - rate).abs() < 0.01,
        "{growth:?}"
    );

    // A fourth epoch adds a deck crack, a deck spall and a girder crack.
    let head = f
        .store
        .get_ref("bridge-n", RefKind::Branch, "main")
        .unwrap();
    let defects = vec![
        defect(7, DefectClass::Crack, "deck", 35.0),
        defect(8, DefectClass::Crack, "deck", 5.0),
        defect(9, DefectClass::Spalling, "deck", 40.0),
        defect(10, DefectClass::Crack, "girder-1", 12.0),
    ];
    f.store
        .commit(NewVersion {
            asset: "bridge-n",
            version: TwinVersion {
                valid_time: noon("2027-10-01"),
                parents: head.iter().map(|h| h.to_ref()).collect(),
                ..Default::default()
            },
            branch: Some("main"),
            defects: Some(DefectSet {
                epoch_date: "2027-10-01".into(),
                defects,
            }),
            actor: "setup",
        })
        .unwrap();
    let mut groups = Vec::new();
    let mut page_token = String::new();
    loop {
        let request = TrendsRequest {
            page_size: 2,
            page_token,
            ..trends_of("bridge-n")
        };
        let page = history
            .trends(authed(request, token))
            .await
            .unwrap()
            .into_inner();
        assert!(page.trends.len() <= 2);
        groups.extend(page.trends);
        if page.next_page_token.is_empty() {
            break;
        }
        page_token = page.next_page_token;
    }
    let keys: Vec<(&str, DefectClass)> = groups
        .iter()
        .map(|t| (t.component_id.as_str(), t.class()))
        .collect();
    assert_eq!(
        keys,
        [
            ("deck", DefectClass::Crack),
            ("deck", DefectClass::Spalling),
            ("girder-1", DefectClass::Crack)
        ]
    );
    let last = groups[0].epochs.last().unwrap();
    assert_eq!((last.epoch_date.as_str(), last.count), ("2027-10-01", 2));
    assert_eq!(
        (last.total_length_mm, last.worst_condition_state),
        (40.0, 2)
    );

    // Filters: one class, one component, a date range.
    let request = TrendsRequest {
        class: DefectClass::Crack as i32,
        component: "deck".into(),
        from: "2027-04-01".into(),
        to: "2027-07-01".into(),
        ..trends_of("bridge-n")
    };
    let got = history
        .trends(authed(request, token))
        .await
        .unwrap()
        .into_inner();
    let dates: Vec<&str> = got.trends[0]
        .epochs
        .iter()
        .map(|e| e.epoch_date.as_str())
        .collect();
    assert_eq!(
        (got.trends.len(), dates),
        (1, vec!["2027-04-01", "2027-07-01"])
    );
}
