//! One function per command: open the store, call it, print the result.

mod assets;
mod demo;
mod diagnose;
mod history;
mod ingest;
mod maintenance;
mod reconstruct;
mod registered;
pub(crate) mod report;
mod serve;
mod synth;
mod update;

use anyhow::Context;
use twinvault_store::Store;

use crate::cli::{Cli, Command};
use crate::output::Output;

fn open(cli: &Cli) -> anyhow::Result<Store> {
    Ok(Store::open(&cli.store)?)
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let out = Output { json: cli.json };
    match &cli.command {
        Command::Init => {
            let store = Store::init(&cli.store)?;
            out.emit(&serde_json::json!({ "store": store.root() }), |_| {
                format!("initialised an empty store in {}", cli.store.display())
            })
        }
        Command::Demo { out: dir, quick } => demo::run(dir, *quick, out),
        Command::Asset(cmd) => assets::run(&open(&cli)?, cmd, &cli.actor, out),
        Command::Ingest(cmd) => ingest::run(&open(&cli)?, cmd, &cli.actor, out),
        Command::Synth(args) => synth::run(args, out),
        Command::Reconstruct(args) => reconstruct::reconstruct(&open(&cli)?, args, &cli.actor, out),
        Command::Update(args) => update::update(&open(&cli)?, args, &cli.actor, out),
        Command::Render(args) => reconstruct::render(&open(&cli)?, args, out),
        Command::Log(args) => history::log(&open(&cli)?, args, out),
        Command::Show(args) => history::show(&open(&cli)?, args, out),
        Command::Diff(args) => history::diff(&open(&cli)?, args, out),
        Command::Tag(args) => history::tag(&open(&cli)?, args, &cli.actor, out),
        Command::Defects(args) => history::defects(&open(&cli)?, args, out),
        Command::Fsck => maintenance::fsck(&open(&cli)?, out),
        Command::Gc(args) => maintenance::gc(&open(&cli)?, args, &cli.actor, out),
        Command::Export(cmd) => maintenance::export(&open(&cli)?, cmd, out),
        Command::Key(cmd) => maintenance::key(&open(&cli)?, cmd, &cli.actor, out),
        Command::Sign(args) => maintenance::sign(&open(&cli)?, args, out),
        Command::Segment(args) => diagnose::segment(args, out),
        Command::Diagnose(args) => diagnose::diagnose(&open(&cli)?, args, &cli.actor, out),
        Command::Report(cmd) => diagnose::report(cmd, || open(&cli), out),
        Command::Bench(cmd) => crate::bench::run(cmd, out),
        Command::Serve(args) => serve::serve(open(&cli)?, args, out),
        Command::Token(cmd) => serve::token(&open(&cli)?, cmd, &cli.actor, out),
        Command::Concession(cmd) => serve::concession(&open(&cli)?, cmd, &cli.actor, out),
        Command::CrashChild { seed } => crate::crash::child(&cli.store, *seed)
            .with_context(|| format!("crash child in {}", cli.store.display())),
    }
}
