//! `tagnav sim` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav sim`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav sim`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav sim' is not built yet")
}
