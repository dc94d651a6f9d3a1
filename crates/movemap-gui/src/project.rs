//! The GUI's side of projects: where a project's unsaved state is autosaved,
//! the configuration folder and the recent-files list. The project file
//! itself is a format: [`movemap_io::project_json`].

use std::path::{Path, PathBuf};

pub use movemap_io::project_json::{
    KernelName, Lookup, Project, ProjectError, Settings, Vectors, PROJECT_VERSION,
};

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Where the unsaved state of `project` (or of an untitled project) is
/// autosaved: `.<name>.autosave` beside the project, or `untitled.autosave.json`
/// in the configuration folder.
pub fn autosave_path(project: Option<&Path>, config: &Path) -> PathBuf {
    match project {
        Some(p) => {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            p.with_file_name(format!(".{name}.autosave"))
        }
        None => config.join("untitled.autosave.json"),
    }
}

/// An autosave that is newer than its project (what a crash left behind).
pub fn pending_recovery(project: Option<&Path>, config: &Path) -> Option<PathBuf> {
    let autosave = autosave_path(project, config);
    let saved = std::fs::metadata(&autosave)
        .and_then(|m| m.modified())
        .ok()?;
    match project.map(|p| std::fs::metadata(p).and_then(|m| m.modified())) {
        Some(Ok(project_time)) if project_time >= saved => None,
        _ => Some(autosave),
    }
}

/// The configuration folder: `$MOVEMAP_CONFIG_DIR`, else
/// `$XDG_CONFIG_HOME/movemap`, else `~/.config/movemap`.
pub fn config_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("MOVEMAP_CONFIG_DIR") {
        return PathBuf::from(dir);
    }
    if let Some(dir) = std::env::var_os("XDG_CONFIG_HOME") {
        return PathBuf::from(dir).join("movemap");
    }
    std::env::var_os("HOME")
        .map(|h| PathBuf::from(h).join(".config/movemap"))
        .unwrap_or_else(|| PathBuf::from(".movemap"))
}

/// The most recently opened project files, newest first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecentFiles {
    /// Absolute paths.
    pub paths: Vec<PathBuf>,
}

impl RecentFiles {
    /// How many are kept.
    pub const LIMIT: usize = 10;

    fn file(config: &Path) -> PathBuf {
        config.join("recent.json")
    }

    /// Reads the list (empty when there is none or it is unreadable).
    pub fn load(config: &Path) -> RecentFiles {
        let paths = std::fs::read(Self::file(config))
            .ok()
            .and_then(|b| serde_json::from_slice::<Vec<PathBuf>>(&b).ok())
            .unwrap_or_default();
        RecentFiles { paths }
    }

    /// Puts `path` first and saves the list.
    pub fn add(&mut self, path: &Path, config: &Path) -> Result<(), ProjectError> {
        let path = absolute(path);
        self.paths.retain(|p| p != &path);
        self.paths.insert(0, path);
        self.paths.truncate(Self::LIMIT);
        Ok(movemap_io::write_json_atomic(
            &Self::file(config),
            &self.paths,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn autosave_is_pending_only_when_newer_than_the_project() {
        let dir = tempfile::tempdir().expect("tempdir");
        let project = dir.path().join("p.movemap.json");
        Project::default().save(&project).expect("save");
        assert_eq!(pending_recovery(Some(&project), dir.path()), None);
        std::thread::sleep(std::time::Duration::from_millis(20));
        let autosave = autosave_path(Some(&project), dir.path());
        Project::default().save(&autosave).expect("autosave");
        assert_eq!(pending_recovery(Some(&project), dir.path()), Some(autosave));
        assert_eq!(pending_recovery(None, dir.path()), None);
    }

    #[test]
    fn recent_files_keep_the_newest_first_without_repeats() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut recent = RecentFiles::load(dir.path());
        for name in ["a", "b", "a"] {
            recent.add(&dir.path().join(name), dir.path()).expect("add");
        }
        let back = RecentFiles::load(dir.path());
        assert_eq!(back.paths, vec![dir.path().join("a"), dir.path().join("b")]);
    }
}
