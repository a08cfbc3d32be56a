//! `tagnav localize` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav localize`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav localize`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav localize' is not built yet")
}
