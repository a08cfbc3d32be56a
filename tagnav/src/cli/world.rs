//! `tagnav world` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav world`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav world`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav world' is not built yet")
}
