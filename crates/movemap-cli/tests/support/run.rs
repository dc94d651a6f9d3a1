//! Running the `movemap` binary from the repository root, shared by the
//! command-line tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `movemap` with `args` in the repository root.
pub fn movemap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_movemap"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("run movemap")
}

/// The repository's root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Output bytes as text.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Builds the default maps of the bundled reference at 256² (small and
/// quick, for the tests' rigs) into `dir/maps.exr`; its path.
pub fn small_maps(dir: &Path) -> String {
    let maps = dir.join("maps.exr").display().to_string();
    let out = movemap(&["build-maps", "--size", "256", "-o", &maps]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    maps
}
