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

/// Runs an async subcommand on a fresh tokio runtime: exit 0 on success, 1 with
/// the error and its causes on one line otherwise. Starts tracing first.
pub fn run_async_main(fut: impl std::future::Future<Output = anyhow::Result<()>>) -> std::process::ExitCode {
    init_tracing();
    let rt = match tokio::runtime::Runtime::new() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match rt.block_on(fut) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
