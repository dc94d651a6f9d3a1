//! `movemap gui`: hands over to the desktop application, `movemap-gui`, a
//! separate binary so that the command line never waits on the GUI's build.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

/// Arguments of `movemap gui`.
#[derive(clap::Args)]
pub struct Args {
    /// A project (.movemap.json) or a target mesh to start a project for.
    pub open: Option<PathBuf>,
    /// The view to show first.
    #[arg(long, value_parser = ["maps", "align", "synthesis"])]
    pub view: Option<String>,
}

/// `movemap-gui` beside this binary, else on the PATH.
fn gui_binary() -> PathBuf {
    let name = format!("movemap-gui{}", std::env::consts::EXE_SUFFIX);
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|dir| dir.join(&name)))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| PathBuf::from(name))
}

/// Runs `movemap gui`.
pub fn run(args: &Args) -> Result<()> {
    if let Some(path) = &args.open {
        if !path.is_file() {
            bail!("{}: no such file", path.display());
        }
    }
    let binary = gui_binary();
    let mut command = Command::new(&binary);
    if let Some(view) = &args.view {
        command.args(["--view", view]);
    }
    if let Some(path) = &args.open {
        command.arg(path);
    }
    let status = command.status().with_context(|| {
        format!(
            "cannot start {} (build it with `cargo build --release -p movemap-gui`)",
            Path::new(&binary).display()
        )
    })?;
    if !status.success() {
        bail!("movemap-gui exited with {status}");
    }
    Ok(())
}
