//! `movemap-gui [PROJECT | MESH]`: the desktop application.

use std::path::PathBuf;

use movemap_gui::{MovemapApp, StartOptions};

const USAGE: &str = "usage: movemap-gui [PROJECT.movemap.json | MESH.obj|.ply|.gltf|.glb]

Opens a project, or starts one for a target mesh (with the bundled ICT
reference). Without an argument: an empty window (File ▸ Open the demo project).
Environment: MOVEMAP_GUI_RENDERER=wgpu|glow (default glow), MOVEMAP_CONFIG_DIR.";

fn main() -> std::process::ExitCode {
    let mut args = std::env::args_os().skip(1);
    let open = args.next().map(PathBuf::from);
    if args.next().is_some() || open.as_deref().is_some_and(|p| p == "--help" || p == "-h") {
        eprintln!("{USAGE}");
        return std::process::ExitCode::from(2);
    }
    if let Some(path) = &open {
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
    let start = StartOptions {
        open,
        ..StartOptions::default()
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
