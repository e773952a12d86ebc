//! `hodo-gateway demo` (stub: to be filled by its issue).

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Run the subcommand; returns the exit code.
pub fn run(_args: Args) -> anyhow::Result<u8> {
    anyhow::bail!("`demo` is not implemented yet")
}
