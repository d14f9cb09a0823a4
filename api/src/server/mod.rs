//! The gRPC server: the twinvault services behind bearer-token authentication,
//! gRPC health and reflection, optionally over TLS, on one tokio listener.

mod assets;
pub mod auth;
mod concessions;
mod epochs;
mod history;
mod jobs;
mod knowledge;
mod page;
mod reports;
mod runner;
mod staging;
mod status;
pub mod tls;
mod trends;

use std::net::SocketAddr;
use std::sync::Arc;

use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tonic::transport::server::TcpIncoming;
use tonic::transport::{Identity, Server};
use twinvault_schema::api::assets_server::AssetsServer;
use twinvault_schema::api::concessions_server::ConcessionsServer;
use twinvault_schema::api::epochs_server::EpochsServer;
use twinvault_schema::api::history_server::HistoryServer;
use twinvault_schema::api::jobs_server::JobsServer;
use twinvault_schema::api::knowledge_server::KnowledgeServer;
use twinvault_schema::api::reports_server::ReportsServer;
use twinvault_store::Store;

pub use knowledge::{KnowledgeBackend, MAX_K};
pub use staging::{MAX_CHUNK, MAX_FILE};

/// What every service shares.
#[derive(Debug, Clone)]
pub(crate) struct Shared {
    store: Store,
    uploads: staging::Active,
    jobs: Arc<runner::Runner>,
    trends: Arc<trends::TrendsCache>,
    knowledge: Arc<knowledge::KnowledgeIndex>,
}

/// The twinvault services' full names, as health checks and reflection list them.
pub const SERVICES: [&str; 7] = [
    "twinvault.api.v1.Assets",
    "twinvault.api.v1.History",
    "twinvault.api.v1.Concessions",
    "twinvault.api.v1.Epochs",
    "twinvault.api.v1.Jobs",
    "twinvault.api.v1.Knowledge",
    "twinvault.api.v1.Reports",
];

/// A server running in the background until [`Running::shutdown`] or drop.
#[derive(Debug)]
pub struct Running {
    pub addr: SocketAddr,
    stop: Option<oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<Result<(), tonic::transport::Error>>,
}

impl Running {
    /// Stops accepting, lets calls in flight finish, and waits.
    pub async fn shutdown(mut self) -> anyhow::Result<()> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        (&mut self.task).await??;
        Ok(())
    }

    /// Serves until the server fails (or forever).
    pub async fn wait(mut self) -> anyhow::Result<()> {
        (&mut self.task).await??;
        Ok(())
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

/// Binds `addr` (port 0 picks a free one) and serves `store` on it, over TLS when
/// `tls` is given, with BM25 answering Knowledge.Search. Must be called inside a
/// tokio runtime.
pub async fn start(
    store: Store,
    addr: SocketAddr,
    tls: Option<Identity>,
) -> anyhow::Result<Running> {
    start_with(store, addr, tls, KnowledgeBackend::Bm25).await
}

/// [`start`] with `knowledge` answering Knowledge.Search.
pub async fn start_with(
    store: Store,
    addr: SocketAddr,
    tls: Option<Identity>,
    knowledge: KnowledgeBackend,
) -> anyhow::Result<Running> {
    let listener = TcpListener::bind(addr).await?;
    let addr = listener.local_addr()?;
    let abandoned = store.abandon_unfinished_jobs("server")?;
    if abandoned > 0 {
        tracing::warn!("{abandoned} jobs of an earlier server never ended; marked failed");
    }
    let shared = Shared {
        store: store.clone(),
        uploads: staging::Active::default(),
        jobs: runner::Runner::new(store.clone()),
        trends: Arc::default(),
        // Once per server: the retriever's index is built from the whole base.
        knowledge: knowledge::KnowledgeIndex::load(&store, knowledge)?,
    };
    let auth = auth::Authenticate { store };
    let (health_reporter, health) = tonic_health::server::health_reporter();
    for name in SERVICES {
        health_reporter
            .set_service_status(name, tonic_health::ServingStatus::Serving)
            .await;
    }
    let reflection = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(twinvault_schema::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
    };
    // Both reflection versions: older grpcurl builds ask only v1alpha.
    let (reflection, reflection_alpha) = (reflection().build_v1()?, reflection().build_v1alpha()?);
    let mut builder = Server::builder();
    if let Some(identity) = tls {
        builder = builder.tls_config(tls::server_config(identity))?;
    }
    // Health and reflection stay open, so probes and `grpcurl list` need no token.
    let router = builder
        .add_service(health)
        .add_service(reflection)
        .add_service(reflection_alpha)
        .add_service(AssetsServer::with_interceptor(
            assets::AssetsService(shared.clone()),
            auth.clone(),
        ))
        .add_service(HistoryServer::with_interceptor(
            history::HistoryService(shared.clone()),
            auth.clone(),
        ))
        .add_service(ConcessionsServer::with_interceptor(
            concessions::ConcessionsService,
            auth.clone(),
        ))
        .add_service(EpochsServer::with_interceptor(
            epochs::EpochsService(shared.clone()),
            auth.clone(),
        ))
        .add_service(JobsServer::with_interceptor(
            jobs::JobsService(shared.clone()),
            auth.clone(),
        ))
        .add_service(KnowledgeServer::with_interceptor(
            knowledge::KnowledgeService(shared.clone()),
            auth.clone(),
        ))
        .add_service(ReportsServer::with_interceptor(
            reports::ReportsService(shared),
            auth,
        ));
    let (stop, stopped) = oneshot::channel::<()>();
    // Without NODELAY small responses wait on delayed ACKs: ~40 ms tails.
    let incoming = TcpIncoming::from(listener).with_nodelay(Some(true));
    let task = tokio::spawn(router.serve_with_incoming_shutdown(incoming, async {
        let _ = stopped.await;
    }));
    Ok(Running {
        addr,
        stop: Some(stop),
        task,
    })
}
