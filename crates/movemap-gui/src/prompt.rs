//! The path prompt (the file dialog): what it is for and what was typed.

/// What a path prompt is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathPurpose {
    /// Open a project, or a mesh as a new project's target.
    Open,
    /// Save the project under a new name.
    SaveAs,
    /// Load an OpenFace / Py-Feat CSV.
    Track,
    /// Write the rig as GLB.
    ExportRig,
    /// Write the posed mesh (OBJ, PLY, GLB).
    ExportPosed,
    /// Write the viewport as PNG.
    ExportPng,
    /// Write a live take (GLB, and a CSV beside it).
    Recording,
}

/// A path prompt (the file dialog).
#[derive(Clone, Debug)]
pub struct PathPrompt {
    /// What it is for.
    pub purpose: PathPurpose,
    /// The path typed so far.
    pub text: String,
    /// For a mesh opened as a target: its unit when the file records none.
    pub unit: Option<movemap_core::LengthUnit>,
}
