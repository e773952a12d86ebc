//! The `hodo-gateway` binary: a thin layer over the library (see `src/cli`).

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let parsed = match cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() {
                cli::EXIT_USAGE
            } else {
                cli::EXIT_OK
            });
        }
    };
    init_tracing();
    match cli::run(parsed) {
        Ok(code) => ExitCode::from(code),
        // `hodo-gateway demo | head`: a reader that went away is not an error.
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            ExitCode::from(cli::EXIT_OK)
        }
        Err(e) => {
            eprintln!("hodo-gateway: error: {e:#}");
            ExitCode::from(cli::exit_code_for(&e))
        }
    }
}

/// Logs go to stderr, filtered by `RUST_LOG` (default `info`); in colour only when stderr is a
/// terminal and `NO_COLOR` is unset or empty (files and journald get plain text).
fn init_tracing() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
    let _ = tracing_subscriber::fmt()
        .with_ansi(std::io::stderr().is_terminal() && !no_color)
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
