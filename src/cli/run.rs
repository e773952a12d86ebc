//! `hodo-gateway run` (stub: to be filled by its issue).

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Run the subcommand; returns the exit code.
pub fn run(_args: Args) -> anyhow::Result<u8> {
    anyhow::bail!("`run` is not implemented yet")
}
