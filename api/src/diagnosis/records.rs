//! The diagnosis chain's values as the store and the report writer take them:
//! a measured defect as a report input, and the epoch's defects with their
//! reports as a DefectSet committed on main.

use twinvault_diagnose::DefectClass;
use twinvault_diagnose::quantify::DefectMeasurement;
use twinvault_diagnose::rate::{Case, material_and_element};
use twinvault_diagnose::report::{DefectInput, Diagnosis, Method};
use twinvault_diagnose::track::TrackState;
use twinvault_schema::ObjectId;
use twinvault_schema::record::{
    self as rec, Asset, DefectDiagnosis, DefectSet, JobSpec, Measurement, Metric, Parameter,
    TwinVersion, Vec3,
};
use twinvault_schema::time::{date_to_unix, parse_date};
use twinvault_store::{Committed, NewVersion, RefKind, Store};

use super::association::{Assigned, class_record};
use super::{DiagnoseRequest, DiagnosedDefect};

/// One defect of the epoch with its track and its verified report.
#[derive(Debug, Clone)]
pub struct Diagnosed {
    pub assigned: Assigned,
    pub measurement: DefectMeasurement,
    pub source_image: String,
    pub report: Diagnosis,
}

/// The component kind the knowledge base speaks of: `girder_2` → `girder`,
/// `pier_cap` → `pier`, a tunnel's walls, floor and ceiling → `tunnel_lining`.
fn component_kind(id: &str) -> String {
    const KINDS: [(&str, &str); 8] = [
        ("girder", "girder"),
        ("pier", "pier"),
        ("column", "pier"),
        ("abutment", "abutment"),
        ("deck", "deck"),
        ("wall", "tunnel_lining"),
        ("ceiling", "tunnel_lining"),
        ("floor", "tunnel_lining"),
    ];
    KINDS
        .iter()
        .find(|(prefix, _)| id.starts_with(prefix))
        .map_or_else(|| id.to_string(), |(_, kind)| kind.to_string())
}

/// The report input of measured defect `m`, tracked as `track_id`.
pub fn defect_input(
    asset: &Asset,
    track_id: u64,
    m: &DefectMeasurement,
    image: &str,
) -> DefectInput {
    let component = m.component.clone().unwrap_or_default();
    let (material, element) = material_and_element(&asset.components, &component);
    let mut case = Case {
        class: m.class.as_str().to_string(),
        material,
        element,
        ..Default::default()
    };
    match m.class {
        DefectClass::Spalling => {
            case.depth_mm = Some(m.depth_mm);
            case.extent_mm = Some(m.length_mm);
        }
        _ => {
            case.width_mm = Some(m.max_width_mm);
            case.length_mm = Some(m.length_mm);
        }
    }
    let [x, y, z] = m.centroid;
    DefectInput {
        id: format!("track {track_id}"),
        defect: case,
        component: component_kind(&component),
        location: format!("{component} at x {x:.2} m, y {y:.2} m, z {z:.2} m (image {image})"),
        exposure: None,
        environment: None,
    }
}

fn vec3(v: [f64; 3]) -> Vec3 {
    Vec3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn state_name(s: TrackState) -> &'static str {
    match s {
        TrackState::New => "new",
        TrackState::Growing => "growing",
        TrackState::Stable => "stable",
        TrackState::Repaired => "repaired",
    }
}

fn defect_record(d: &Diagnosed, date: &str) -> rec::Defect {
    let (m, r) = (&d.measurement, &d.report);
    let diagnosis = DefectDiagnosis {
        method: match r.method {
            Method::Chat => "chat",
            _ => "grounded",
        }
        .into(),
        condition_state: r.condition_state_label(),
        risk: r.risk.clone(),
        citations: r
            .citations
            .iter()
            .map(|c| rec::CitedProvision {
                id: c.id.clone(),
                standard: c.standard.clone(),
                clause: c.clause.clone(),
            })
            .collect(),
        action: r.action.clone(),
        deadline_days: r.deadline_days.unwrap_or(0),
        text: r.text(),
        flags: r.flags.clone(),
        track_state: state_name(d.assigned.state).into(),
    };
    rec::Defect {
        track_id: d.assigned.track_id,
        class: class_record(m.class) as i32,
        component_id: m.component.clone().unwrap_or_default(),
        measurement: Some(Measurement {
            track_id: d.assigned.track_id,
            epoch_date: date.into(),
            length_mm: m.length_mm,
            max_width_mm: m.max_width_mm,
            mean_width_mm: m.mean_width_mm,
            area_m2: m.area_m2,
            depth_mm: m.depth_mm,
            volume_m3: m.volume_m3,
            condition_state: u32::from(r.condition_state),
            position: Some(vec3(m.centroid)),
            bbox_min: Some(vec3(m.bbox_min)),
            bbox_max: Some(vec3(m.bbox_max)),
            diagnosis: Some(diagnosis),
        }),
        mask: None,
        source_image: d.source_image.clone(),
    }
}

/// Commits the epoch's defects on main, the twin's field, mesh and points
/// carried over from main's head.
pub fn commit(
    store: &Store,
    req: &DiagnoseRequest<'_>,
    diagnosed: &[Diagnosed],
) -> anyhow::Result<Committed> {
    let (epoch_id, _) = store.epoch(req.asset, req.epoch)?;
    let head = store.get_ref(req.asset, RefKind::Branch, "main")?;
    let parent = head.map(|id| store.version(&id)).transpose()?;
    let backend = match req.backend {
        twinvault_diagnose::report::ReportBackend::Grounded => "grounded",
        twinvault_diagnose::report::ReportBackend::Chat(_) => "chat",
    };
    let param = |name: &str, value: &str| Parameter {
        name: name.into(),
        value: value.into(),
    };
    let version = TwinVersion {
        parents: head.iter().map(ObjectId::to_ref).collect(),
        epoch: Some(epoch_id.to_ref()),
        field: parent.as_ref().and_then(|p| p.field.clone()),
        mesh: parent.as_ref().and_then(|p| p.mesh.clone()),
        points: parent.as_ref().and_then(|p| p.points.clone()),
        job: Some(JobSpec {
            kind: "diagnose".into(),
            inputs: vec![epoch_id.to_ref()],
            parameters: vec![
                param("segmentation", req.segmenter.name()),
                param("coordinates", "synthetic ground truth"),
                param("retriever", req.knowledge.name()),
                param("report_backend", backend),
                param("verifier", "on"),
            ],
            code_version: twinvault_compute::CODE_VERSION.into(),
            seed: 0,
        }),
        metrics: vec![Metric {
            name: "defects".into(),
            value: diagnosed.len() as f64,
            unit: String::new(),
        }],
        author: req.actor.into(),
        valid_time: date_to_unix(parse_date(req.epoch)?),
        message: format!(
            "diagnosis of epoch {}: {} defects",
            req.epoch,
            diagnosed.len()
        ),
        ..Default::default()
    };
    Ok(store.commit(NewVersion {
        asset: req.asset,
        version,
        branch: Some("main"),
        defects: Some(DefectSet {
            epoch_date: req.epoch.into(),
            defects: diagnosed
                .iter()
                .map(|d| defect_record(d, req.epoch))
                .collect(),
        }),
        actor: req.actor,
    })?)
}

/// A defect as the command prints it.
pub fn summary(d: &Diagnosed) -> DiagnosedDefect {
    let (m, r) = (&d.measurement, &d.report);
    DiagnosedDefect {
        track_id: d.assigned.track_id,
        class: m.class,
        component: m.component.clone().unwrap_or_default(),
        state: d.assigned.state,
        condition_state: r.condition_state_label(),
        length_mm: m.length_mm,
        max_width_mm: m.max_width_mm,
        depth_mm: m.depth_mm,
        area_m2: m.area_m2,
        deadline_days: r.deadline_days,
        citations: r.citation_ids(),
        source_image: d.source_image.clone(),
    }
}
