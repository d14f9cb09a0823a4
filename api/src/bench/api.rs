//! `twinvault bench api`: the gRPC server on loopback under N concurrent clients
//! over a few HTTP/2 connections, issuing a mix of history queries (a log page,
//! as-of, a track's history, trends) and knowledge searches on a synthetic
//! lifecycle history for a
//! fixed time; throughput, latency quantiles, errors and the process's resident
//! memory after warm-up and at the end.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::json;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::transport::Channel;
use twinvault_schema::api::history_client::HistoryClient;
use twinvault_schema::api::knowledge_client::KnowledgeClient;
use twinvault_schema::api::{
    AsOfRequest, LogRequest, SearchRequest, TrackHistoryRequest, TrendsRequest,
};
use twinvault_schema::time::format_unix;
use twinvault_store::Role;

use super::history::History;
use super::latency::{BUCKET_US, Histogram};
use crate::output::Output;

const GOAL_RPS: f64 = 5000.0;
const GOAL_P99_MS: f64 = 10.0;
/// Resident memory may drift this much over the run and still count as flat.
const GOAL_RSS_GROWTH_MB: f64 = 16.0;
const CONCESSION: &str = "bench";
const DAY: i64 = 86_400;
/// Seconds between resident-memory samples.
const RSS_EVERY_S: u64 = 5;
const KINDS: [&str; 5] = ["log", "as_of", "track_history", "trends", "search"];
/// Knowledge searches rotate over these, so BM25 scores differing term sets.
const SEARCHES: [&str; 3] = [
    "crack width deck reinforced concrete",
    "spalling exposed rebar section loss",
    "corrosion steel girder",
];

/// What the run is asked to do.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ApiLoad {
    pub seconds: u64,
    pub clients: usize,
    pub connections: usize,
    pub years: usize,
    pub tracks: u64,
}

/// Resident memory of this process, MB, from /proc/self/status.
fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// What the clients draw their queries from.
#[derive(Clone)]
struct Targets {
    asset: String,
    token: String,
    tracks: u64,
    first: i64,
    last: i64,
}

/// Counters while `measuring` is set: per kind of query, and errors.
struct Tally {
    measuring: AtomicBool,
    stop: AtomicBool,
    kinds: [Histogram; 5],
    errors: AtomicU64,
    /// The first error's status, to say what failed.
    first_error: std::sync::Mutex<Option<String>>,
}

/// `message` with the bearer header.
fn with_bearer<T>(message: T, bearer: &MetadataValue<Ascii>) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    request
        .metadata_mut()
        .insert("authorization", bearer.clone());
    request
}

async fn client(ch: Channel, t: Targets, seed: u64, tally: Arc<Tally>) {
    let mut history = HistoryClient::new(ch.clone());
    let mut knowledge = KnowledgeClient::new(ch);
    let mut rng = StdRng::seed_from_u64(seed);
    let bearer: MetadataValue<Ascii> = format!("Bearer {}", t.token).parse().expect("ascii token");
    while !tally.stop.load(Ordering::Relaxed) {
        let kind = rng.gen_range(0..KINDS.len());
        let asset = t.asset.clone();
        let start = Instant::now();
        let result = match kind {
            0 => {
                let request = LogRequest {
                    asset,
                    page_size: 20,
                    ..Default::default()
                };
                history.log(with_bearer(request, &bearer)).await.map(drop)
            }
            1 => {
                let time = format_unix(rng.gen_range(t.first..t.last));
                let request = AsOfRequest { asset, time };
                history.as_of(with_bearer(request, &bearer)).await.map(drop)
            }
            2 => {
                let track_id = rng.gen_range(0..t.tracks);
                let request = TrackHistoryRequest { asset, track_id };
                history
                    .track_history(with_bearer(request, &bearer))
                    .await
                    .map(drop)
            }
            3 => {
                let request = TrendsRequest {
                    asset,
                    ..Default::default()
                };
                history
                    .trends(with_bearer(request, &bearer))
                    .await
                    .map(drop)
            }
            _ => {
                let request = SearchRequest {
                    query: SEARCHES[rng.gen_range(0..SEARCHES.len())].into(),
                    k: 5,
                    ..Default::default()
                };
                knowledge
                    .search(with_bearer(request, &bearer))
                    .await
                    .map(drop)
            }
        };
        if tally.measuring.load(Ordering::Relaxed) {
            tally.kinds[kind].record(start.elapsed());
            if let Err(status) = result {
                tally.errors.fetch_add(1, Ordering::Relaxed);
                let mut first = tally.first_error.lock().unwrap_or_else(|e| e.into_inner());
                first.get_or_insert_with(|| format!("{}: {status}", KINDS[kind]));
            }
        }
    }
}

pub(super) fn run(load: ApiLoad, dir: Option<&Path>, out: Output) -> anyhow::Result<()> {
    anyhow::ensure!(load.clients > 0, "--clients: must be at least 1");
    anyhow::ensure!(load.connections > 0, "--connections: must be at least 1");
    anyhow::ensure!(load.seconds > 0, "--seconds: must be at least 1");
    let scratch = super::scratch_dir("twinvault-bench-api-", dir)?;
    let history = History::build(&scratch.path().join("store"), load.years, load.tracks)?;
    let store = history.store.clone();
    let asset = store
        .assets()?
        .pop()
        .context("the history has no asset")?
        .slug;
    store.set_asset_concession(&asset, CONCESSION, "bench")?;
    let (_, token) = store.create_token(CONCESSION, Role::Auditor, None, "bench")?;
    let targets = Targets {
        asset,
        token,
        tracks: history.tracks_total(),
        first: history.base,
        last: history.base + history.epochs as i64 * 91 * DAY,
    };
    let tally = Arc::new(Tally {
        measuring: AtomicBool::new(false),
        stop: AtomicBool::new(false),
        kinds: std::array::from_fn(|_| Histogram::new()),
        errors: AtomicU64::new(0),
        first_error: Default::default(),
    });
    let load_before = load_average();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("tokio runtime")?;
    let (rss, seconds) = runtime.block_on(async {
        let running = crate::server::start(store, "127.0.0.1:0".parse()?, None).await?;
        let url = format!("http://{}", running.addr);
        let mut channels = Vec::new();
        for _ in 0..load.connections {
            channels.push(Channel::from_shared(url.clone())?.connect().await?);
        }
        let tasks: Vec<_> = (0..load.clients)
            .map(|i| {
                let ch = channels[i % channels.len()].clone();
                tokio::spawn(client(ch, targets.clone(), i as u64, tally.clone()))
            })
            .collect();
        // Warm-up: caches filled, connections and buffers at their working size.
        tokio::time::sleep(Duration::from_secs(load.seconds.clamp(1, 5))).await;
        let mut rss = vec![rss_mb()];
        tally.measuring.store(true, Ordering::Relaxed);
        let start = Instant::now();
        // Sampled along the way, so a slow leak shows as a trend, not one number.
        while start.elapsed().as_secs() < load.seconds {
            let left = Duration::from_secs(load.seconds).saturating_sub(start.elapsed());
            tokio::time::sleep(left.min(Duration::from_secs(RSS_EVERY_S))).await;
            rss.push(rss_mb());
        }
        tally.measuring.store(false, Ordering::Relaxed);
        let seconds = start.elapsed().as_secs_f64();
        tally.stop.store(true, Ordering::Relaxed);
        for t in tasks {
            t.await?;
        }
        running.shutdown().await?;
        anyhow::Ok((rss, seconds))
    })?;
    let all = Histogram::sum(&tally.kinds);
    let requests = all.count();
    let per_kind: serde_json::Map<String, serde_json::Value> = KINDS
        .iter()
        .zip(&tally.kinds)
        .map(|(name, h)| {
            let v = json!({
                "requests": h.count(),
                "p50_ms": h.quantile_ms(0.5),
                "p99_ms": h.quantile_ms(0.99),
            });
            (name.to_string(), v)
        })
        .collect();
    let report = json!({
        "requests_per_s": requests as f64 / seconds,
        "p50_ms": all.quantile_ms(0.5),
        "p99_ms": all.quantile_ms(0.99),
        "errors": tally.errors.load(Ordering::Relaxed),
        "first_error": tally.first_error.lock().unwrap_or_else(|e| e.into_inner()).clone(),
        "rss_growth_mb": rss[rss.len() - 1] - rss[0],
        "rss_start_mb": rss[0],
        "rss_end_mb": rss[rss.len() - 1],
        "rss_samples_mb": rss,
        "requests": requests,
        "seconds": seconds,
        "per_query": per_kind,
        "goals": {
            "requests_per_s": GOAL_RPS,
            "p99_ms": GOAL_P99_MS,
            "errors": 0,
            "rss_growth_mb": GOAL_RSS_GROWTH_MB,
        },
        "parameters": {
            "seconds": load.seconds,
            "clients": load.clients,
            "connections": load.connections,
            "history_years": load.years,
            "live_tracks": load.tracks,
            "tracks_total": targets.tracks,
            "latency_bucket_us": BUCKET_US,
            "threads": std::thread::available_parallelism().map_or(0, |n| n.get()),
        },
        "load_average_before": load_before,
        "load_average_after": load_average(),
    });
    out.emit(&report, |r| {
        format!(
            "{:.0} requests/s (goal {GOAL_RPS}), p50 {:.2} ms, p99 {:.2} ms (goal {GOAL_P99_MS}), {} errors, RSS {:+.1} MB\n{}",
            r["requests_per_s"].as_f64().unwrap_or(0.0),
            r["p50_ms"].as_f64().unwrap_or(0.0),
            r["p99_ms"].as_f64().unwrap_or(0.0),
            r["errors"],
            r["rss_growth_mb"].as_f64().unwrap_or(0.0),
            serde_json::to_string_pretty(&r["per_query"]).unwrap_or_default()
        )
    })
}
