//! The `companion` subcommands; each lives in its own file.

pub mod fly;
pub mod demo;
pub mod path;
pub mod plan;
pub mod run;
pub mod schedule;

/// Starts tracing to stderr, honouring `RUST_LOG` (default `info`); safe to call twice.
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
