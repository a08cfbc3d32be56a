//! `tagnav tags` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav tags`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav tags`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav tags' is not built yet")
}
