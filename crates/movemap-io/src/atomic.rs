//! Atomic file output: write to a temporary file beside the target, then rename.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::{FormatError, FormatResult};

/// Writes a file atomically: `write` fills a temporary file in the target's
/// folder, which is renamed over `path` only when `write` succeeded. On any
/// error the target is left as it was and the temporary file is removed.
pub fn write_atomic<F>(path: &Path, write: F) -> FormatResult<()>
where
    F: FnOnce(&mut dyn Write) -> FormatResult<()>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let temp = tempfile::Builder::new()
        .prefix(".movemap-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| FormatError::io(path, e))?;
    let mut out = BufWriter::new(temp);
    write(&mut out)?;
    let temp = out
        .into_inner()
        .map_err(|e| FormatError::io(path, e.into_error()))?;
    temp.as_file()
        .sync_all()
        .map_err(|e| FormatError::io(path, e))?;
    temp.persist(path)
        .map_err(|e| FormatError::io(path, e.error))?;
    Ok(())
}
