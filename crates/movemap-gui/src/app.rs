//! The application shell: menus, the project's life (open, save, autosave,
//! recovery, recent files), the background jobs and the three views.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui::{Color32, RichText};
use movemap_core::rig::{Rig, RigReport};

use crate::history::{AnchorState, History};
use crate::jobs::{Job, Outcome};
use crate::project::{autosave_path, config_dir, pending_recovery, Project, RecentFiles};
pub use crate::prompt::{PathPrompt, PathPurpose};
use crate::session::{rig_target, Session};
use crate::views::align::{AlignView, EditState};
use crate::views::{maps::MapsView, synthesis::SynthesisView, Action};

/// The three views of the paper's tools.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Movement maps of the reference (paper §2).
    Maps,
    /// Anchors and the blend check (paper §3).
    Align,
    /// The rigged target with sliders (paper §4).
    Synthesis,
}

/// How the application starts.
#[derive(Clone, Debug, Default)]
pub struct StartOptions {
    /// A project file, or a mesh to start a new project for.
    pub open: Option<PathBuf>,
    /// The configuration folder (recent files, untitled autosave); default [`config_dir`].
    pub config_dir: Option<PathBuf>,
    /// Seconds between autosaves of unsaved changes.
    pub autosave_s: Option<f64>,
    /// The view to show once the project is open.
    pub view: Option<View>,
    /// An emotion preset to pose once the project is open (intensity 0.8).
    pub emotion: Option<String>,
}

/// The application: the project's life, the jobs, and the three views,
/// which draw from the session and hand back [`Action`]s that it applies.
pub struct MovemapApp {
    /// The loaded project.
    session: Option<Session>,
    /// Where it is saved (None: untitled).
    project_path: Option<PathBuf>,
    /// The view shown.
    view: View,
    /// Errors to show (newest last), dismissable.
    errors: Vec<String>,
    /// A one-line notice (saved, exported …).
    notice: Option<String>,
    /// Unsaved changes.
    dirty: bool,
    /// An autosave newer than the project, offered for recovery.
    recovery: Option<PathBuf>,
    /// Undo and redo of anchor edits.
    history: History,
    /// Recently opened projects.
    recent: RecentFiles,
    /// Open path prompt.
    prompt: Option<PathPrompt>,
    loading: Option<Job<Session>>,
    rigging: Option<(Job<(Rig, RigReport)>, u64)>,
    /// Bumped whenever anchors change (a rig started for an older one is stale).
    anchors_generation: u64,
    maps: MapsView,
    align: AlignView,
    /// State of the synthesis view (camera, presets, the loaded CSV).
    synthesis: SynthesisView,
    /// Live input (Live Link Face, VMC) and its recording.
    live: crate::live::LivePanel,
    config: PathBuf,
    start: StartOptions,
    /// `MOVEMAP_GUI_FRAME_LOG=1`: print the time of every frame that redrew the viewport.
    frame_log: bool,
    drew_last_frame: bool,
    autosave_every: Duration,
    last_autosave: Instant,
    ctx: Option<egui::Context>,
}

impl MovemapApp {
    /// The application, starting to open `options.open` if given.
    pub fn new(cc: &eframe::CreationContext<'_>, options: StartOptions) -> MovemapApp {
        let mut app = MovemapApp::headless(options.clone());
        app.ctx = Some(cc.egui_ctx.clone());
        cc.egui_ctx.set_theme(egui::Theme::Dark);
        match options.open {
            Some(path) => app.open(&path),
            None => {
                app.recovery = pending_recovery(None, &app.config);
            }
        }
        app
    }

    /// The application without a window (for tests of its logic).
    pub fn headless(options: StartOptions) -> MovemapApp {
        let config = options.config_dir.clone().unwrap_or_else(config_dir);
        MovemapApp {
            session: None,
            project_path: None,
            view: View::Synthesis,
            errors: Vec::new(),
            notice: None,
            dirty: false,
            recovery: None,
            history: History::default(),
            recent: RecentFiles::load(&config),
            prompt: None,
            loading: None,
            rigging: None,
            anchors_generation: 0,
            maps: MapsView::default(),
            align: AlignView::default(),
            synthesis: SynthesisView::default(),
            live: crate::live::LivePanel::default(),
            config,
            start: options.clone(),
            frame_log: std::env::var("MOVEMAP_GUI_FRAME_LOG").is_ok_and(|v| v == "1"),
            drew_last_frame: false,
            autosave_every: Duration::from_secs_f64(options.autosave_s.unwrap_or(30.0)),
            last_autosave: Instant::now(),
            ctx: None,
        }
    }

    /// The channel the maps view shows.
    pub fn maps_channel(&self) -> usize {
        self.maps.channel
    }

    /// The loaded project, once loading has finished.
    pub fn session(&self) -> Option<&Session> {
        self.session.as_ref()
    }

    /// The view shown.
    pub fn view(&self) -> View {
        self.view
    }

    /// Errors shown in the window (newest last).
    pub fn errors(&self) -> &[String] {
        &self.errors
    }

    /// Whether the project has unsaved changes.
    pub fn is_dirty(&self) -> bool {
        self.dirty
    }

    /// Where the project is saved (None: untitled).
    pub fn project_path(&self) -> Option<&Path> {
        self.project_path.as_deref()
    }

    /// The autosave offered for recovery, if any.
    pub fn recovery(&self) -> Option<&Path> {
        self.recovery.as_deref()
    }

    /// Recently opened projects, newest first.
    pub fn recent_files(&self) -> &[PathBuf] {
        &self.recent.paths
    }

    /// Whether an anchor edit can be undone.
    pub fn can_undo(&self) -> bool {
        self.history.can_undo()
    }

    /// The synthesis view's state (camera, presets, the loaded track).
    pub fn synthesis(&self) -> &SynthesisView {
        &self.synthesis
    }

    /// The live input.
    pub fn live(&self) -> &crate::live::LivePanel {
        &self.live
    }

    /// The live input, to start, stop or record it.
    pub fn live_mut(&mut self) -> &mut crate::live::LivePanel {
        &mut self.live
    }

    /// Writes the live take stopped last to `path` (GLB) and `path.csv`.
    pub fn write_live_take(&mut self, path: &Path) -> anyhow::Result<()> {
        let Some(session) = &self.session else {
            anyhow::bail!("no project is open");
        };
        self.live.write_take(path, session)
    }

    /// Loads an OpenFace or Py-Feat CSV onto the synthesis view's timeline.
    pub fn load_track(&mut self, path: &Path) -> anyhow::Result<()> {
        self.synthesis.load_track(path)
    }

    /// Sets one channel's weight and reposes, as its slider does.
    pub fn set_weight(&mut self, channel: usize, weight: f32) {
        if let Some(session) = &mut self.session {
            session.set_weight(channel, weight);
            self.synthesis.mesh_changed();
            self.dirty = true;
        }
    }

    /// Replaces the anchors as an edit of the user's: the current ones go to
    /// the undo history, then [`MovemapApp::set_anchor_state`].
    pub fn edit_anchors(&mut self, state: AnchorState) {
        let before = self.anchor_state();
        self.history.record(before);
        self.set_anchor_state(state);
    }

    /// Fills the target's anchors from the bundled template whose topology
    /// matches (the align view's button).
    pub fn fill_target_anchors_from_template(&mut self) {
        let Some(session) = &mut self.session else {
            return;
        };
        let mut actions = Vec::new();
        crate::views::align::fill_from_template(&mut self.align, session, &mut actions);
        self.apply(actions);
    }

    /// Applies what a view asked for.
    fn apply(&mut self, actions: Vec<Action>) {
        for action in actions {
            match action {
                Action::RecordAnchors(state) => self.history.record(state),
                Action::AnchorsChanged { finished } => self.anchors_changed(finished),
                Action::Undo => self.undo(),
                Action::Redo => self.redo(),
                Action::PoseChanged => self.dirty = true,
                Action::Notice(text) => self.notice = Some(text),
                Action::Error(text) => self.errors.push(text),
                Action::AskPath(purpose) => self.ask_path(purpose),
                Action::Reload(project) => {
                    self.start_loading(*project);
                    self.dirty = true;
                }
            }
        }
    }

    /// Whether a load or a rig is running.
    pub fn busy(&self) -> bool {
        self.loading.is_some() || self.rigging.is_some()
    }

    /// Blocks until the running jobs end and takes their results.
    pub fn wait_for_jobs(&mut self) {
        if let Some(job) = &mut self.loading {
            let outcome = job.wait();
            self.loading = None;
            if let Some(outcome) = outcome {
                self.finish_loading(outcome);
            }
        }
        if let Some((job, generation)) = &mut self.rigging {
            let generation = *generation;
            let outcome = job.wait();
            self.rigging = None;
            if let Some(outcome) = outcome {
                self.finish_rigging(outcome, generation);
            }
        }
    }

    /// Opens a project file, or starts a project for a mesh file.
    pub fn open(&mut self, path: &Path) {
        self.open_with_unit(path, None);
    }

    /// [`MovemapApp::open`], with the unit of a mesh whose file records none.
    pub fn open_with_unit(&mut self, path: &Path, unit: Option<movemap_core::LengthUnit>) {
        // A VRM avatar is a mesh (a GLB) to rig, not a project.
        let is_mesh = movemap_io::MeshFormat::from_path(path).is_ok()
            || path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("vrm"));
        let project = if is_mesh {
            let mut project = Project::for_target(path);
            project.target_unit = unit;
            Ok(project)
        } else {
            Project::read(path)
        };
        match project {
            Ok(project) => {
                let project_path = (!is_mesh).then(|| path.to_path_buf());
                if let Some(p) = &project_path {
                    if let Err(e) = self.recent.add(p, &self.config) {
                        self.errors.push(format!("recent files: {e}"));
                    }
                }
                self.recovery = pending_recovery(project_path.as_deref(), &self.config);
                self.project_path = project_path;
                self.start_loading(project);
                self.dirty = is_mesh;
            }
            Err(e) => self.errors.push(e.to_string()),
        }
    }

    /// Loads `project` in the background, replacing the current one when done.
    pub fn start_loading(&mut self, project: Project) {
        if let Some(job) = &self.loading {
            job.progress.cancel();
        }
        self.loading = Some(Job::spawn(
            "opening the project",
            self.ctx.clone(),
            move |p| Session::load(project, p),
        ));
    }

    fn finish_loading(&mut self, outcome: Outcome<Session>) {
        match outcome {
            Outcome::Done(session) => {
                self.history.clear();
                self.anchors_generation += 1;
                self.maps = MapsView::default();
                // A channel that moves a lot is a better first sight than the
                // first in the list.
                self.maps.channel = session
                    .channel_names
                    .iter()
                    .position(|n| n == "jawOpen")
                    .unwrap_or(0);
                self.align = AlignView::default();
                self.synthesis = SynthesisView::default();
                if let Some(e) = session
                    .target
                    .as_ref()
                    .and_then(|t| t.character_error.clone())
                {
                    self.errors.push(e);
                }
                if session.target.is_none() {
                    self.view = View::Maps;
                } else if session.alignment.warp.is_none() {
                    self.view = View::Align;
                }
                self.session = Some(session);
                if let Some(view) = self.start.view.take() {
                    self.view = view;
                }
                if let Some(name) = self.start.emotion.take() {
                    self.pose_emotion(&name, 0.8);
                }
            }
            Outcome::Failed(e) => self.errors.push(e),
            Outcome::Cancelled => self.notice = Some("opening cancelled".into()),
        }
    }

    /// Poses an emotion preset at `intensity` (as the synthesis view's Apply).
    pub fn pose_emotion(&mut self, name: &str, intensity: f32) {
        let Some(session) = &mut self.session else {
            return;
        };
        let Some(k) = movemap_core::expressions::EMOTIONS
            .iter()
            .position(|e| e.name.eq_ignore_ascii_case(name))
        else {
            self.errors.push(format!("no emotion preset {name:?}"));
            return;
        };
        let preset = &movemap_core::expressions::EMOTIONS[k];
        match movemap_core::expressions::emotion_weights(&session.channel_names, preset, intensity)
        {
            Ok(w) => {
                session.weights = w;
                session.pose();
                self.synthesis.emotion = k;
                self.synthesis.intensity = intensity;
                self.synthesis.emotion_active = true;
                self.synthesis.mesh_changed();
            }
            Err(e) => self.errors.push(e.to_string()),
        }
    }

    /// Starts rigging the target with the current anchors (the rig shown
    /// stays until the new one is ready).
    pub fn start_rigging(&mut self) {
        let Some(session) = &self.session else {
            return;
        };
        let (Some(target), Some(_), Some(pairs)) = (
            session.target.clone(),
            session.alignment.warp.as_ref(),
            session.alignment.pairs.clone(),
        ) else {
            return;
        };
        if let Some((job, _)) = &self.rigging {
            job.progress.cancel();
        }
        let reference = session.reference.clone();
        let settings = session.project.settings.clone();
        let names = session.channel_names.clone();
        let job = Job::spawn("rigging the target", self.ctx.clone(), move |p| {
            p.step(
                0.1,
                format!("rigging {} vertices", target.mesh.vertex_count()),
            )?;
            rig_target(&reference, &target, &pairs, &settings, &names)
        });
        self.rigging = Some((job, self.anchors_generation));
    }

    fn finish_rigging(&mut self, outcome: Outcome<(Rig, RigReport)>, generation: u64) {
        match outcome {
            Outcome::Done((rig, report)) => {
                if let Some(session) = &mut self.session {
                    if let Some(why) = report.mouth_line.as_ref().and_then(|m| m.fallback.as_ref())
                    {
                        self.errors
                            .push(format!("surface lookup: the anchors alone: {why}"));
                    }
                    if let (movemap_io::project_json::Vectors::Similarity, Some(warning)) = (
                        session.project.settings.vectors,
                        report.far_physical_scale_warning(),
                    ) {
                        self.errors.push(format!(
                            "{warning}: the vectors \"units (physical length)\" keep their length"
                        ));
                    }
                    // The face's scale alone where a unit is unknown: said.
                    if session.project.settings.vectors
                        == movemap_io::project_json::Vectors::Similarity
                        && report.unit_ratio.is_none()
                    {
                        self.errors.push(format!(
                            "a unit is unknown: the movements are scaled by the face's size alone ({:.3}×), not drawn toward life size",
                            report.face_scale
                        ));
                    }
                    if let Some(share) = report.neck_left_out {
                        self.errors.push(format!(
                            "the neck's anchors were left out: with them the warp folded {:.1} % of the face",
                            100.0 * share
                        ));
                    }
                    session.rig = Some(rig);
                    session.rig_report = Some(report);
                    session.pose();
                    self.synthesis.mesh_changed();
                }
                if generation != self.anchors_generation {
                    // Anchors moved while it ran.
                    self.start_rigging();
                }
            }
            Outcome::Failed(e) => self.errors.push(e),
            Outcome::Cancelled => {}
        }
    }

    fn poll_jobs(&mut self) {
        if let Some(job) = &mut self.loading {
            if let Some(outcome) = job.poll() {
                self.loading = None;
                self.finish_loading(outcome);
            }
        }
        if let Some((job, generation)) = &mut self.rigging {
            let generation = *generation;
            if let Some(outcome) = job.poll() {
                self.rigging = None;
                self.finish_rigging(outcome, generation);
            }
        }
    }

    /// The anchors as they are (for undo).
    pub fn anchor_state(&self) -> AnchorState {
        self.session
            .as_ref()
            .map(crate::views::align::anchor_state)
            .unwrap_or_default()
    }

    /// Replaces the anchors (undo, redo, templates), refits and re-rigs.
    pub fn set_anchor_state(&mut self, state: AnchorState) {
        if let Some(session) = &mut self.session {
            session.alignment.reference_px = state.reference_px;
            session.alignment.target_px = state.target_px;
            session.refit();
        }
        self.anchors_changed(true);
    }

    /// Bookkeeping after anchors moved; `finished` (not mid-drag) re-rigs.
    pub fn anchors_changed(&mut self, finished: bool) {
        self.anchors_generation += 1;
        self.dirty = true;
        self.align.images_changed();
        if finished {
            self.start_rigging();
        }
    }

    /// Undoes the last anchor edit.
    pub fn undo(&mut self) {
        let current = self.anchor_state();
        if let Some(previous) = self.history.undo(current) {
            self.set_anchor_state(previous);
        }
    }

    /// Redoes the last undone anchor edit.
    pub fn redo(&mut self) {
        let current = self.anchor_state();
        if let Some(next) = self.history.redo(current) {
            self.set_anchor_state(next);
        }
    }

    /// Saves to `path` (atomically), makes it the project's path, removes the autosave.
    pub fn save_as(&mut self, path: &Path) {
        let Some(session) = &mut self.session else {
            return;
        };
        let project = session.current_project();
        match project.save(path) {
            Ok(()) => {
                session.project = project;
                let old_autosave = autosave_path(self.project_path.as_deref(), &self.config);
                let _ = std::fs::remove_file(old_autosave);
                let _ = std::fs::remove_file(autosave_path(Some(path), &self.config));
                self.project_path = Some(path.to_path_buf());
                self.dirty = false;
                self.recovery = None;
                if let Err(e) = self.recent.add(path, &self.config) {
                    self.errors.push(format!("recent files: {e}"));
                }
                self.notice = Some(format!("saved {}", path.display()));
            }
            Err(e) => self.errors.push(e.to_string()),
        }
    }

    /// Saves where the project came from, or asks for a path.
    pub fn save(&mut self) {
        match self.project_path.clone() {
            Some(path) => self.save_as(&path),
            None => self.ask_path(PathPurpose::SaveAs),
        }
    }

    /// Writes the unsaved state beside the project (or in the configuration folder).
    pub fn autosave(&mut self) {
        let Some(session) = &self.session else {
            return;
        };
        let path = autosave_path(self.project_path.as_deref(), &self.config);
        // Paths in the autosave resolve against the project's folder.
        let project = session.current_project();
        if let Err(e) = project.save(&path) {
            self.errors.push(format!("autosave: {e}"));
        }
        self.last_autosave = Instant::now();
    }

    /// Opens the pending autosave instead of the saved project.
    pub fn recover(&mut self) {
        let Some(autosave) = self.recovery.take() else {
            return;
        };
        match Project::read(&autosave) {
            Ok(project) => {
                self.start_loading(project);
                self.dirty = true;
                self.notice = Some(format!(
                    "recovered unsaved changes from {}",
                    autosave.display()
                ));
            }
            Err(e) => self.errors.push(e.to_string()),
        }
    }

    /// Drops the pending autosave.
    pub fn discard_recovery(&mut self) {
        if let Some(autosave) = self.recovery.take() {
            let _ = std::fs::remove_file(autosave);
        }
    }

    fn ask_path(&mut self, purpose: PathPurpose) {
        let folder = self
            .project_path
            .as_deref()
            .and_then(Path::parent)
            .map(|p| p.display().to_string() + "/")
            .unwrap_or_default();
        let text = match purpose {
            PathPurpose::SaveAs => format!("{folder}project.movemap.json"),
            PathPurpose::ExportRig => {
                let vrm = self.session.as_ref().is_some_and(|s| {
                    s.target
                        .as_ref()
                        .and_then(|t| t.character.as_ref())
                        .is_some_and(|c| c.character.asset.vrm_version().is_some())
                });
                format!("{folder}rig.{}", if vrm { "vrm" } else { "glb" })
            }
            PathPurpose::ExportPosed => format!("{folder}posed.obj"),
            PathPurpose::ExportPng => format!("{folder}view.png"),
            PathPurpose::Recording => format!("{folder}take.glb"),
            _ => folder,
        };
        self.prompt = Some(PathPrompt {
            purpose,
            text,
            unit: None,
        });
    }

    fn answer_prompt(
        &mut self,
        purpose: PathPurpose,
        path: PathBuf,
        unit: Option<movemap_core::LengthUnit>,
    ) {
        match purpose {
            PathPurpose::Open => self.open_with_unit(&path, unit),
            PathPurpose::SaveAs => self.save_as(&path),
            PathPurpose::Track => {
                if let Err(e) = self.synthesis.load_track(&path) {
                    self.errors.push(format!("{e:#}"));
                }
            }
            PathPurpose::ExportRig if self.session.as_ref().is_some_and(Session::is_character) => {
                let Some(session) = &self.session else {
                    return;
                };
                match session.write_rigged_character(&path) {
                    Ok(notice) => self.notice = Some(notice),
                    Err(e) => self.errors.push(format!("{e:#}")),
                }
            }
            PathPurpose::ExportRig | PathPurpose::ExportPosed => {
                let Some(session) = &self.session else {
                    return;
                };
                let mesh = if purpose == PathPurpose::ExportRig {
                    session.rigged_mesh()
                } else {
                    session.posed_mesh()
                };
                let written = mesh.and_then(|m| {
                    Ok(movemap_io::write_mesh(
                        &path,
                        &m,
                        &movemap_io::WriteOptions::default(),
                    )?)
                });
                match written {
                    Ok(()) => self.notice = Some(format!("wrote {}", path.display())),
                    Err(e) => self.errors.push(format!("{e:#}")),
                }
            }
            PathPurpose::ExportPng => match self.synthesis.save_png(&path) {
                Ok(()) => self.notice = Some(format!("wrote {}", path.display())),
                Err(e) => self.errors.push(format!("{e:#}")),
            },
            PathPurpose::Recording => match self.write_live_take(&path) {
                Ok(()) => self.notice = Some(format!("wrote {} and its .csv", path.display())),
                Err(e) => self.errors.push(format!("{e:#}")),
            },
        }
    }

    fn menu_bar(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open project or mesh…").clicked() {
                    self.ask_path(PathPurpose::Open);
                }
                if let Ok(assets) = crate::session::bundled_assets() {
                    if ui.button("Open the demo project").clicked() {
                        self.open(&assets.join("demo.movemap.json"));
                    }
                }
                ui.menu_button("Recent", |ui| {
                    if self.recent.paths.is_empty() {
                        ui.label("(none)");
                    }
                    for path in self.recent.paths.clone() {
                        if ui.button(path.display().to_string()).clicked() {
                            self.open(&path);
                        }
                    }
                });
                ui.separator();
                let has = self.session.is_some();
                if ui.add_enabled(has, egui::Button::new("Save")).clicked() {
                    self.save();
                }
                if ui.add_enabled(has, egui::Button::new("Save as…")).clicked() {
                    self.ask_path(PathPurpose::SaveAs);
                }
                ui.separator();
                let rigged = self.session.as_ref().is_some_and(|s| s.rig.is_some());
                let label = if self.session.as_ref().is_some_and(Session::is_character) {
                    "Export rig (the whole character: GLB/VRM)…"
                } else {
                    "Export rig (GLB)…"
                };
                if ui.add_enabled(rigged, egui::Button::new(label)).clicked() {
                    self.ask_path(PathPurpose::ExportRig);
                }
                if ui
                    .add_enabled(has, egui::Button::new("Export posed mesh (OBJ/PLY/GLB)…"))
                    .clicked()
                {
                    self.ask_path(PathPurpose::ExportPosed);
                }
                if ui
                    .add_enabled(has, egui::Button::new("Export view (PNG)…"))
                    .clicked()
                {
                    self.ask_path(PathPurpose::ExportPng);
                }
                ui.separator();
                if ui.button("Live input (Live Link Face, VMC)…").clicked() {
                    self.live.open = true;
                }
            });
            ui.menu_button("Edit", |ui| {
                if ui
                    .add_enabled(self.history.can_undo(), egui::Button::new("Undo anchors"))
                    .clicked()
                {
                    self.undo();
                }
                if ui
                    .add_enabled(self.history.can_redo(), egui::Button::new("Redo anchors"))
                    .clicked()
                {
                    self.redo();
                }
            });
            ui.separator();
            for (view, label) in [
                (View::Maps, "Maps"),
                (View::Align, "Align"),
                (View::Synthesis, "Synthesis"),
            ] {
                ui.selectable_value(&mut self.view, view, label);
            }
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let name = self
                .project_path
                .as_deref()
                .and_then(Path::file_name)
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_else(|| "untitled".into());
            ui.label(format!("{name}{}", if self.dirty { " •" } else { "" }));
            if let Some(s) = &self.session {
                if let Some(t) = &s.target {
                    ui.separator();
                    ui.label(format!(
                        "target {} vertices, {}",
                        t.mesh.vertex_count(),
                        t.mesh.unit()
                    ));
                }
                ui.separator();
                ui.label(format!("{} channels", s.channel_names.len()));
            }
            if let Some((stats, _)) = self.live.stats() {
                ui.separator();
                ui.label(format!(
                    "live {}: {} frames, {} dropped{}",
                    self.live.source.label(),
                    stats.frames,
                    stats.dropped,
                    if self.live.recording() {
                        ", recording"
                    } else {
                        ""
                    }
                ));
            }
            let mut cancel = false;
            for job in [
                self.loading.as_ref().map(|j| (&j.label, &j.progress)),
                self.rigging.as_ref().map(|(j, _)| (&j.label, &j.progress)),
            ]
            .into_iter()
            .flatten()
            {
                ui.separator();
                ui.add(
                    egui::ProgressBar::new(job.1.fraction())
                        .desired_width(160.0)
                        .text(format!("{}: {}", job.0, job.1.message())),
                );
                cancel |= ui.button("Cancel").clicked();
            }
            if cancel {
                if let Some(j) = &self.loading {
                    j.progress.cancel();
                }
                if let Some((j, _)) = &self.rigging {
                    j.progress.cancel();
                }
            }
            if let Some(notice) = &self.notice {
                ui.separator();
                ui.label(notice);
            }
        });
    }

    fn messages(&mut self, ui: &mut egui::Ui) {
        if let Some(path) = self.recovery.clone() {
            ui.horizontal(|ui| {
                ui.label(
                    RichText::new(format!(
                        "Unsaved changes were left in {} (after a crash?).",
                        path.display()
                    ))
                    .color(Color32::YELLOW),
                );
                if ui.button("Recover").clicked() {
                    self.recover();
                }
                if ui.button("Discard").clicked() {
                    self.discard_recovery();
                }
            });
        }
        let mut dismiss = None;
        for (k, e) in self.errors.iter().enumerate() {
            ui.horizontal(|ui| {
                ui.label(
                    RichText::new(format!("Error: {e}")).color(Color32::from_rgb(255, 110, 100)),
                );
                if ui.small_button("Dismiss").clicked() {
                    dismiss = Some(k);
                }
            });
        }
        if let Some(k) = dismiss {
            self.errors.remove(k);
        }
    }

    fn prompt_window(&mut self, ctx: &egui::Context) {
        let Some(prompt) = &mut self.prompt else {
            return;
        };
        let title = match prompt.purpose {
            PathPurpose::Open => {
                "Open a project (.movemap.json) or a mesh (.obj, .ply, .gltf, .glb)"
            }
            PathPurpose::SaveAs => "Save the project as",
            PathPurpose::Track => {
                "Load an OpenFace or Py-Feat CSV, or an ARKit take (Live Link Face, MediaPipe)"
            }
            PathPurpose::ExportRig if self.session.as_ref().is_some_and(Session::is_character) => {
                "Export the whole character with its morph targets (.glb, .vrm)"
            }
            PathPurpose::ExportRig => "Export the rig (GLB, one morph target per channel)",
            PathPurpose::ExportPosed => "Export the posed mesh (.obj, .ply, .glb)",
            PathPurpose::ExportPng => "Export the view (PNG)",
            PathPurpose::Recording => "Write the take (GLB; its weights as CSV beside it)",
        };
        let mut answer = None;
        let mut close = false;
        egui::Modal::new(egui::Id::unique("path prompt")).show(ctx, |ui| {
            ui.label(title);
            let edit = ui.add(
                egui::TextEdit::singleline(&mut prompt.text)
                    .desired_width(520.0)
                    .hint_text("path"),
            );
            edit.request_focus();
            let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            if prompt.purpose == PathPurpose::Open {
                use movemap_core::LengthUnit;
                let shown = prompt.unit.map_or("as the file says", LengthUnit::symbol);
                egui::ComboBox::from_label("unit of a mesh whose file records none")
                    .selected_text(shown)
                    .show_ui(ui, |ui| {
                        ui.selectable_value(&mut prompt.unit, None, "as the file says");
                        for unit in [
                            LengthUnit::Millimetre,
                            LengthUnit::Centimetre,
                            LengthUnit::Decimetre,
                            LengthUnit::Metre,
                        ] {
                            ui.selectable_value(&mut prompt.unit, Some(unit), unit.symbol());
                        }
                    });
            }
            if prompt.purpose == PathPurpose::Open && !self.recent.paths.is_empty() {
                ui.label("Recent:");
                for path in &self.recent.paths {
                    if ui.link(path.display().to_string()).clicked() {
                        prompt.text = path.display().to_string();
                    }
                }
            }
            ui.horizontal(|ui| {
                if ui.button("OK").clicked() || enter {
                    answer = Some((
                        prompt.purpose,
                        PathBuf::from(prompt.text.trim()),
                        prompt.unit,
                    ));
                }
                if ui.button("Cancel").clicked() || ui.input(|i| i.key_pressed(egui::Key::Escape)) {
                    close = true;
                }
            });
        });
        if close || answer.is_some() {
            self.prompt = None;
        }
        if let Some((purpose, path, unit)) = answer {
            self.answer_prompt(purpose, path, unit);
        }
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        if self.prompt.is_some() {
            return;
        }
        let (save, undo, redo) = ctx.input_mut(|i| {
            let save = i.consume_key(egui::Modifiers::COMMAND, egui::Key::S);
            let redo = i.consume_key(
                egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
                egui::Key::Z,
            ) || i.consume_key(egui::Modifiers::COMMAND, egui::Key::Y);
            let undo = i.consume_key(egui::Modifiers::COMMAND, egui::Key::Z);
            (save, undo, redo)
        });
        if save {
            self.save();
        }
        if undo {
            self.undo();
        }
        if redo {
            self.redo();
        }
    }
}

impl eframe::App for MovemapApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        if self.frame_log && self.drew_last_frame {
            if let Some(cpu) = frame.info().cpu_usage {
                // eframe's CPU time of the previous frame: ui() and rendering.
                // With the painted frame's number: frames painted between
                // two that redrew the viewport redrew only the rest.
                eprintln!(
                    "movemap-gui frame: {:.2} ms (viewport draw {:.2} ms, frame {})",
                    cpu * 1e3,
                    self.synthesis.last_draw_ms,
                    ctx.cumulative_frame_nr().saturating_sub(1)
                );
            }
        }
        self.synthesis.drew = false;
        self.poll_jobs();
        if self.dirty && self.last_autosave.elapsed() >= self.autosave_every {
            self.autosave();
        }
        self.shortcuts(&ctx);
        egui::Panel::top("menu").show(ui, |ui| {
            self.menu_bar(ui);
            self.messages(ui);
        });
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        let edit = EditState {
            can_undo: self.history.can_undo(),
            can_redo: self.history.can_redo(),
            keys_free: self.prompt.is_none(),
        };
        // The newest live frame poses the face before the views draw it.
        if let Some(session) = &mut self.session {
            if self.live.update(session) {
                self.synthesis.mesh_changed();
            }
        }
        let mut actions = Vec::new();
        egui::CentralPanel::default_margins().show(ui, |ui| match &mut self.session {
            None => {
                ui.vertical_centered(|ui| {
                    ui.add_space(80.0);
                    ui.heading("movemap");
                    ui.label("FACS expressions for any face model, from geometry movement maps.");
                    ui.add_space(12.0);
                    if self.loading.is_some() {
                        ui.spinner();
                    } else {
                        ui.label(
                            "File > Open a project or a mesh, or File > Open the demo project.",
                        );
                    }
                });
            }
            Some(session) => match self.view {
                View::Maps => self.maps.show(ui, session),
                View::Align => actions = self.align.show(ui, session, edit),
                View::Synthesis => actions = self.synthesis.show(ui, session),
            },
        });
        self.apply(actions);
        for action in self.live.window(&ctx, &mut self.errors) {
            match action {
                crate::live::LiveAction::AskRecordingPath => self.ask_path(PathPurpose::Recording),
            }
        }
        self.prompt_window(&ctx);
        self.drew_last_frame = self.synthesis.drew;
        if self.busy() {
            ctx.request_repaint_after(Duration::from_millis(100));
        }
        if self.synthesis.playing() || self.live.listening() {
            ctx.request_repaint();
        }
    }

    fn on_exit(&mut self, _gl: Option<&eframe::glow::Context>) {
        // A clean exit keeps unsaved changes for the next start.
        if self.dirty {
            self.autosave();
        }
    }
}
