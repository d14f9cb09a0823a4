//! `twinvault serve`, `twinvault token create|list|revoke` and `twinvault
//! concession assign`: the gRPC server and who may call it.

use std::str::FromStr;

use anyhow::Context;
use twinvault_schema::time::{format_unix, parse_instant};
use twinvault_store::{Role, Store};

use crate::cli::{ConcessionCommand, ServeArgs, TokenCommand};
use crate::output::Output;
use crate::server;

pub(crate) fn serve(store: Store, args: &ServeArgs, out: Output) -> anyhow::Result<()> {
    let tls = match (&args.tls_cert, &args.tls_key) {
        (Some(cert), Some(key)) => Some(server::tls::identity_from_files(cert, key)?),
        _ => None,
    };
    let scheme = if tls.is_some() { "https" } else { "http" };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("tokio runtime")?;
    runtime.block_on(async {
        let knowledge = args.retriever.into();
        let running = server::start_with(store, args.addr, tls, knowledge)
            .await
            .with_context(|| format!("--addr {}", args.addr))?;
        let addr = running.addr;
        out.emit(
            &serde_json::json!({ "addr": addr.to_string(), "tls": scheme == "https" }),
            |_| format!("serving gRPC on {scheme}://{addr} (Ctrl-C stops)"),
        )?;
        tokio::select! {
            served = running.wait() => served,
            _ = tokio::signal::ctrl_c() => Ok(()),
        }
    })
}

pub(crate) fn token(
    store: &Store,
    cmd: &TokenCommand,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    match cmd {
        TokenCommand::Create {
            concession,
            role,
            expires,
        } => {
            let role = Role::from_str(role).map_err(|_| {
                anyhow::anyhow!("--role {role:?}: expected authority, concessionaire or auditor")
            })?;
            let expires = expires
                .as_deref()
                .map(parse_instant)
                .transpose()
                .context("--expires")?;
            let (info, secret) = store.create_token(concession, role, expires, actor)?;
            out.emit(
                &serde_json::json!({ "token": secret, "info": info }),
                |_| {
                    let until = match info.expires_at {
                        0 => "never expires".to_string(),
                        t => format!("expires {}", format_unix(t)),
                    };
                    format!(
                        "{secret}\n(token {} for {concession} as {role}; {until}; shown once)",
                        info.id
                    )
                },
            )
        }
        TokenCommand::List => {
            let tokens = store.tokens()?;
            out.emit(&tokens, |ts| {
                ts.iter()
                    .map(|t| {
                        let state = if t.revoked_at != 0 { " revoked" } else { "" };
                        format!("{} {} {}{state}\n", t.id, t.concession, t.role)
                    })
                    .collect()
            })
        }
        TokenCommand::Revoke { id } => {
            let info = store.revoke_token(id, actor)?;
            out.emit(&info, |t| format!("revoked token {}", t.id))
        }
    }
}

pub(crate) fn concession(
    store: &Store,
    cmd: &ConcessionCommand,
    actor: &str,
    out: Output,
) -> anyhow::Result<()> {
    match cmd {
        ConcessionCommand::Assign { asset, concession } => {
            let a = store.set_asset_concession(asset, concession, actor)?;
            out.emit(
                &serde_json::json!({ "asset": a.slug, "concession": a.concession_id }),
                |_| format!("asset {asset} is now under concession {concession}"),
            )
        }
        ConcessionCommand::Create { file } => {
            super::report::concession_create(store, file, actor, out)
        }
        ConcessionCommand::List => super::report::concession_list(store, out),
    }
}
