//! `tagnav locate` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav locate`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav locate`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav locate' is not built yet")
}
