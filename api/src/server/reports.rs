//! The Reports service: an asset's compliance report (what `twinvault report
//! compliance` evaluates, as messages and as its report.json) and the grounded,
//! verified diagnosis of one measured defect (what `report diagnosis --case`
//! reads, written by the grounded generator and checked by the verifier).

use serde_json::{Map, Value, json};
use tonic::{Request, Response, Status};
use twinvault_diagnose::analytics::growth::Model;
use twinvault_diagnose::analytics::next_state::NextStateForecast;
use twinvault_diagnose::compliance::ComplianceReport;
use twinvault_diagnose::report::{DefectInput, ReportBackend, diagnose};
use twinvault_schema::api::reports_server::Reports;
use twinvault_schema::api::{
    Citation, ComplianceRequest, ComplianceResponse, ConditionIndexPoint, DefectComplianceRow,
    DiagnosisRequest, DiagnosisResponse, NextStateForecast as ForecastMessage,
};
use twinvault_store::StoreError;

use super::auth::{Action, Caller};
use super::knowledge::class_name;
use super::status::{blocking, from_command, from_diagnose, from_store, invalid, required};
use super::{Shared, page};
use crate::commands::report::{self as command, evaluate_compliance};

#[derive(Debug, Clone)]
pub struct ReportsService(pub(crate) Shared);

/// `value` if it is an ISO 8601 date (empty: `None`).
fn date<'a>(field: &str, value: &'a str) -> Result<Option<&'a str>, Status> {
    if value.is_empty() {
        return Ok(None);
    }
    twinvault_schema::time::parse_date(value)
        .map_err(|e| invalid(field, format!("{value:?}: {e}")))?;
    Ok(Some(value))
}

fn forecast_message(f: &NextStateForecast) -> ForecastMessage {
    let text = |s: &Option<String>| s.clone().unwrap_or_default();
    ForecastMessage {
        track_id: f.track_id,
        class: f.class.clone(),
        component: f.component.clone(),
        current_state: u32::from(f.current_state),
        next_state: u32::from(f.next_state),
        outlook: f.outlook.as_str().to_string(),
        measure: text(&f.measure),
        threshold: f.threshold,
        last_value: f.last_value,
        model: f.model.map(Model::as_str).unwrap_or_default().to_string(),
        rate_per_year: f.rate_per_year,
        predicted: text(&f.date),
        earliest: text(&f.earliest),
        latest: text(&f.latest),
    }
}

/// One page of `r`: the defect rows after track `after` (in track order, as
/// the report lists them) and their forecasts; report.json on the first page.
fn compliance_message(
    r: &ComplianceReport,
    after: Option<u64>,
    size: usize,
) -> Result<ComplianceResponse, Status> {
    let text = |s: &Option<String>| s.clone().unwrap_or_default();
    let rest: Vec<_> = r
        .defects
        .iter()
        .filter(|d| after.is_none_or(|a| d.track_id > a))
        .collect();
    let page = &rest[..rest.len().min(size)];
    let next_page_token = match page.last() {
        Some(last) if rest.len() > page.len() => page::encode(&last.track_id.to_string()),
        _ => String::new(),
    };
    let defects = page.iter().map(|d| DefectComplianceRow {
        track_id: d.track_id,
        category: d.category.clone(),
        component: d.component.clone(),
        detected: d.detected.clone(),
        worst_condition_state: d.worst_condition_state,
        deadline: text(&d.deadline),
        rectified_on: text(&d.rectified_on),
        status: d.status.as_str().to_string(),
        days_overdue: d.days_overdue,
        deduction: d.deduction,
    });
    let forecasts = r
        .forecasts
        .iter()
        .filter(|f| page.iter().any(|d| d.track_id == f.track_id))
        .map(forecast_message);
    let condition = r.condition.iter().map(|p| ConditionIndexPoint {
        date: p.date.clone(),
        scope: p.scope.clone(),
        index: p.index,
        floor: p.floor,
        breached: p.breached,
    });
    let report_json = if after.is_none() {
        serde_json::to_string(r).map_err(|e| Status::internal(format!("report.json: {e}")))?
    } else {
        String::new()
    };
    Ok(ComplianceResponse {
        asset: r.asset.clone(),
        concession: r.concession.clone(),
        from: r.from.clone(),
        to: r.to.clone(),
        currency: r.currency.clone(),
        epochs: r.epochs.clone(),
        defects: defects.collect(),
        total_deduction: r.total_deduction,
        condition: condition.collect(),
        floor_breaches: r.floor_breaches as u32,
        notes: r.notes.clone(),
        report_json,
        forecasts: forecasts.collect(),
        next_page_token,
    })
}

/// The request as the JSON `DefectInput::from_value` checks field by field, so
/// the RPC refuses exactly what `report diagnosis --case` refuses.
fn defect_json(req: &DiagnosisRequest) -> Result<Value, Status> {
    let mut defect = Map::new();
    if let Some(class) = class_name(req.class)? {
        defect.insert("class".into(), class.into());
    }
    if !req.material.is_empty() {
        defect.insert("material".into(), req.material.clone().into());
    }
    let numbers = [
        ("width_mm", req.width_mm),
        ("length_mm", req.length_mm),
        ("depth_mm", req.depth_mm),
        ("extent_mm", req.extent_mm),
        ("spacing_mm", req.spacing_mm),
    ];
    for (field, value) in numbers.into_iter().filter_map(|(f, v)| Some((f, v?))) {
        // JSON has no NaN or infinity: refuse them here rather than drop them.
        let number = serde_json::Number::from_f64(value)
            .ok_or_else(|| invalid(field, format!("{value}: not a finite number")))?;
        defect.insert(field.into(), number.into());
    }
    if let Some(element) = req.element {
        defect.insert("element".into(), element.into());
    }
    if let Some(loss) = req.section_loss {
        defect.insert("section_loss".into(), loss.into());
    }
    let or_null = |s: &str| (!s.is_empty()).then(|| s.to_string());
    Ok(json!({
        "defect": defect,
        "component": or_null(&req.component),
        "location": req.location,
        "exposure": or_null(&req.exposure),
        "environment": or_null(&req.environment),
    }))
}

#[tonic::async_trait]
impl Reports for ReportsService {
    async fn compliance(
        &self,
        request: Request<ComplianceRequest>,
    ) -> Result<Response<ComplianceResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let (from, to) = (date("from", &req.from)?, date("to", &req.to)?);
        let (from, to) = (from.map(str::to_string), to.map(str::to_string));
        let after = page::decode(&req.page_token)?
            .map(|c| {
                c.parse::<u64>()
                    .map_err(|_| invalid("page_token", "not a token of this API"))
            })
            .transpose()?;
        let size = page::size(req.page_size);
        let store = self.0.store.clone();
        blocking(move || {
            let asset = caller.asset(&store, &req.asset, Action::Read)?;
            match store.concession(&asset.concession_id) {
                Err(StoreError::InvalidInput { .. }) => {
                    return Err(Status::failed_precondition(format!(
                        "concession {}: no requirements stored; run `twinvault concession create`",
                        asset.concession_id
                    )));
                }
                Err(e) => return Err(from_store(e)),
                Ok(_) => {}
            }
            let report = evaluate_compliance(
                &store,
                &command::ComplianceRequest {
                    asset: &req.asset,
                    concession: Some(&asset.concession_id),
                    from: from.as_deref(),
                    to: to.as_deref(),
                },
            )
            .map_err(from_command)?;
            compliance_message(&report, after, size).map(Response::new)
        })
        .await
    }

    async fn diagnosis(
        &self,
        request: Request<DiagnosisRequest>,
    ) -> Result<Response<DiagnosisResponse>, Status> {
        Caller::of(&request)?.may(Action::Read)?;
        let req = request.into_inner();
        let input =
            DefectInput::from_value(&defect_json(&req)?, "request").map_err(from_diagnose)?;
        let index = self.0.knowledge.clone();
        blocking(move || {
            let report = diagnose(
                &input,
                &ReportBackend::Grounded,
                &index.kb,
                index.retriever.as_ref(),
                None,
            )
            .map_err(from_diagnose)?;
            Ok(Response::new(DiagnosisResponse {
                condition_state: u32::from(report.condition_state),
                text: report.text(),
                risk: report.risk,
                citations: report
                    .citations
                    .into_iter()
                    .map(|c| Citation {
                        id: c.id,
                        standard: c.standard,
                        clause: c.clause,
                    })
                    .collect(),
                action: report.action,
                deadline_days: report.deadline_days,
                retrieved: report.retrieved,
                flags: report.flags,
            }))
        })
        .await
    }
}
