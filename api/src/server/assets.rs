//! The Assets service: list (paginated) and get within the caller's concession,
//! and register a new one under it.

use tonic::{Request, Response, Status};
use twinvault_schema::api::assets_server::Assets;
use twinvault_schema::api::{
    CreateAssetRequest, GetAssetRequest, ListAssetsRequest, ListAssetsResponse,
};
use twinvault_schema::record::{Asset, AssetKind};

use super::Shared;
use super::auth::{Action, Caller};
use super::page;
use super::status::{blocking, from_store, invalid, required};

#[derive(Debug, Clone)]
pub struct AssetsService(pub(crate) Shared);

#[tonic::async_trait]
impl Assets for AssetsService {
    async fn list_assets(
        &self,
        request: Request<ListAssetsRequest>,
    ) -> Result<Response<ListAssetsResponse>, Status> {
        let caller = Caller::of(&request)?;
        caller.may(Action::Read)?;
        let req = request.into_inner();
        let size = page::size(req.page_size);
        let after = page::decode(&req.page_token)?;
        let store = self.0.store.clone();
        blocking(move || {
            // Slug order is the index's order, so a cursor is the last slug sent.
            let mut assets: Vec<Asset> = store
                .assets()
                .map_err(from_store)?
                .into_iter()
                .filter(|a| a.concession_id == caller.token.concession)
                .filter(|a| after.as_deref().is_none_or(|after| a.slug.as_str() > after))
                .take(size + 1)
                .collect();
            let next_page_token = if assets.len() > size {
                assets.truncate(size);
                page::encode(&assets[size - 1].slug)
            } else {
                String::new()
            };
            Ok(Response::new(ListAssetsResponse {
                assets,
                next_page_token,
            }))
        })
        .await
    }

    async fn get_asset(
        &self,
        request: Request<GetAssetRequest>,
    ) -> Result<Response<Asset>, Status> {
        let caller = Caller::of(&request)?;
        let req = request.into_inner();
        required("slug", &req.slug)?;
        let store = self.0.store.clone();
        blocking(move || {
            caller
                .asset(&store, &req.slug, Action::Read)
                .map(Response::new)
        })
        .await
    }

    async fn create_asset(
        &self,
        request: Request<CreateAssetRequest>,
    ) -> Result<Response<Asset>, Status> {
        let caller = Caller::of(&request)?;
        caller.may(Action::CreateAsset)?;
        let req = request.into_inner();
        required("slug", &req.slug)?;
        let kind = AssetKind::try_from(req.kind)
            .ok()
            .filter(|k| *k != AssetKind::Unspecified)
            .ok_or_else(|| invalid("kind", format!("{}: not an asset kind", req.kind)))?;
        let store = self.0.store.clone();
        blocking(move || {
            let actor = caller.actor();
            let name = if req.name.is_empty() {
                &req.slug
            } else {
                &req.name
            };
            store
                .create_asset(&req.slug, kind, name, &actor)
                .map_err(from_store)?;
            let asset = store
                .set_asset_concession(&req.slug, &caller.token.concession, &actor)
                .map_err(from_store)?;
            Ok(Response::new(asset))
        })
        .await
    }
}
