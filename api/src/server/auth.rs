//! Bearer tokens and the role matrix: an interceptor turns `authorization: Bearer
//! <token>` into a [`Caller`], and every handler asks the caller for its action
//! and asset before touching the store.

use tonic::{Request, Status};
use twinvault_schema::record::Asset;
use twinvault_store::{Role, Store, TokenCheck, TokenInfo};

use super::status::from_store;

/// What a handler is about to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Any query of the caller's concession.
    Read,
    /// Register an asset (the authority's).
    CreateAsset,
    /// Tag or name a version: the authority's approval.
    Approve,
    /// Upload and record inspection epochs (the concessionaire's).
    WriteEpochs,
    /// Submit and cancel compute jobs (the concessionaire's).
    RunJobs,
}

/// The role matrix: authority reads and approves, the concessionaire writes epochs
/// (and runs jobs), the auditor only reads.
pub fn allowed(role: Role, action: Action) -> bool {
    match action {
        Action::Read => true,
        Action::CreateAsset | Action::Approve => role == Role::Authority,
        Action::WriteEpochs | Action::RunJobs => role == Role::Concessionaire,
    }
}

/// The authenticated caller of one request.
#[derive(Debug, Clone)]
pub struct Caller {
    pub token: TokenInfo,
}

impl Caller {
    /// The caller of `request`, as the interceptor left it.
    pub fn of<T>(request: &Request<T>) -> Result<Self, Status> {
        request
            .extensions()
            .get::<Caller>()
            .cloned()
            .ok_or_else(|| Status::unauthenticated("authorization: no bearer token"))
    }

    /// The caller's identity as the audit chain records it.
    pub fn actor(&self) -> String {
        self.token.actor()
    }

    pub fn may(&self, action: Action) -> Result<(), Status> {
        if allowed(self.token.role, action) {
            Ok(())
        } else {
            Err(Status::permission_denied(format!(
                "role {} may not {action:?}",
                self.token.role
            )))
        }
    }

    /// Asset `slug`, if the caller may do `action` on it. An asset of another
    /// concession answers NOT_FOUND, word for word as a missing one does, so a
    /// token cannot even learn which slugs other concessions use.
    pub fn asset(&self, store: &Store, slug: &str, action: Action) -> Result<Asset, Status> {
        self.may(action)?;
        let not_found = || from_store(twinvault_store::StoreError::UnknownAsset(slug.into()));
        let asset = store.asset(slug).map_err(from_store)?;
        if asset.concession_id != self.token.concession {
            return Err(not_found());
        }
        Ok(asset)
    }
}

/// The interceptor: authenticates every call of the twinvault services.
#[derive(Debug, Clone)]
pub struct Authenticate {
    pub store: Store,
}

impl tonic::service::Interceptor for Authenticate {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        let header = request
            .metadata()
            .get("authorization")
            .ok_or_else(|| Status::unauthenticated("authorization: no bearer token"))?;
        let token = header
            .to_str()
            .ok()
            .and_then(|h| h.strip_prefix("Bearer "))
            .ok_or_else(|| Status::unauthenticated("authorization: expected `Bearer <token>`"))?;
        let now = chrono::Utc::now().timestamp();
        let info = match self.store.check_token(token, now).map_err(from_store)? {
            TokenCheck::Valid(info) => info,
            TokenCheck::Unknown => return Err(Status::unauthenticated("token: unknown")),
            TokenCheck::Expired(i) => {
                return Err(Status::unauthenticated(format!("token {}: expired", i.id)));
            }
            TokenCheck::Revoked(i) => {
                return Err(Status::unauthenticated(format!("token {}: revoked", i.id)));
            }
        };
        request.extensions_mut().insert(Caller { token: info });
        Ok(request)
    }
}
