//! One module per subcommand.

pub mod build_maps;
pub mod convert;
pub mod info;
pub mod pack_reference;

use std::io::Write as _;

/// Writes `text` to standard output; a closed pipe (`movemap info … | head`)
/// is not an error.
pub fn print_stdout(text: &str) -> anyhow::Result<()> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}
