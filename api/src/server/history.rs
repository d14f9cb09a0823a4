//! The History service: log (paginated), as-of, diff, a defect track's history
//! and trends (paginated) over the caller's assets, and tagging a version (the
//! authority's approval).

use tonic::{Request, Response, Status};
use twinvault_schema::ObjectId;
use twinvault_schema::api::history_server::History;
use twinvault_schema::api::{
    AsOfRequest, DefectChange, DiffRequest, DiffResponse, LogRequest, LogResponse,
    TagVersionRequest, TagVersionResponse, TrackHistoryRequest, TrackHistoryResponse, Trend,
    TrendsRequest, TrendsResponse, VersionInfo,
};
use twinvault_schema::record::DefectClass;
use twinvault_store::RefKind;

use super::Shared;
use super::auth::{Action, Caller};
use super::page;
use super::status::{blocking, from_store, invalid, required};
use super::trends::DateRange;

#[derive(Debug, Clone)]
pub struct HistoryService(pub(crate) Shared);

fn or_main(rev: &str) -> &str {
    if rev.is_empty() { "main" } else { rev }
}

/// A log cursor: the head the first page resolved (so pages do not shift when the
/// branch moves on) and how many versions came before.
fn log_cursor(token: &str) -> Result<Option<(String, usize)>, Status> {
    let Some(cursor) = page::decode(token)? else {
        return Ok(None);
    };
    let bad = || invalid("page_token", "not a log token of this API");
    let (head, offset) = cursor.split_once('.').ok_or_else(bad)?;
    let offset = offset.parse().map_err(|_| bad())?;
    ObjectId::from_slice(&hex::decode(head).map_err(|_| bad())?).map_err(|_| bad())?;
    Ok(Some((head.to_string(), offset)))
}

/// A trends cursor: the (class, component) of the last group sent.
fn trends_cursor(token: &str) -> Result<Option<(String, i32)>, Status> {
    let Some(cursor) = page::decode(token)? else {
        return Ok(None);
    };
    let bad = || invalid("page_token", "not a trends token of this API");
    let (class, component) = cursor.split_once(':').ok_or_else(bad)?;
    Ok(Some((
        component.to_string(),
        class.parse().map_err(|_| bad())?,
    )))
}

#[tonic::async_trait]
impl History for HistoryService {
    async fn log(&self, request: Request<LogRequest>) -> Result<Response<LogResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let size = page::size(req.page_size);
        let cursor = log_cursor(&req.page_token)?;
        let store = &self.0.store;
        // Index reads, in place (see `status::blocking`).
        caller.asset(store, &req.asset, Action::Read)?;
        let (head, offset) = match cursor {
            Some(c) => c,
            None => {
                let head = store.resolve(&req.asset, or_main(&req.rev));
                (head.map_err(from_store)?.to_hex(), 0)
            }
        };
        let log = store
            .log(&req.asset, &head, offset + size + 1)
            .map_err(from_store)?;
        let more = log.len() > offset + size;
        let versions = log
            .into_iter()
            .skip(offset)
            .take(size)
            .map(|(id, version)| VersionInfo {
                id: id.to_hex(),
                version: Some(version),
            })
            .collect();
        let next_page_token = if more {
            page::encode(&format!("{head}.{}", offset + size))
        } else {
            String::new()
        };
        Ok(Response::new(LogResponse {
            versions,
            next_page_token,
        }))
    }

    async fn as_of(&self, request: Request<AsOfRequest>) -> Result<Response<VersionInfo>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let time = twinvault_schema::time::parse_instant(required("time", &req.time)?)
            .map_err(|e| invalid("time", e))?;
        let store = &self.0.store;
        // Index reads, in place (see `status::blocking`).
        caller.asset(store, &req.asset, Action::Read)?;
        let (id, version) = store
            .as_of(&req.asset, time)
            .map_err(from_store)?
            .ok_or_else(|| {
                Status::not_found(format!(
                    "time: asset {:?} has no version at or before {}",
                    req.asset, req.time
                ))
            })?;
        Ok(Response::new(VersionInfo {
            id: id.to_hex(),
            version: Some(version),
        }))
    }

    async fn diff(&self, request: Request<DiffRequest>) -> Result<Response<DiffResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        required("from", &req.from)?;
        required("to", &req.to)?;
        let store = self.0.store.clone();
        blocking(move || {
            caller.asset(&store, &req.asset, Action::Read)?;
            let d = store
                .diff(&req.asset, &req.from, &req.to)
                .map_err(from_store)?;
            let change = |ids: &[u64], what: &str| {
                ids.iter()
                    .map(|t| DefectChange {
                        track_id: *t,
                        change: what.to_string(),
                    })
                    .collect::<Vec<_>>()
            };
            let mut defects = change(&d.defects_added, "added");
            defects.extend(change(&d.defects_removed, "removed"));
            defects.extend(change(&d.defects_changed, "changed"));
            Ok(Response::new(DiffResponse {
                changed_bricks: d.changed_bricks.unwrap_or_default(),
                total_bricks: d.total_bricks as u32,
                changed_tiles: d
                    .changed_tiles
                    .iter()
                    .map(|[x, y, z]| format!("{x},{y},{z}"))
                    .collect(),
                defects,
            }))
        })
        .await
    }

    async fn track_history(
        &self,
        request: Request<TrackHistoryRequest>,
    ) -> Result<Response<TrackHistoryResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        let store = &self.0.store;
        // Index reads, in place (see `status::blocking`).
        caller.asset(store, &req.asset, Action::Read)?;
        let (track, measurements) = store
            .track_history(&req.asset, req.track_id)
            .map_err(from_store)?;
        Ok(Response::new(TrackHistoryResponse {
            track: Some(track),
            measurements,
        }))
    }

    async fn tag_version(
        &self,
        request: Request<TagVersionRequest>,
    ) -> Result<Response<TagVersionResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        required("name", &req.name)?;
        let store = self.0.store.clone();
        blocking(move || {
            caller.asset(&store, &req.asset, Action::Approve)?;
            let kind = if req.named {
                RefKind::Name
            } else {
                RefKind::Tag
            };
            let target = store
                .set_ref(
                    &req.asset,
                    kind,
                    &req.name,
                    or_main(&req.rev),
                    &caller.actor(),
                )
                .map_err(from_store)?;
            Ok(Response::new(TagVersionResponse {
                target: target.to_hex(),
            }))
        })
        .await
    }

    async fn trends(
        &self,
        request: Request<TrendsRequest>,
    ) -> Result<Response<TrendsResponse>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("asset", &req.asset)?;
        for (field, date) in [("from", &req.from), ("to", &req.to)] {
            if !date.is_empty() {
                twinvault_schema::time::parse_date(date).map_err(|e| invalid(field, e))?;
            }
        }
        let class = DefectClass::try_from(req.class)
            .map_err(|_| invalid("class", format!("{}: not a defect class", req.class)))?;
        let size = page::size(req.page_size);
        let after = trends_cursor(&req.page_token)?;
        // Index reads, in place (see `status::blocking`); a cache miss is not.
        let store = &self.0.store;
        caller.asset(store, &req.asset, Action::Read)?;
        let range = DateRange {
            from: req.from,
            to: req.to,
        };
        let generation = store.audit_len().map_err(from_store)?;
        let all = match self.0.trends.get(&req.asset, &range, generation) {
            Some(all) => all,
            None => {
                let (shared, asset) = (self.0.clone(), req.asset.clone());
                blocking(move || {
                    let (trends, store) = (&shared.trends, &shared.store);
                    trends
                        .compute(store, &asset, &range, generation)
                        .map_err(from_store)
                })
                .await?
            }
        };
        let after = after.as_ref().map(|(c, k)| (c.as_str(), *k));
        let mut trends: Vec<Trend> = all
            .iter()
            .filter(|t| req.component.is_empty() || t.component_id == req.component)
            .filter(|t| class == DefectClass::Unspecified || t.class == req.class)
            .filter(|t| after.is_none_or(|a| (t.component_id.as_str(), t.class) > a))
            .take(size + 1)
            .cloned()
            .collect();
        let next_page_token = if trends.len() > size {
            trends.truncate(size);
            let last = &trends[size - 1];
            page::encode(&format!("{}:{}", last.class, last.component_id))
        } else {
            String::new()
        };
        Ok(Response::new(TrendsResponse {
            trends,
            next_page_token,
        }))
    }
}
