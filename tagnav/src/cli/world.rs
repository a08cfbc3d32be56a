//! `tagnav world list | show NAME [--yaml] | check FILE...`: the simulator's worlds.

use std::path::PathBuf;
use std::process::ExitCode;
use tagnav_sim::World;

use super::out::{out, outln};

/// Arguments of `tagnav world`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub command: WorldCommand,
}

/// What to do with worlds.
#[derive(clap::Subcommand, Debug)]
pub enum WorldCommand {
    /// List the built-in worlds.
    List,
    /// Print a built-in world (or a world file): its YAML, then a summary on stderr.
    Show {
        /// A built-in world name (small-arena, large-arena, obstacle-course, hall) or a file.
        name: String,
        /// Print only the summary instead of the YAML.
        #[arg(long)]
        summary: bool,
    },
    /// Validate world files; prints the first error of each and exits non-zero if any.
    Check {
        /// World files (YAML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

fn load(name: &str) -> anyhow::Result<World> {
    if World::builtin_names().contains(&name) {
        return Ok(World::builtin(name)?);
    }
    let path = PathBuf::from(name);
    // Anything by that name (a symlink loop or a pipe too) gets the reader's own error.
    if std::fs::symlink_metadata(&path).is_ok() {
        return Ok(World::load(&path)?);
    }
    anyhow::bail!(
        "no built-in world or file '{name}' (built-in: {})",
        World::builtin_names().join(", ")
    )
}

/// Runs `tagnav world`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.command {
        WorldCommand::List => {
            for n in World::builtin_names() {
                let w = World::builtin(n)?;
                outln!("{n:16} {}", w.doc().description)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        WorldCommand::Show { name, summary } => {
            let w = load(&name)?;
            if summary {
                out!("{}", w.summary())?;
            } else {
                match World::builtin_yaml(&name) {
                    Some(text) => out!("{text}")?,
                    None => out!("{}", w.to_yaml())?,
                }
                eprint!("{}", w.summary());
            }
            Ok(ExitCode::SUCCESS)
        }
        WorldCommand::Check { files } => {
            let mut bad = 0;
            for f in &files {
                match World::load(f) {
                    Ok(w) => outln!(
                        "{}: ok ({}, robot {}, {} tags, {} obstacles)",
                        f.display(),
                        w.name(),
                        w.robot_name(),
                        w.tags().len(),
                        w.obstacles().len()
                    )?,
                    Err(e) => {
                        bad += 1;
                        eprintln!("{e}");
                    }
                }
            }
            Ok(if bad == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
    }
}
