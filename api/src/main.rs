//! The `twinvault` command line.

use clap::Parser;

// Record decoding is mostly small allocations; glibc's malloc slows them down as a
// long history fragments its heap (bench store: track queries on 30 years).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = twinvault_api::cli::Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("TWINVAULT_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = twinvault_api::run(cli) {
        // One line: the reason and its causes, as scripts read it.
        let causes: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("error: {}", causes.join(": "));
        std::process::exit(1);
    }
}
