//! The Concessions service: who the caller is, as its token says.

use tonic::{Request, Response, Status};
use twinvault_schema::api::concessions_server::Concessions;
use twinvault_schema::api::{WhoAmIRequest, WhoAmIResponse};

use super::auth::Caller;

#[derive(Debug, Clone, Default)]
pub struct ConcessionsService;

#[tonic::async_trait]
impl Concessions for ConcessionsService {
    async fn who_am_i(
        &self,
        request: Request<WhoAmIRequest>,
    ) -> Result<Response<WhoAmIResponse>, Status> {
        let t = Caller::of(&request)?.token;
        Ok(Response::new(WhoAmIResponse {
            token_id: t.id,
            concession_id: t.concession,
            role: t.role.to_string(),
            expires_at: t.expires_at,
        }))
    }
}
