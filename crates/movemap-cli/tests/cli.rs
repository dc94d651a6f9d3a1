//! The `movemap` binary end to end: exit codes, messages, outputs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn movemap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_movemap"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("run movemap")
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn info_on_the_bundled_reference() {
    let out = movemap(&["info", "assets/ict/reference.glb"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    for needle in [
        "vertices:    14388",
        "unit:        cm",
        "morph targets: 57",
        "jawOpen",
    ] {
        assert!(stdout.contains(needle), "{needle} missing in\n{stdout}");
    }
    let out = movemap(&["info", "--json", "assets/ict/reference.glb"]);
    let value: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(value["vertices"], 14388);
    assert_eq!(value["morph_targets"].as_array().map(Vec::len), Some(57));
}

#[test]
fn bad_input_exits_non_zero_with_the_file_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").expect("write");
    let out = movemap(&["info", bad.to_str().expect("utf8")]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("bad.obj:4: vertex index 9 is out of range"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn convert_round_trip_and_nothing_written_on_failure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let glb = dir.path().join("ref.glb");
    let obj = dir.path().join("ref.obj");
    let glb_s = glb.to_str().expect("utf8");
    let out = movemap(&["convert", "assets/ict/reference.glb", glb_s]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = movemap(&["convert", glb_s, obj.to_str().expect("utf8")]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let head = std::fs::read_to_string(&obj).expect("obj written");
    assert!(head.contains("# movemap: unit=cm"));
    // An empty mesh cannot become a GLB: error, and no file left behind.
    let empty = dir.path().join("empty.obj");
    std::fs::write(&empty, "# nothing\n").expect("write");
    let target = dir.path().join("empty.glb");
    let out = movemap(&[
        "convert",
        empty.to_str().expect("utf8"),
        target.to_str().expect("utf8"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("no faces"),
        "{}",
        text(&out.stderr)
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("list")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("empty.glb") || n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn unknown_extension_is_an_error() {
    let out = movemap(&["info", "Cargo.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("unknown mesh format"));
}
