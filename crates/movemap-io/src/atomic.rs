//! Atomic file output: write to a temporary file beside the target, then rename.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::{FormatError, FormatResult};

/// Temporary files being written right now, for [`remove_pending_temp_files`].
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Removes the temporary files of writes in progress: what a signal handler
/// calls before the process ends (SIGINT, SIGTERM), so that an interrupted
/// write leaves neither a half-written target nor its temporary file.
pub fn remove_pending_temp_files() {
    remove_pending_where(|_| true);
}

fn remove_pending_where(keep_out: impl Fn(&Path) -> bool) {
    let pending = match PENDING.lock() {
        Ok(p) => p.clone(),
        Err(poisoned) => poisoned.into_inner().clone(),
    };
    for path in pending.iter().filter(|p| keep_out(p)) {
        let _ = std::fs::remove_file(path);
    }
}

/// Registers a temporary file while it lives.
struct Pending(PathBuf);

impl Pending {
    fn new(path: &Path) -> Pending {
        if let Ok(mut p) = PENDING.lock() {
            p.push(path.to_path_buf());
        }
        Pending(path.to_path_buf())
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if let Ok(mut p) = PENDING.lock() {
            p.retain(|q| *q != self.0);
        }
    }
}

/// A file being written atomically: a temporary file in the target's folder
/// (created if missing), renamed over the target by [`AtomicFile::commit`];
/// dropped without a commit, it is removed and the target left as it was.
pub(crate) struct AtomicFile {
    path: PathBuf,
    out: BufWriter<tempfile::NamedTempFile>,
    _pending: Pending,
}

impl AtomicFile {
    /// Starts writing `path`. A device, FIFO or folder is never replaced.
    pub(crate) fn create(path: &Path) -> FormatResult<AtomicFile> {
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Err(FormatError::unusable(
                path,
                "is not a regular file; movemap writes only regular files (a device, FIFO or folder is never replaced)",
            ));
        }
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        std::fs::create_dir_all(dir).map_err(|e| FormatError::io(path, e))?;
        let temp = tempfile::Builder::new()
            .prefix(".movemap-")
            .suffix(".tmp")
            .tempfile_in(dir)
            .map_err(|e| FormatError::io(path, e))?;
        let pending = Pending::new(temp.path());
        Ok(AtomicFile {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 20, temp),
            _pending: pending,
        })
    }

    /// The temporary file, buffered (it can seek).
    pub(crate) fn out(&mut self) -> &mut BufWriter<tempfile::NamedTempFile> {
        &mut self.out
    }

    /// Syncs the temporary file and renames it over the target.
    pub(crate) fn commit(self) -> FormatResult<()> {
        let path = self.path;
        let temp = self
            .out
            .into_inner()
            .map_err(|e| FormatError::io(&path, e.into_error()))?;
        temp.as_file()
            .sync_all()
            .map_err(|e| FormatError::io(&path, e))?;
        // Temporary files are created private (0600); give the result the
        // permissions of the file it replaces, or the usual 0644.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let permissions = std::fs::metadata(&path)
                .map(|m| m.permissions())
                .unwrap_or_else(|_| std::fs::Permissions::from_mode(0o644));
            temp.as_file()
                .set_permissions(permissions)
                .map_err(|e| FormatError::io(&path, e))?;
        }
        temp.persist(&path)
            .map_err(|e| FormatError::io(&path, e.error))?;
        Ok(())
    }
}

/// Writes a file atomically: `write` fills a temporary file in the target's
/// folder (created if missing), which is renamed over `path` only when
/// `write` succeeded. On any error the target is left as it was and the
/// temporary file is removed.
pub fn write_atomic<F>(path: &Path, write: F) -> FormatResult<()>
where
    F: FnOnce(&mut dyn Write) -> FormatResult<()>,
{
    let mut file = AtomicFile::create(path)?;
    write(file.out())?;
    file.commit()
}

/// [`write_atomic`] of bytes already in memory.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> FormatResult<()> {
    write_atomic(path, |out| {
        out.write_all(bytes).map_err(|e| FormatError::io(path, e))
    })
}

/// [`write_atomic`] of a value as pretty-printed JSON with a final newline.
pub fn write_json_atomic(path: &Path, value: &impl serde::Serialize) -> FormatResult<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| FormatError::item(path, "JSON", e.to_string()))?
        + "\n";
    write_bytes_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_is_never_replaced_and_pending_files_are_removed() {
        let err = write_bytes_atomic(Path::new("/dev/null"), b"x").expect_err("device");
        assert!(err.to_string().contains("not a regular file"), "{err}");
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("out.txt");
        let result = write_atomic(&target, |_| {
            // Mid-write, as a signal handler would: the temporary file goes
            // (only this test's: other tests write at the same time).
            remove_pending_where(|p| p.starts_with(dir.path()));
            Ok(())
        });
        assert!(result.is_err(), "the temporary file was removed under it");
        let left: Vec<_> = std::fs::read_dir(dir.path()).expect("list").collect();
        assert!(left.is_empty(), "{left:?}");
    }

    #[test]
    fn failed_write_leaves_target_untouched() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("out.txt");
        std::fs::write(&target, b"old").expect("write");
        let result = write_atomic(&target, |out| {
            out.write_all(b"half")
                .map_err(|e| FormatError::io(&target, e))?;
            Err(FormatError::item(&target, "test", "fails midway"))
        });
        assert!(result.is_err());
        assert_eq!(std::fs::read(&target).expect("read"), b"old");
        let leftovers = std::fs::read_dir(dir.path()).expect("list").count();
        assert_eq!(leftovers, 1, "temporary file removed");
        write_atomic(&target, |out| {
            out.write_all(b"new")
                .map_err(|e| FormatError::io(&target, e))
        })
        .expect("write");
        assert_eq!(std::fs::read(&target).expect("read"), b"new");
        let nested = dir.path().join("a/b/out.txt");
        write_atomic(&nested, |out| {
            out.write_all(b"deep")
                .map_err(|e| FormatError::io(&nested, e))
        })
        .expect("creates the folders");
        assert_eq!(std::fs::read(&nested).expect("read"), b"deep");
    }
}
