//! Every output path is checked before a command starts its work: it must
//! not be one of the command's inputs (nothing destroys its own input), it
//! must be a regular file or not exist yet (a device or FIFO is never
//! replaced).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

/// Where `path` leads: the canonical path of the file, or of its folder
/// joined with its name when the file does not exist yet.
fn resolved(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = std::fs::canonicalize(path) {
        return Some(p);
    }
    let name = path.file_name()?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(std::fs::canonicalize(parent).ok()?.join(name))
}

/// Checks `outputs` (files a command writes; `folders` are written into)
/// against `inputs` (files or folders it reads).
///
/// # Errors
/// When an output is an input or is not a regular file; the message names
/// the path.
pub fn check(inputs: &[&Path], outputs: &[&Path], folders: &[&Path]) -> Result<()> {
    let inputs: Vec<(PathBuf, &Path)> = inputs
        .iter()
        .filter_map(|p| Some((std::fs::canonicalize(p).ok()?, *p)))
        .collect();
    for out in outputs.iter().chain(folders) {
        let is_folder = folders.contains(out);
        // A folder that does not exist yet (the writer makes it) holds no input.
        let Some(target) = resolved(out) else {
            continue;
        };
        if let Some((_, input)) = inputs.iter().find(|(p, _)| *p == target) {
            bail!(
                "{}: is also an input ({}); choose another output",
                out.display(),
                input.display()
            );
        }
        if let Ok(meta) = std::fs::metadata(out) {
            let ok = if is_folder {
                meta.is_dir()
            } else {
                meta.is_file()
            };
            if !ok {
                bail!(
                    "{}: is not a regular {}; movemap writes only {}",
                    out.display(),
                    if is_folder { "folder" } else { "file" },
                    if is_folder {
                        "into folders"
                    } else {
                        "regular files (a device, FIFO or folder is never replaced)"
                    }
                );
            }
        }
    }
    Ok(())
}

/// Checks that `path` ends in one of `extensions` (lower case, without the
/// dot), which say what is written there (`what`): `-o maps.png` would get
/// OpenEXR data under a PNG name.
pub fn expect_extension(path: &Path, extensions: &[&str], what: &str) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref().is_some_and(|e| extensions.contains(&e)) {
        return Ok(());
    }
    let list: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
    bail!(
        "{}: {what} is written as {}; name the file so",
        path.display(),
        list.join(" or ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extensions_say_what_is_written() {
        assert!(expect_extension(Path::new("m.EXR"), &["exr"], "maps").is_ok());
        let err = expect_extension(Path::new("m.png"), &["exr"], "OpenEXR maps").expect_err("png");
        assert!(
            err.to_string()
                .contains("m.png: OpenEXR maps is written as .exr"),
            "{err}"
        );
        assert!(expect_extension(Path::new("m"), &["exr"], "maps").is_err());
    }

    #[test]
    fn an_input_and_a_device_are_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let input = dir.path().join("in.obj");
        std::fs::write(&input, "v 0 0 0\n").expect("write");
        let out = dir.path().join("out.glb");
        assert!(check(&[&input], &[&out], &[]).is_ok());
        // The same file by another spelling.
        let again = dir.path().join(".").join("in.obj");
        let err = check(&[&input], &[&again], &[]).expect_err("input");
        assert!(err.to_string().contains("is also an input"), "{err}");
        let err = check(&[], &[Path::new("/dev/null")], &[]).expect_err("device");
        assert!(err.to_string().contains("not a regular file"), "{err}");
        assert!(check(&[], &[&dir.path().join("new/out.glb")], &[]).is_ok());
        // An output folder that is an input folder.
        let err = check(&[dir.path()], &[], &[dir.path()]).expect_err("input folder");
        assert!(err.to_string().contains("is also an input"), "{err}");
    }
}
