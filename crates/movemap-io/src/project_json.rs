//! The project file (`*.movemap.json`): which reference and target, the
//! anchors of both, the settings and the pose. JSON, versioned, saved
//! atomically; paths are stored relative to the project's folder.
//!
//! ```json
//! { "format": "movemap-project", "version": 1,
//!   "reference": { "mesh": null, "anchors": null },
//!   "target": { "mesh": "makehuman/head.obj", "unit": "dm", "anchors": "makehuman/anchors.json" },
//!   "settings": { "map_size_px": 512, "frame_size_px": 512, "lookup": "registered",
//!                 "kernel": "linear", "smoothing": 0.0 },
//!   "pose": { "weights": { "AU12": 0.8 } } }
//! ```
//! A `null` reference mesh or anchors means the bundled ICT reference; anchors
//! are an anchor file's object inline, or the path of an anchor file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use movemap_core::align::anchors::AnchorSet;
use movemap_core::LengthUnit;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

/// The only version this build reads and writes.
pub const PROJECT_VERSION: u32 = 1;

/// What went wrong with a project file.
#[derive(Debug, thiserror::Error)]
pub enum ProjectError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The file is not a valid project.
    #[error("{path}: {detail}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the item.
        detail: String,
    },
    /// A referenced file failed to parse.
    #[error(transparent)]
    Format(#[from] crate::FormatError),
}

/// How each target vertex finds its movement (see `movemap rig --lookup`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lookup {
    /// The paper's frontal maps.
    Map,
    /// Closest point of the reference surface.
    Surface,
    /// The surface lookup on the reference's surface fitted to the target
    /// by non-rigid ICP first (the default, as `movemap rig`'s).
    #[default]
    Registered,
}

/// How movements are carried into the target (see `movemap rig --vectors`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Vectors {
    /// By the warp's overall scale (the faces' size ratio) and the units.
    #[default]
    Similarity,
    /// By the change of units alone: movements keep their physical length.
    Units,
}

/// Radial function of the anchor warp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KernelName {
    /// r² log r.
    ThinPlate,
    /// r (the default, as `movemap rig`'s).
    #[default]
    Linear,
}

/// Settings of a project.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Size of the reference maps, pixels.
    pub map_size_px: u32,
    /// Size of the target's frontal frame, pixels.
    pub frame_size_px: u32,
    /// Vertex lookup.
    pub lookup: Lookup,
    /// Warp kernel.
    pub kernel: KernelName,
    /// Warp smoothing λ ≥ 0.
    pub smoothing: f64,
    /// How movements are carried into the target.
    pub vectors: Vectors,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            map_size_px: 512,
            frame_size_px: 512,
            lookup: Lookup::default(),
            kernel: KernelName::Linear,
            smoothing: 0.0,
            vectors: Vectors::Similarity,
        }
    }
}

/// A project in memory (paths absolute).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Project {
    /// The reference's mesh with morph targets; `None`: the bundled ICT reference.
    pub reference_mesh: Option<PathBuf>,
    /// Anchors on the reference; `None`: the bundled reference's anchors.
    pub reference_anchors: Option<AnchorSet>,
    /// The target mesh.
    pub target_mesh: Option<PathBuf>,
    /// The target's unit when its file does not record one.
    pub target_unit: Option<LengthUnit>,
    /// Anchors on the target; `None`: none placed yet.
    pub target_anchors: Option<AnchorSet>,
    /// A turned target's head frame (found by detection): the target is
    /// rigged standing in it, its anchors are in it, and what is exported
    /// is turned back into the file's own frame.
    pub target_head_from_model: Option<crate::anchors_json::HeadFromModel>,
    /// Settings.
    pub settings: Settings,
    /// Pose: weight per channel name (channels not named are 0).
    pub weights: BTreeMap<String, f32>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSide {
    mesh: Option<String>,
    #[serde(default)]
    unit: Option<String>,
    anchors: Option<Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    head_from_model: Option<Value>,
}

#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FilePose {
    #[serde(default)]
    weights: BTreeMap<String, f32>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProjectFile {
    format: String,
    version: u32,
    reference: FileSide,
    target: FileSide,
    #[serde(default)]
    settings: Settings,
    #[serde(default)]
    pose: FilePose,
}

fn invalid(path: &Path, detail: impl Into<String>) -> ProjectError {
    ProjectError::Invalid {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// `path` as written in a project in `folder`: relative when it lies below
/// it, else absolute; `/` separators.
fn relative_to(path: &Path, folder: &Path) -> String {
    let shown = path.strip_prefix(folder).unwrap_or(path);
    shown.to_string_lossy().replace('\\', "/")
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

fn anchors_from_value(
    value: &Value,
    folder: &Path,
    project: &Path,
) -> Result<AnchorSet, ProjectError> {
    match value {
        Value::String(file) => Ok(crate::anchors_json::read_anchors(&folder.join(file))?),
        Value::Object(_) => {
            let bytes = serde_json::to_vec(value).map_err(|e| invalid(project, e.to_string()))?;
            Ok(crate::anchors_json::parse_anchors(&bytes, project)?)
        }
        _ => Err(invalid(
            project,
            "anchors must be an anchor file's object, a file name, or null",
        )),
    }
}

fn anchors_to_value(set: &AnchorSet) -> Value {
    serde_json::from_str(&crate::anchors_json::anchors_to_json(set)).unwrap_or(Value::Null)
}

impl Project {
    /// A new project for a target mesh, with the bundled reference.
    pub fn for_target(mesh: &Path) -> Project {
        Project {
            target_mesh: Some(absolute(mesh)),
            ..Project::default()
        }
    }

    /// Parses a project file's bytes; relative paths are resolved against
    /// the folder of `path`.
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Project, ProjectError> {
        let file: ProjectFile = serde_json::from_slice(bytes).map_err(|e| {
            invalid(
                path,
                format!("line {}, column {}: {e}", e.line(), e.column()),
            )
        })?;
        if file.format != "movemap-project" {
            return Err(invalid(
                path,
                format!(
                    "\"format\" is {:?}, expected \"movemap-project\"",
                    file.format
                ),
            ));
        }
        if file.version != PROJECT_VERSION {
            return Err(invalid(
                path,
                format!(
                    "version {} (this build reads version {PROJECT_VERSION})",
                    file.version
                ),
            ));
        }
        let folder = absolute(path.parent().unwrap_or(Path::new(".")));
        let resolve = |p: &Option<String>| p.as_ref().map(|p| folder.join(p));
        let anchors = |v: &Option<Value>| -> Result<Option<AnchorSet>, ProjectError> {
            match v {
                None | Some(Value::Null) => Ok(None),
                Some(v) => anchors_from_value(v, &folder, path).map(Some),
            }
        };
        let target_unit = match &file.target.unit {
            None => None,
            Some(u) => Some(
                u.parse::<LengthUnit>()
                    .map_err(|e| invalid(path, format!("target.unit: {e}")))?,
            ),
        };
        if file.reference.head_from_model.is_some() {
            return Err(invalid(
                path,
                "reference.head_from_model: the reference faces +z with y up as its maps do; only the target may be turned",
            ));
        }
        let target_head_from_model = match &file.target.head_from_model {
            None | Some(Value::Null) => None,
            Some(head) => {
                let bytes = serde_json::to_vec(&json!({ "head_from_model": head }))
                    .map_err(|e| invalid(path, e.to_string()))?;
                crate::anchors_json::parse_head_from_model(&bytes, path)?
            }
        };
        let s = &file.settings;
        for (name, size) in [
            ("map_size_px", s.map_size_px),
            ("frame_size_px", s.frame_size_px),
        ] {
            movemap_core::check_size_px([size; 2])
                .map_err(|e| invalid(path, format!("settings.{name}: {e}")))?;
        }
        if !(s.smoothing >= 0.0 && s.smoothing.is_finite()) {
            return Err(invalid(path, "settings.smoothing must be finite and ≥ 0"));
        }
        if let Some((name, w)) = file.pose.weights.iter().find(|(_, w)| !w.is_finite()) {
            return Err(invalid(path, format!("pose.weights.{name} is {w}")));
        }
        Ok(Project {
            reference_mesh: resolve(&file.reference.mesh),
            reference_anchors: anchors(&file.reference.anchors)?,
            target_mesh: resolve(&file.target.mesh),
            target_unit,
            target_anchors: anchors(&file.target.anchors)?,
            target_head_from_model,
            settings: file.settings,
            weights: file.pose.weights,
        })
    }

    /// Reads a project file.
    pub fn read(path: &Path) -> Result<Project, ProjectError> {
        let bytes = std::fs::read(path).map_err(|source| ProjectError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Project::parse(&bytes, path)
    }

    /// The JSON text of the project as saved at `path` (anchors inline).
    pub fn to_json(&self, path: &Path) -> String {
        let folder = absolute(path.parent().unwrap_or(Path::new(".")));
        let mut value = json!({
            "format": "movemap-project",
            "version": PROJECT_VERSION,
            "reference": {
                "mesh": self.reference_mesh.as_deref().map(|p| relative_to(p, &folder)),
                "anchors": self.reference_anchors.as_ref().map(anchors_to_value),
            },
            "target": {
                "mesh": self.target_mesh.as_deref().map(|p| relative_to(p, &folder)),
                "unit": self.target_unit.map(|u| u.symbol()),
                "anchors": self.target_anchors.as_ref().map(anchors_to_value),
            },
            "settings": self.settings,
            "pose": { "weights": self.weights.iter().filter(|(_, w)| **w != 0.0).collect::<BTreeMap<_, _>>() },
        });
        if let Some(head) = &self.target_head_from_model {
            value["target"]["head_from_model"] = json!(head);
        }
        serde_json::to_string_pretty(&value).unwrap_or_default() + "\n"
    }

    /// Saves atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), ProjectError> {
        Ok(crate::write_bytes_atomic(
            path,
            self.to_json(path).as_bytes(),
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.movemap.json")
    }

    #[test]
    fn the_demo_project_reads_and_round_trips() {
        let project = Project::read(&demo()).expect("demo project");
        assert!(project.reference_mesh.is_none());
        let target = project.target_mesh.clone().expect("target");
        assert!(target.ends_with("makehuman/head.obj") && target.is_file());
        assert_eq!(
            project.target_anchors.as_ref().map(|a| a.points.len()),
            Some(110)
        );
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("copy.movemap.json");
        let mut edited = project.clone();
        edited.weights.insert("AU12".into(), 0.75);
        edited.settings.lookup = Lookup::Surface;
        // A turned target's head frame comes back as it was.
        edited.target_head_from_model = Some(crate::anchors_json::HeadFromModel {
            rotation: [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
            centre: [0.5, 1.0, -2.0],
        });
        edited.save(&path).expect("save");
        let back = Project::read(&path).expect("reopen");
        assert_eq!(back, edited);
        // Without one, the file has no such item (older files read as they were).
        edited.target_head_from_model = None;
        assert!(!edited.to_json(&path).contains("head_from_model"));
    }

    #[test]
    fn bad_projects_name_the_file_and_the_item() {
        let path = Path::new("bad.movemap.json");
        let err = |text: &str| {
            Project::parse(text.as_bytes(), path)
                .expect_err(text)
                .to_string()
        };
        assert!(err("{").contains("bad.movemap.json: line 1"));
        let base = r#"{"format":"movemap-project","version":1,"reference":{"mesh":null,"anchors":null},"target":{"mesh":null,"anchors":null}"#;
        assert!(
            err(&format!("{base}, \"settings\": {{\"smoothing\": -1}}}}")).contains("smoothing")
        );
        assert!(err(&format!("{base}, \"settings\": {{\"map_size\": 5}}}}")).contains("map_size"));
        let version_7 = format!("{}}}", base.replace("\"version\":1", "\"version\":7"));
        assert!(err(&version_7).contains("version 7"));
        assert!(err(&format!("{base}}}").replace(
            "\"target\":{\"mesh\":null",
            "\"target\":{\"unit\":\"furlong\",\"mesh\":null"
        ))
        .contains("target.unit"));
        assert!(Project::parse(format!("{base}}}").as_bytes(), path).is_ok());
        let head = |side: &str, rows: &str| {
            format!("{base}}}").replace(
                &format!("\"{side}\":{{\"mesh\":null"),
                &format!("\"{side}\":{{\"head_from_model\":{{\"rotation\":{rows},\"centre\":[0,0,0]}},\"mesh\":null"),
            )
        };
        let turned = "[[-1,0,0],[0,1,0],[0,0,-1]]";
        assert!(Project::parse(head("target", turned).as_bytes(), path).is_ok());
        assert!(err(&head("target", "[[2,0,0],[0,1,0],[0,0,1]]")).contains("head_from_model"));
        assert!(err(&head("reference", turned)).contains("reference.head_from_model"));
    }
}
