//! # movemap-gui
//!
//! The desktop application (egui/eframe): the reference's movement maps,
//! anchor placement with the live blend check, and the rigged target with
//! expression sliders. Its logic (project files, the loaded session, jobs,
//! the CPU viewport) is plain Rust below [`app`], tested without a window.
#![warn(missing_docs)]

pub mod app;
pub mod history;
pub mod jobs;
pub mod live;
pub mod project;
pub mod prompt;
pub mod session;
pub mod viewport;
pub mod views;

pub use app::{MovemapApp, StartOptions, View};
