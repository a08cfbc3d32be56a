//! `tagnav pose` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav pose`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav pose`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav pose' is not built yet")
}
