//! `tagnav detect` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav detect`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav detect`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav detect' is not built yet")
}
