//! `tagnav demo` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav demo`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav demo`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav demo' is not built yet")
}
