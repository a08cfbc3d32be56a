//! `tagnav nav` (placeholder until its issue lands; exits non-zero).

use std::process::ExitCode;

/// Arguments of `tagnav nav`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `tagnav nav`.
pub fn run(_args: Args) -> anyhow::Result<ExitCode> {
    anyhow::bail!("'tagnav nav' is not built yet")
}
