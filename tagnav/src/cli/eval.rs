//! `tagnav eval` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav eval`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav eval`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav eval' is not built yet")
}
