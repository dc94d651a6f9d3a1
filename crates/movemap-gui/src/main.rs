//! `movemap-gui [PROJECT | MESH]`: the desktop application.

use std::path::PathBuf;

use movemap_gui::{MovemapApp, StartOptions, View};

const USAGE: &str = "usage: movemap-gui [--view maps|align|synthesis] [--emotion NAME] [PROJECT.movemap.json | MESH]

Opens a project, or starts one for a target mesh (.obj, .ply, .gltf, .glb) with
the bundled ICT reference. Without a file: an empty window (File > Open the demo
project). --view picks the first view; --emotion poses a preset (happiness,
sadness, surprise, fear, anger, disgust, contempt) at intensity 0.8.
Environment: MOVEMAP_GUI_RENDERER=wgpu|glow (default glow), MOVEMAP_CONFIG_DIR.";

fn fail(message: &str) -> std::process::ExitCode {
    eprintln!("movemap-gui: {message}\n\n{USAGE}");
    std::process::ExitCode::from(2)
}

fn main() -> std::process::ExitCode {
    let mut start = StartOptions::default();
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}");
                return std::process::ExitCode::SUCCESS;
            }
            "--view" => {
                start.view = match args.next().as_deref() {
                    Some("maps") => Some(View::Maps),
                    Some("align") => Some(View::Align),
                    Some("synthesis") => Some(View::Synthesis),
                    other => {
                        return fail(&format!(
                            "--view {other:?}: expected maps, align or synthesis"
                        ))
                    }
                }
            }
            "--emotion" => match args.next() {
                Some(name) if movemap_core::expressions::emotion(&name).is_some() => {
                    start.emotion = Some(name)
                }
                other => return fail(&format!("--emotion {other:?}: not a preset")),
            },
            _ if arg.starts_with('-') => return fail(&format!("unknown option {arg}")),
            _ if start.open.is_some() => return fail("give one file"),
            _ => start.open = Some(PathBuf::from(arg)),
        }
    }
    if let Some(path) = &start.open {
        if !path.is_file() {
            eprintln!("movemap-gui: {}: no such file", path.display());
            return std::process::ExitCode::from(1);
        }
    }
    let renderer = match std::env::var("MOVEMAP_GUI_RENDERER").as_deref() {
        Ok("wgpu") => eframe::Renderer::Wgpu,
        _ => eframe::Renderer::Glow,
    };
    let options = eframe::NativeOptions {
        renderer,
        viewport: egui::ViewportBuilder::default()
            .with_title("movemap")
            .with_inner_size([1400.0, 860.0]),
        ..Default::default()
    };
    match eframe::run_native(
        "movemap",
        options,
        Box::new(move |cc| Ok(Box::new(MovemapApp::new(cc, start)))),
    ) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("movemap-gui: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
