//! The `twinvault` CLI and the gRPC server (`server`: tonic, TLS, tokens and
//! roles): argument parsing, configuration, output in text or JSON, and the
//! wiring from commands and RPCs to the store and the jobs.
//!
//! ```no_run
//! use clap::Parser;
//! let cli = twinvault_api::cli::Cli::parse_from(["twinvault", "--store", "/tmp/tv", "init"]);
//! twinvault_api::run(cli).unwrap();
//! ```

// `bench store` reports its figures in one flat `json!` object.
#![recursion_limit = "256"]

pub mod bench;
pub mod cli;
mod commands;
pub mod crash;
pub mod demo;
pub mod demo_data;
pub mod demo_pipeline;
pub mod diagnosis;
pub mod knowledge;
mod output;
pub mod progress;
pub mod report;
pub mod server;

pub use commands::run;
pub use output::Output;
