//! Where the bundled data is (`assets/`: the ICT reference, the targets,
//! templates, fixtures), found the same way by every command and the GUI.

use std::path::{Path, PathBuf};

/// The bundled assets: `assets/` under the working folder, else the folder
/// this build was made from (so the commands work from anywhere on the
/// machine that built them). `None` when neither holds the reference.
pub fn assets_dir() -> Option<PathBuf> {
    let here = Path::new("assets");
    if here.join("ict/reference.glb").is_file() {
        return std::path::absolute(here).ok();
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    if built.join("ict/reference.glb").is_file() {
        return Some(built);
    }
    None
}

/// What to say when [`assets_dir`] finds nothing.
pub const NOT_FOUND: &str = "cannot find the bundled assets (assets/ict/reference.glb under the working folder or the source tree this binary was built from): run from the repository root, or give the files";
