//! The synthesis view (paper §4): the rigged target in a 3D viewport (orbit,
//! pan, zoom, shaded or wireframe), one slider per channel grouped upper and
//! lower face, emotion presets with a master intensity, and playback of an
//! OpenFace / Py-Feat CSV or an ARKit take (Live Link Face, MediaPipe) on a
//! timeline.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use egui::{Sense, Vec2};
use movemap_core::expressions::{add_channel_weight, emotion_weights, EMOTIONS};
use movemap_core::glam::Vec2 as GVec2;

use super::{is_upper_face, Action, ImageSlot};
use crate::prompt::PathPurpose;
use crate::session::Session;
use crate::viewport::{Camera, Framing, Rasteriser, Scene, Style};

/// What a track's columns are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackKind {
    /// Action Units (OpenFace, Py-Feat).
    Au,
    /// ARKit blendshapes (Live Link Face, MediaPipe), mapped as `movemap animate --arkit` maps them.
    Arkit,
}

/// Frames of AU intensities or ARKit weights read from a file, bad frames held.
#[derive(Clone, Debug)]
pub struct Track {
    /// The file.
    pub path: std::path::PathBuf,
    /// What the columns are.
    pub kind: TrackKind,
    /// Column names: AUs (`AU12`) or ARKit shapes as the file spells them.
    pub names: Vec<String>,
    /// Frame times, seconds.
    pub times_s: Vec<f64>,
    /// Per frame, per column, 0–1 (frames without a face hold the last good one).
    pub intensities: Vec<Vec<f32>>,
}

impl Track {
    /// The frame shown at `t` seconds.
    pub fn frame_at(&self, t: f64) -> usize {
        self.times_s.partition_point(|&s| s <= t).saturating_sub(1)
    }

    /// Length in seconds.
    pub fn duration_s(&self) -> f64 {
        self.times_s.last().copied().unwrap_or(0.0)
    }
}

/// Frames below this tracker confidence hold the last good frame (as `movemap animate`).
pub const MIN_CONFIDENCE: f32 = 0.75;

/// State of the synthesis view.
pub struct SynthesisView {
    /// Viewport camera.
    pub camera: Camera,
    /// Shading and wireframe.
    pub style: Style,
    /// Sliders for the shapes (true) or the Action Units (false).
    pub show_shapes: bool,
    /// Emotion preset chosen (index into [`EMOTIONS`]).
    pub emotion: usize,
    /// Master intensity of the preset.
    pub intensity: f32,
    /// Whether the preset follows the master intensity (until a slider moves).
    pub emotion_active: bool,
    /// The loaded CSV.
    pub track: Option<Track>,
    /// Playback position, seconds.
    pub time_s: f64,
    /// Show the time per frame.
    pub show_timing: bool,
    /// Time of the last viewport draw, ms.
    pub last_draw_ms: f64,
    /// Whether the viewport was drawn in this frame.
    pub drew: bool,
    playing: bool,
    last_tick: Option<Instant>,
    generation: u64,
    drawn: Option<(Camera, Style, [u32; 2], u64)>,
    framing: Option<Framing>,
    raster: Rasteriser,
    rgba: Vec<[u8; 4]>,
    size_px: [u32; 2],
    slot: ImageSlot,
}

impl Default for SynthesisView {
    fn default() -> Self {
        SynthesisView {
            camera: Camera::default(),
            style: Style::default(),
            show_shapes: false,
            emotion: 0,
            intensity: 0.8,
            emotion_active: false,
            track: None,
            time_s: 0.0,
            show_timing: false,
            last_draw_ms: 0.0,
            drew: false,
            playing: false,
            last_tick: None,
            generation: 0,
            drawn: None,
            framing: None,
            raster: Rasteriser::default(),
            rgba: Vec::new(),
            size_px: [0, 0],
            slot: ImageSlot::pixel_exact(),
        }
    }
}

impl SynthesisView {
    /// The posed mesh changed: draw again.
    pub fn mesh_changed(&mut self) {
        self.generation += 1;
    }

    /// Whether a track is playing.
    pub fn playing(&self) -> bool {
        self.playing
    }

    /// Reads an OpenFace or Py-Feat CSV (Py-Feat frames at 30 fps), or else
    /// an ARKit take (Live Link Face CSV, CSV of weights, MediaPipe JSON).
    pub fn load_track(&mut self, path: &Path) -> Result<()> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let track = match movemap_io::au_csv::read_au_csv(&bytes, path, 30.0) {
            Ok(track) => {
                let Some((intensities, _)) = track.held_intensities(MIN_CONFIDENCE) else {
                    bail!(
                        "{}: no frame has success = 1 and confidence ≥ {MIN_CONFIDENCE}",
                        path.display()
                    );
                };
                Track {
                    path: path.to_path_buf(),
                    kind: TrackKind::Au,
                    names: track.aus,
                    times_s: track.times_s,
                    intensities,
                }
            }
            Err(au_error) => {
                use movemap_io::arkit_weights::{read_weights, WeightScale};
                match read_weights(&bytes, path, None, None, WeightScale::Auto) {
                    Ok(take) => Track {
                        path: path.to_path_buf(),
                        kind: TrackKind::Arkit,
                        names: take.names,
                        times_s: take.times_s,
                        intensities: take.weights,
                    },
                    Err(arkit_error) => {
                        bail!("{au_error}; read as ARKit weights instead: {arkit_error}")
                    }
                }
            }
        };
        self.track = Some(track);
        self.time_s = 0.0;
        self.playing = false;
        Ok(())
    }

    /// Writes the viewport as drawn last to a PNG (atomically).
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let [w, h] = self.size_px;
        if w == 0 || h == 0 {
            bail!("the viewport has not been drawn yet");
        }
        let image = image::RgbaImage::from_raw(w, h, self.rgba.as_flattened().to_vec())
            .context("viewport buffer size")?;
        let mut bytes = Vec::new();
        image
            .write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .context("encoding PNG")?;
        movemap_io::write_bytes_atomic(path, &bytes)?;
        Ok(())
    }
}

/// Weights of every channel for frame `frame` of `track` (columns the
/// channels cannot take are skipped; they are listed by [`unknown_aus`]).
pub fn track_weights(track: &Track, frame: usize, channels: &[String]) -> Vec<f32> {
    let mut weights = vec![0.0; channels.len()];
    match track.kind {
        TrackKind::Au => {
            for (au, v) in track.names.iter().zip(&track.intensities[frame]) {
                let _ = add_channel_weight(channels, au, *v, &mut weights);
            }
        }
        TrackKind::Arkit => {
            movemap_core::arkit::ShapeMapping::new(&track.names, channels)
                .channel_weights(&track.intensities[frame], &mut weights);
        }
    }
    weights
}

/// The columns of `track` that `channels` cannot take.
pub fn unknown_aus(track: &Track, channels: &[String]) -> Vec<String> {
    match track.kind {
        TrackKind::Au => {
            let mut scratch = vec![0.0; channels.len()];
            track
                .names
                .iter()
                .filter(|au| add_channel_weight(channels, au, 0.0, &mut scratch).is_err())
                .cloned()
                .collect()
        }
        TrackKind::Arkit => {
            let m = movemap_core::arkit::ShapeMapping::new(&track.names, channels);
            m.unknown.into_iter().chain(m.not_in_rig).collect()
        }
    }
}

fn sliders(
    view: &mut SynthesisView,
    session: &mut Session,
    ui: &mut egui::Ui,
    actions: &mut Vec<Action>,
) {
    ui.heading("Expression");
    ui.horizontal(|ui| {
        egui::ComboBox::from_label("emotion")
            .selected_text(EMOTIONS[view.emotion].name)
            .show_ui(ui, |ui| {
                for (k, e) in EMOTIONS.iter().enumerate() {
                    ui.selectable_value(&mut view.emotion, k, e.name)
                        .on_hover_text(e.formula);
                }
            });
    });
    let master = ui.add(egui::Slider::new(&mut view.intensity, 0.0..=1.0).text("intensity"));
    let mut apply = false;
    ui.horizontal(|ui| {
        apply = ui.button("Apply").clicked();
        if ui.button("Reset").clicked() {
            session.weights.iter_mut().for_each(|w| *w = 0.0);
            session.pose();
            view.emotion_active = false;
            view.mesh_changed();
            actions.push(Action::PoseChanged);
        }
    });
    if apply || (master.changed() && view.emotion_active) {
        match emotion_weights(
            &session.channel_names,
            &EMOTIONS[view.emotion],
            view.intensity,
        ) {
            Ok(w) => {
                session.weights = w;
                session.pose();
                view.emotion_active = true;
                view.mesh_changed();
                actions.push(Action::PoseChanged);
            }
            Err(e) => actions.push(Action::Error(e.to_string())),
        }
    }
    ui.separator();
    ui.horizontal(|ui| {
        ui.selectable_value(&mut view.show_shapes, false, "Action Units");
        ui.selectable_value(&mut view.show_shapes, true, "Shapes");
    });
    if session.rig.is_none() {
        ui.label("(no rig yet: place the anchors in the Align view)");
    }
    let mut changed = None;
    egui::ScrollArea::vertical().show(ui, |ui| {
        for (title, upper) in [("Upper face", true), ("Lower face", false)] {
            egui::CollapsingHeader::new(title)
                .default_open(true)
                .show(ui, |ui| {
                    for (k, name) in session.channel_names.iter().enumerate() {
                        let is_au = name.starts_with("AU");
                        if is_au == view.show_shapes || is_upper_face(name) != upper {
                            continue;
                        }
                        let mut w = session.weights[k];
                        if ui
                            .add(egui::Slider::new(&mut w, 0.0..=1.0).text(name))
                            .changed()
                        {
                            changed = Some((k, w));
                        }
                    }
                });
        }
    });
    if let Some((k, w)) = changed {
        session.set_weight(k, w);
        view.emotion_active = false;
        view.mesh_changed();
        actions.push(Action::PoseChanged);
    }
}

fn timeline(
    view: &mut SynthesisView,
    session: &mut Session,
    ui: &mut egui::Ui,
    actions: &mut Vec<Action>,
) {
    let mut load = false;
    ui.horizontal(|ui| {
        load = ui
            .button("Load a take (OpenFace, Py-Feat, ARKit)…")
            .clicked();
        let Some(track) = &view.track else {
            return;
        };
        let label = if view.playing { "Pause" } else { "Play" };
        if ui.button(label).clicked() {
            view.playing = !view.playing;
            view.last_tick = None;
            if view.time_s >= track.duration_s() {
                view.time_s = 0.0;
            }
        }
        if view.playing {
            let now = Instant::now();
            if let Some(last) = view.last_tick {
                view.time_s += (now - last).as_secs_f64();
            }
            view.last_tick = Some(now);
            if view.time_s >= track.duration_s() {
                view.time_s = track.duration_s();
                view.playing = false;
            }
        }
        let before = view.time_s;
        let duration = track.duration_s().max(1e-6);
        ui.add(egui::Slider::new(&mut view.time_s, 0.0..=duration).text("time (s)"));
        let frame = track.frame_at(view.time_s);
        ui.label(format!(
            "frame {} of {} · {}",
            frame + 1,
            track.times_s.len(),
            track
                .path
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default()
        ));
        if view.playing || before != view.time_s {
            session.weights = track_weights(track, frame, &session.channel_names);
            session.pose();
            view.emotion_active = false;
            view.mesh_changed();
        }
    });
    if load {
        actions.push(Action::AskPath(PathPurpose::Track));
    }
}

fn viewport(view: &mut SynthesisView, session: &Session, ui: &mut egui::Ui) {
    let Some(target) = &session.target else {
        ui.label("No target: File > Open a mesh.");
        return;
    };
    ui.horizontal(|ui| {
        ui.checkbox(&mut view.style.wireframe, "wireframe");
        if ui.button("Front view").clicked() {
            view.camera = Camera::default();
        }
        ui.checkbox(&mut view.show_timing, "timing");
        if view.show_timing {
            ui.label(format!("draw {:.1} ms", view.last_draw_ms));
        }
    });
    let size = ui.available_size().max(Vec2::splat(64.0));
    let ppp = ui.ctx().pixels_per_point();
    let size_px = [(size.x * ppp) as u32, (size.y * ppp) as u32];
    let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
    if response.dragged_by(egui::PointerButton::Primary) {
        let d = response.drag_delta();
        view.camera.orbit(GVec2::new(d.x, d.y));
    }
    if response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
    {
        let d = response.drag_delta();
        view.camera.pan_by(GVec2::new(d.x, d.y), size.y);
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            view.camera.zoom(scroll);
        }
    }
    if response.double_clicked() {
        view.camera = Camera::default();
    }
    let framing = *view.framing.get_or_insert_with(|| {
        // Cull back faces when the mesh's winding is known: half the work.
        view.style.cull =
            crate::viewport::outward_winding(target.mesh.positions(), &target.triangles);
        match &target.character {
            // A character is framed on its head (the frame is fitted to it),
            // not on its whole body.
            Some(_) => Framing::of(&crate::session::in_frame(
                target.mesh.positions(),
                &target.frame,
            )),
            None => Framing::of(target.mesh.positions()),
        }
    });
    let key = (view.camera, view.style, size_px, view.generation);
    if view.drawn != Some(key) {
        let started = Instant::now();
        view.raster.draw(
            Scene {
                positions: &session.posed,
                triangles: &target.triangles,
                colours: target.colours.as_deref(),
            },
            &view.camera,
            &framing,
            &view.style,
            size_px,
            &mut view.rgba,
        );
        view.size_px = size_px;
        view.slot.invalidate();
        view.drawn = Some(key);
        view.last_draw_ms = started.elapsed().as_secs_f64() * 1e3;
        view.drew = true;
    }
    let rgba = &view.rgba;
    let texture = view.slot.texture_with(ui.ctx(), "viewport", || {
        crate::viewport::colour_image(rgba, size_px)
    });
    ui.painter().image(
        texture.id(),
        rect,
        egui::Rect::from_min_max(egui::Pos2::ZERO, egui::pos2(1.0, 1.0)),
        egui::Color32::WHITE,
    );
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Image, true, "3D viewport"));
}

impl SynthesisView {
    /// Draws the synthesis view of `session` (sliders, timeline, viewport),
    /// applies pose edits to it, and returns what the application must do.
    pub fn show(&mut self, ui: &mut egui::Ui, session: &mut Session) -> Vec<Action> {
        let mut actions = Vec::new();
        egui::Panel::left("sliders")
            .default_size(300.0)
            .show(ui, |ui| sliders(self, session, ui, &mut actions));
        egui::Panel::bottom("timeline").show(ui, |ui| timeline(self, session, ui, &mut actions));
        egui::CentralPanel::default_margins().show(ui, |ui| viewport(self, session, ui));
        actions
    }
}
