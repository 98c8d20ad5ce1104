//! The `companion` subcommands; each lives in its own file.

pub mod fly;
pub mod demo;
pub mod path;
pub mod plan;
pub mod run;
pub mod schedule;

/// Starts tracing to stderr, honouring `RUST_LOG` (default `info`); safe to call twice.
pub fn init_tracing() {
    init_tracing_or("info");
}

/// As [`init_tracing`], with `default` when `RUST_LOG` is unset: the one-shot
/// commands (plan, path, schedule, demo) print results, not logs, unless asked.
pub fn init_tracing_or(default: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

/// Marks an error as the user's input (a file, a key, a name): the subcommand
/// exits 2 for it, as for any bad input, and 1 for failures at run time.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Runs an async subcommand on a fresh tokio runtime: exit 0 on success, 2 for
/// [`BadInput`], 1 otherwise, with the error and its causes on one line. Starts
/// tracing first.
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
            if e.chain().any(|c| c.is::<BadInput>()) { std::process::ExitCode::from(2) } else { std::process::ExitCode::FAILURE }
        }
    }
}

/// Resolves on Ctrl-C or SIGTERM (Ctrl-C alone where SIGTERM cannot be watched).
pub async fn interrupted() {
    #[cfg(unix)]
    if let Ok(mut term) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
        return;
    }
    let _ = tokio::signal::ctrl_c().await;
}
