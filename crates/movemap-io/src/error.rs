//! The error type of every reader and writer.

use std::path::{Path, PathBuf};

use movemap_core::MeshError;

/// A reader's or writer's error. Every variant names the file, and where it
/// can, the line, byte offset or glTF item at fault.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The file could not be opened, read, written or renamed.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said (shown in the message, so not a `source`).
        error: std::io::Error,
    },
    /// A text format (OBJ, ASCII PLY, PLY header) is malformed at a line.
    #[error("{}:{line}: {message}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong and, where it helps, how to fix it.
        message: String,
    },
    /// A binary body is malformed at a byte offset.
    #[error("{}: at byte {offset}: {message}", path.display())]
    Byte {
        /// The file.
        path: PathBuf,
        /// Offset from the start of the file.
        offset: u64,
        /// What is wrong.
        message: String,
    },
    /// A glTF item (accessor, buffer, primitive, …) is malformed or unsupported.
    #[error("{}: {item}: {message}", path.display())]
    Item {
        /// The file.
        path: PathBuf,
        /// The item, as a JSON path such as `accessors[3]`.
        item: String,
        /// What is wrong.
        message: String,
    },
    /// The file's extension names no supported format.
    #[error("{}: unknown mesh format; expected .obj, .ply, .gltf or .glb", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The file was read but cannot serve the purpose it was given for (an
    /// empty target, a unit that is needed but not recorded, a frame in
    /// another unit than its mesh).
    #[error("{}: {message}", path.display())]
    Unusable {
        /// The file.
        path: PathBuf,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// The file parsed but does not describe a valid mesh.
    #[error("{}: {error}", path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// Which invariant is broken.
        error: MeshError,
    },
}

/// Result alias of this crate.
pub type FormatResult<T> = Result<T, FormatError>;

impl FormatError {
    pub(crate) fn line(path: &Path, line: usize, message: impl Into<String>) -> Self {
        FormatError::Line {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    pub(crate) fn byte(path: &Path, offset: usize, message: impl Into<String>) -> Self {
        FormatError::Byte {
            path: path.to_path_buf(),
            offset: offset as u64,
            message: message.into(),
        }
    }

    pub(crate) fn item(path: &Path, item: impl Into<String>, message: impl Into<String>) -> Self {
        FormatError::Item {
            path: path.to_path_buf(),
            item: item.into(),
            message: message.into(),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: &Path, error: std::io::Error) -> Self {
        FormatError::Io {
            path: path.to_path_buf(),
            error,
        }
    }

    /// Checks that `positions` has one entry per vertex of `mesh` (writers
    /// that take a posed shape in place of the mesh's own positions).
    pub(crate) fn check_positions(
        mesh: &movemap_core::Mesh,
        positions: &[movemap_core::glam::Vec3],
        path: &Path,
    ) -> FormatResult<()> {
        if positions.len() == mesh.vertex_count() {
            return Ok(());
        }
        Err(FormatError::item(
            path,
            "positions",
            format!(
                "{} positions for a mesh of {} vertices",
                positions.len(),
                mesh.vertex_count()
            ),
        ))
    }

    pub(crate) fn unusable(path: &Path, message: impl Into<String>) -> Self {
        FormatError::Unusable {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn mesh(path: &Path, error: MeshError) -> Self {
        FormatError::Mesh {
            path: path.to_path_buf(),
            error,
        }
    }
}

/// A token of a text file as an error message quotes it (invalid UTF-8
/// shown as U+FFFD).
pub(crate) fn quoted(token: &[u8]) -> String {
    format!("{:?}", String::from_utf8_lossy(token))
}
