//! A real store in a temporary folder with two concessions, tokens of every role,
//! and a real server on 127.0.0.1:0, for the `server_*` tests.
#![allow(dead_code)]

pub mod jobs;
pub mod matrix;
pub mod reports;
pub mod upload;

use std::collections::BTreeMap;

use tonic::Request;
use tonic::transport::Channel;
use twinvault_api::server::{self, Running};
use twinvault_schema::record::{
    AssetKind, Defect, DefectClass, DefectSet, Measurement, ObjectRef, TwinVersion,
};
use twinvault_store::{NewVersion, Role, Store};

pub const OWN: &str = "c-north";
pub const OTHER: &str = "c-south";
pub const ROLES: [Role; 3] = [Role::Authority, Role::Concessionaire, Role::Auditor];

#[derive(Debug)]
pub struct Fixture {
    pub dir: tempfile::TempDir,
    pub store: Store,
    pub running: Running,
    /// A token per (concession, role).
    pub tokens: BTreeMap<(&'static str, &'static str), String>,
    /// Versions of `bridge-n` on main, oldest first.
    pub versions: Vec<String>,
}

impl Fixture {
    pub fn token(&self, concession: &'static str, role: Role) -> &str {
        &self.tokens[&(concession, role.as_str())]
    }

    pub async fn channel(&self) -> Channel {
        Channel::from_shared(format!("http://{}", self.running.addr))
            .unwrap()
            .connect()
            .await
            .unwrap()
    }

    /// Audit entries whose actor is `actor`, as (action, subject).
    pub fn audit_by(&self, actor_prefix: &str) -> Vec<(String, String)> {
        self.store
            .audit_entries(0, 10_000)
            .unwrap()
            .into_iter()
            .filter(|(e, _)| e.actor.starts_with(actor_prefix))
            .map(|(e, _)| (e.action, e.subject))
            .collect()
    }
}

/// `message` with `authorization: Bearer token`.
pub fn authed<T>(message: T, token: &str) -> Request<T> {
    let mut request = Request::new(message);
    request
        .metadata_mut()
        .insert("authorization", format!("Bearer {token}").parse().unwrap());
    request
}

fn defects(date: &str, length_mm: f64) -> DefectSet {
    DefectSet {
        epoch_date: date.into(),
        defects: vec![Defect {
            track_id: 7,
            class: DefectClass::Crack as i32,
            component_id: "deck".into(),
            measurement: Some(Measurement {
                length_mm,
                ..Default::default()
            }),
            ..Default::default()
        }],
    }
}

/// Day `date` at noon UTC.
pub fn noon(date: &str) -> i64 {
    twinvault_schema::time::parse_instant(&format!("{date}T12:00:00Z")).unwrap()
}

/// Builds the store: `bridge-n` (own concession, three versions, one defect track),
/// `bridge-s` (the other concession, one version), and serves it.
pub async fn fixture(tls: Option<tonic::transport::Identity>) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::init(dir.path().join("store")).unwrap();
    for (slug, concession) in [("bridge-n", OWN), ("bridge-s", OTHER), ("culvert-n", OWN)] {
        store
            .create_asset(slug, AssetKind::Bridge, slug, "setup")
            .unwrap();
        store
            .set_asset_concession(slug, concession, "setup")
            .unwrap();
    }
    let mut versions = Vec::new();
    let mut parent: Option<ObjectRef> = None;
    for (i, date) in ["2027-01-01", "2027-04-01", "2027-07-01"]
        .iter()
        .enumerate()
    {
        let committed = store
            .commit(NewVersion {
                asset: "bridge-n",
                version: TwinVersion {
                    valid_time: noon(date),
                    message: format!("epoch {date}"),
                    parents: parent.iter().cloned().collect(),
                    ..Default::default()
                },
                branch: Some("main"),
                defects: Some(defects(date, 10.0 * (i + 1) as f64)),
                actor: "setup",
            })
            .unwrap();
        parent = Some(committed.id.to_ref());
        versions.push(committed.id.to_hex());
    }
    store
        .commit(NewVersion {
            asset: "bridge-s",
            version: TwinVersion {
                valid_time: noon("2027-02-01"),
                ..Default::default()
            },
            branch: Some("main"),
            defects: Some(defects("2027-02-01", 3.0)),
            actor: "setup",
        })
        .unwrap();
    let mut tokens = BTreeMap::new();
    for concession in [OWN, OTHER] {
        for role in ROLES {
            let (_, secret) = store.create_token(concession, role, None, "setup").unwrap();
            tokens.insert((concession, role.as_str()), secret);
        }
    }
    let running = server::start(store.clone(), "127.0.0.1:0".parse().unwrap(), tls)
        .await
        .unwrap();
    Fixture {
        dir,
        store,
        running,
        tokens,
        versions,
    }
}
