//! The align view (paper §3): the reference's and the target's frontal
//! images with their anchors, the live 50:50 blend of the warped reference
//! over the target, and the tools to place anchors: drag, arrow keys, undo,
//! the placement-rule assistant and templates for known topologies.

use std::collections::BTreeMap;

use egui::{Color32, Sense, Stroke, Vec2};
use movemap_core::align::anchors::ANCHOR_GROUPS;
use movemap_core::align::guides::Guides;
use movemap_core::align::placement::{closed_curve, inside_polygon};
use movemap_core::glam::DVec2;
use movemap_core::render::RgbImage;

use super::{choice, fit, show_image, Action, ImageSlot, PixelRect};
use crate::history::AnchorState;
use crate::project::{KernelName, Lookup, Vectors};
use crate::session::Session;

/// Which image an anchor is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The reference's frontal image (maps frame).
    Reference,
    /// The target's frontal image.
    Target,
}

impl Side {
    fn word(self) -> &'static str {
        match self {
            Side::Reference => "reference",
            Side::Target => "target",
        }
    }
}

/// The placement-rule assistant (paper §3.2, Fig. 6) in progress.
#[derive(Clone, Debug)]
pub struct Assistant {
    /// The image clicked on.
    pub side: Side,
    /// The anchor group placed (16 anchors: eyes, brows, lips, face).
    pub group: &'static str,
    /// Extreme points clicked so far (pixels).
    pub clicks: Vec<DVec2>,
    /// The guides once the 4 extremes are in.
    pub guides: Option<Guides>,
}

/// The groups the assistant places (4 extremes + 12 crossings).
pub const ASSISTANT_GROUPS: [&str; 6] = ["eye_l", "eye_r", "brow_l", "brow_r", "lips", "face"];

/// The bundled landmark templates: (file under assets/, face groups, neck groups).
const TEMPLATES: [(&str, Option<&str>, Option<&str>); 3] = [
    (
        "makehuman/landmarks68.template.json",
        Some("face"),
        Some("head_neck"),
    ),
    ("mediapipe/landmarks68.template.json", None, None),
    (
        "ict/landmarks68.template.json",
        Some("face"),
        Some("head_neck"),
    ),
];

/// State of the align view.
pub struct AlignView {
    /// The anchor selected (arrow keys move it).
    pub selected: Option<(Side, String)>,
    /// Which groups are shown, in [`ANCHOR_GROUPS`] order.
    pub show_group: [bool; 8],
    /// The assistant, when running.
    pub assistant: Option<Assistant>,
    /// Group the assistant will place next.
    pub assistant_group: usize,
    /// Side the assistant will place on next.
    pub assistant_side: Side,
    slots: [ImageSlot; 3],
    fresh: [bool; 3],
}

impl Default for AlignView {
    fn default() -> Self {
        AlignView {
            selected: None,
            show_group: [true; 8],
            assistant: None,
            assistant_group: 0,
            assistant_side: Side::Target,
            slots: Default::default(),
            fresh: [false; 3],
        }
    }
}

/// What the align view needs to know of the application's edit state.
#[derive(Clone, Copy, Debug, Default)]
pub struct EditState {
    /// An anchor edit can be undone.
    pub can_undo: bool,
    /// An undone edit can be redone.
    pub can_redo: bool,
    /// The keyboard is the view's (no prompt open): arrow keys nudge.
    pub keys_free: bool,
}

impl AlignView {
    /// The blend check changed: upload it again.
    pub fn images_changed(&mut self) {
        self.slots[2].invalidate();
    }

    /// Draws the align view of `session`, applies the anchor edits made in
    /// it to `session` (refitting it), and returns what the application
    /// must do.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        session: &mut Session,
        edit: EditState,
    ) -> Vec<Action> {
        let mut actions = Vec::new();
        show(self, ui, session, edit, &mut actions);
        actions
    }
}

/// Colour of an anchor group.
pub fn group_colour(group: &str) -> Color32 {
    match group {
        "eye_l" | "eye_r" => Color32::from_rgb(80, 200, 255),
        "brow_l" | "brow_r" => Color32::from_rgb(255, 200, 60),
        "nose" => Color32::from_rgb(255, 120, 220),
        "lips" => Color32::from_rgb(255, 80, 80),
        "face" => Color32::from_rgb(100, 240, 120),
        "neck" => Color32::from_rgb(190, 150, 255),
        _ => Color32::WHITE,
    }
}

fn group_of(name: &str) -> &str {
    name.split('.').next().unwrap_or(name)
}

/// What happened to the anchors while drawing.
enum Event {
    Select(Side, String),
    DragStart(Side, String),
    DragTo(Side, String, DVec2),
    DragEnd,
    AssistantClick(DVec2),
}

/// The 16 anchors of `group` from the 4 extremes clicked on `image`: the
/// crossings of the 12 rays with the silhouette (face) or with the closed
/// curve through the extremes (eyes, brows, lips); a ray that finds no
/// crossing keeps a point at the mean extreme distance.
pub fn assistant_anchors(
    group: &str,
    guides: &Guides,
    image: &RgbImage,
) -> BTreeMap<String, DVec2> {
    let [w, h] = image.size_px;
    let reach = guides
        .extremes
        .iter()
        .map(|p| (*p - guides.crossing).length())
        .fold(0.0, f64::max)
        * 1.6;
    let crossings = if group == "face" {
        let inside = |p: DVec2| {
            p.x >= 0.0
                && p.y >= 0.0
                && (p.x as u32) < w
                && (p.y as u32) < h
                && image.pixels[p.y as usize * w as usize + p.x as usize] != [0, 0, 0]
        };
        guides.contour_crossings(inside, 0.5, reach, 0.05)
    } else {
        let curve = closed_curve(&guides.extremes, 24);
        guides.contour_crossings(|p| inside_polygon(&curve, p), 0.25, reach, 0.01)
    };
    let mean = guides
        .extremes
        .iter()
        .map(|p| (*p - guides.crossing).length())
        .sum::<f64>()
        / 4.0;
    let mut out = BTreeMap::new();
    for (k, p) in guides.extremes.iter().enumerate() {
        out.insert(format!("{group}.{k:02}"), *p);
    }
    for (k, c) in crossings.iter().enumerate() {
        let p = c.unwrap_or(guides.crossing + guides.rays[k] * mean);
        out.insert(format!("{group}.{:02}", k + 4), p);
    }
    out
}

fn draw_anchors(
    ui: &mut egui::Ui,
    side: Side,
    at: &PixelRect,
    anchors: &BTreeMap<String, DVec2>,
    view: &AlignView,
    events: &mut Vec<Event>,
) {
    let painter = ui.painter_at(at.rect);
    for (name, p) in anchors {
        let group = group_of(name);
        let Some(g) = ANCHOR_GROUPS.iter().position(|(n, _)| *n == group) else {
            continue;
        };
        if !view.show_group[g] {
            continue;
        }
        let q = at.screen_from_pixel(*p);
        let id = ui.scope_id().with(("anchor", side.word(), name.as_str()));
        let response = ui
            .interact(
                egui::Rect::from_center_size(q, Vec2::splat(10.0)),
                id,
                Sense::click_and_drag(),
            )
            .on_hover_text(format!("{name} ({:.1}, {:.1}) px", p.x, p.y));
        let label = format!("{} anchor {name}", side.word());
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Unknown, true, &label));
        let selected = view.selected.as_ref() == Some(&(side, name.clone()));
        let colour = group_colour(group);
        painter.circle(
            q,
            if selected || response.hovered() {
                4.5
            } else {
                3.0
            },
            colour,
            Stroke::new(if selected { 2.0 } else { 1.0 }, Color32::BLACK),
        );
        if response.drag_started() {
            events.push(Event::DragStart(side, name.clone()));
        }
        if response.dragged() {
            if let Some(pointer) = response.interact_pointer_pos() {
                events.push(Event::DragTo(
                    side,
                    name.clone(),
                    at.pixel_from_screen(pointer),
                ));
            }
        }
        if response.drag_stopped() {
            events.push(Event::DragEnd);
        }
        if response.clicked() {
            events.push(Event::Select(side, name.clone()));
        }
    }
}

fn draw_assistant(ui: &egui::Ui, at: &PixelRect, assistant: &Assistant) {
    let painter = ui.painter_at(at.rect);
    let stroke = Stroke::new(1.0, Color32::from_rgb(255, 255, 120));
    for (k, p) in assistant.clicks.iter().enumerate() {
        let q = at.screen_from_pixel(*p);
        painter.circle_filled(q, 4.0, Color32::from_rgb(255, 70, 70));
        painter.text(
            q + Vec2::new(6.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!("P{}", k + 1),
            egui::FontId::proportional(12.0),
            Color32::YELLOW,
        );
    }
    if assistant.clicks.len() == 4 {
        let [a, b, c, d] = [0, 1, 2, 3].map(|k| at.screen_from_pixel(assistant.clicks[k]));
        painter.line_segment([a, c], stroke);
        painter.line_segment([b, d], stroke);
    }
    if let Some(g) = &assistant.guides {
        let o = at.screen_from_pixel(g.crossing);
        let reach = at.rect.width();
        for dir in g.lines() {
            let v = Vec2::new(dir.x as f32, dir.y as f32) * reach;
            painter.line_segment(
                [o - v, o + v],
                Stroke::new(1.0, Color32::from_rgba_unmultiplied(255, 255, 120, 140)),
            );
        }
    }
}

fn show(
    view: &mut AlignView,
    ui: &mut egui::Ui,
    session: &mut Session,
    edit: EditState,
    actions: &mut Vec<Action>,
) {
    let mut events = Vec::new();
    let mut template_clicked = false;
    let mut detect_clicked = false;
    let mut start_assistant = false;
    let (mut undo, mut redo) = (false, false);
    let mut settings_edit = session.project.settings.clone();
    {
        let session = &*session;
        egui::Panel::left("anchors panel").default_size(230.0).show(ui, |ui| {
            ui.heading("Anchors");
            let a = &session.alignment;
            ui.label(format!(
                "reference {} · target {} · shared {}",
                a.reference_px.len(),
                a.target_px.len(),
                a.reference_px.keys().filter(|k| a.target_px.contains_key(*k)).count()
            ));
            match (&a.warp, &a.warp_error) {
                (Some(_), _) => ui.label("warp: fitted on the shared anchors"),
                (None, Some(e)) => ui.colored_label(Color32::from_rgb(255, 150, 90), format!("no warp: {e}")),
                (None, None) => ui.label("no target"),
            };
            ui.horizontal(|ui| {
                undo = ui.add_enabled(edit.can_undo, egui::Button::new("Undo")).clicked();
                redo = ui.add_enabled(edit.can_redo, egui::Button::new("Redo")).clicked();
            });
            ui.separator();
            for (g, (group, n)) in ANCHOR_GROUPS.iter().enumerate() {
                ui.horizontal(|ui| {
                    let (rect, _) = ui.allocate_exact_size(Vec2::splat(10.0), Sense::hover());
                    ui.painter().circle_filled(rect.center(), 4.0, group_colour(group));
                    ui.checkbox(&mut view.show_group[g], format!("{group} ({n})"));
                });
            }
            ui.separator();
            match &view.selected {
                Some((side, name)) => ui.label(format!("selected: {} {name} — arrow keys nudge (Shift: 10 px)", side.word())),
                None => ui.label("click an anchor to select it; drag to move it"),
            };
            ui.separator();
            ui.label(egui::RichText::new("Placement rule").strong());
            egui::ComboBox::from_label("group")
                .selected_text(ASSISTANT_GROUPS[view.assistant_group])
                .show_ui(ui, |ui| {
                    for (k, g) in ASSISTANT_GROUPS.iter().enumerate() {
                        ui.selectable_value(&mut view.assistant_group, k, *g);
                    }
                });
            ui.horizontal(|ui| {
                ui.radio_value(&mut view.assistant_side, Side::Reference, "reference");
                ui.radio_value(&mut view.assistant_side, Side::Target, "target");
            });
            match &view.assistant {
                None => start_assistant = ui.button("Place by the rule…").clicked(),
                Some(a) => {
                    ui.label(format!(
                        "click P{} of {} on the {} image (in order around the feature: left end, bottom, right end, top)",
                        a.clicks.len() + 1,
                        a.group,
                        a.side.word()
                    ));
                    if ui.button("Stop").clicked() {
                        view.assistant = None;
                    }
                }
            }
            ui.separator();
            ui.label(egui::RichText::new("Warp and rig").strong());
            let settings = &mut settings_edit;
            choice(
                ui,
                "lookup",
                &mut settings.lookup,
                &[
                    (Lookup::Map, "map (paper)"),
                    (Lookup::Surface, "surface (3D)"),
                    (Lookup::Registered, "registered (3D, fitted)"),
                ],
            );
            choice(
                ui,
                "kernel",
                &mut settings.kernel,
                &[(KernelName::ThinPlate, "thin-plate"), (KernelName::Linear, "linear")],
            );
            choice(
                ui,
                "vectors",
                &mut settings.vectors,
                &[(Vectors::Similarity, "face scale"), (Vectors::Units, "units (physical length)")],
            )
            .on_hover_text(
                    "face scale: movements grow with the target face's size (the paper), \
                     drawn toward life size where both units are known; \
                     units: they keep their length in millimetres (life-size models)",
                );
            ui.add(
                egui::DragValue::new(&mut settings.smoothing)
                    .range(0.0..=1000.0)
                    .speed(0.1)
                    .prefix("smoothing λ "),
            );
            ui.separator();
            template_clicked = ui
                .add_enabled(session.target.is_some(), egui::Button::new("Fill target anchors from a template"))
                .on_hover_text("for the bundled topologies: MakeHuman head, MediaPipe face, ICT")
                .clicked();
            detect_clicked = ui
                .add_enabled(session.target.is_some(), egui::Button::new("Detect anchors on both faces"))
                .on_hover_text("find each face on its frontal render (MediaPipe's face detector and face mesh) and place the anchors by the rule; drag them after")
                .clicked();
        });
        egui::CentralPanel::default_margins().show(ui, |ui| {
            let images: [(Side, Option<&RgbImage>, &str); 3] = [
                (Side::Reference, Some(&session.reference.image), "reference"),
                (
                    Side::Target,
                    session.target.as_ref().map(|t| &t.image),
                    "target",
                ),
                (
                    Side::Target,
                    a_blend(session),
                    "50:50 blend: warped reference over target",
                ),
            ];
            let width = (ui.available_width() - 16.0) / 3.0;
            let height = ui.available_height() - 24.0;
            ui.horizontal_top(|ui| {
                for (k, (side, image, title)) in images.into_iter().enumerate() {
                    ui.vertical(|ui| {
                        ui.label(title);
                        let Some(image) = image else {
                            ui.label(if k == 1 {
                                "(no target: File > Open a mesh)"
                            } else {
                                "(no warp yet)"
                            });
                            return;
                        };
                        if !view.fresh[k] {
                            view.slots[k].invalidate();
                            view.fresh[k] = true;
                        }
                        let texture = view.slots[k].texture(ui.ctx(), title, image);
                        let size = fit(Vec2::new(width, height), image.size_px);
                        let (response, at) =
                            show_image(ui, &texture, image.size_px, size, Sense::click());
                        if k == 2 {
                            return;
                        }
                        if let Some(a) = &view.assistant {
                            if a.side == side {
                                draw_assistant(ui, &at, a);
                                if response.clicked() {
                                    if let Some(q) = response.interact_pointer_pos() {
                                        events.push(Event::AssistantClick(at.pixel_from_screen(q)));
                                    }
                                }
                            }
                        }
                        let anchors = match side {
                            Side::Reference => &session.alignment.reference_px,
                            Side::Target => &session.alignment.target_px,
                        };
                        draw_anchors(ui, side, &at, anchors, view, &mut events);
                    });
                }
            });
        });
    }
    if session.project.settings != settings_edit {
        session.project.settings = settings_edit;
        session.refit();
        changed(view, actions, true);
    }
    if undo {
        actions.push(Action::Undo);
    }
    if redo {
        actions.push(Action::Redo);
    }
    if start_assistant {
        view.assistant = Some(Assistant {
            side: view.assistant_side,
            group: ASSISTANT_GROUPS[view.assistant_group],
            clicks: Vec::new(),
            guides: None,
        });
    }
    if template_clicked {
        fill_from_template(view, session, actions);
    }
    if detect_clicked {
        fill_by_detection(view, session, actions);
    }
    if edit.keys_free {
        nudge(view, session, ui.ctx(), actions);
    }
    for event in events {
        apply(view, session, event, actions);
    }
}

fn a_blend(session: &Session) -> Option<&RgbImage> {
    session.alignment.blend.as_ref()
}

fn anchors_of(session: &mut Session, side: Side) -> &mut BTreeMap<String, DVec2> {
    let a = &mut session.alignment;
    match side {
        Side::Reference => &mut a.reference_px,
        Side::Target => &mut a.target_px,
    }
}

/// The anchors of `session` as they are (for undo).
pub fn anchor_state(session: &Session) -> AnchorState {
    AnchorState {
        reference_px: session.alignment.reference_px.clone(),
        target_px: session.alignment.target_px.clone(),
    }
}

/// After an edit the session is refitted: the blend changed, and the
/// application is told (`finished`: re-rig).
fn changed(view: &mut AlignView, actions: &mut Vec<Action>, finished: bool) {
    view.images_changed();
    actions.push(Action::AnchorsChanged { finished });
}

fn apply(view: &mut AlignView, session: &mut Session, event: Event, actions: &mut Vec<Action>) {
    match event {
        Event::Select(side, name) => view.selected = Some((side, name)),
        Event::DragStart(side, name) => {
            actions.push(Action::RecordAnchors(anchor_state(session)));
            view.selected = Some((side, name));
        }
        Event::DragTo(side, name, p) => {
            anchors_of(session, side).insert(name, p);
            session.refit();
            changed(view, actions, false);
        }
        Event::DragEnd => changed(view, actions, true),
        Event::AssistantClick(p) => {
            let Some(assistant) = &mut view.assistant else {
                return;
            };
            assistant.clicks.push(p);
            if assistant.clicks.len() < 4 {
                return;
            }
            let (side, group) = (assistant.side, assistant.group);
            let extremes = [0, 1, 2, 3].map(|k| assistant.clicks[k]);
            let Some(guides) = Guides::new(extremes) else {
                actions.push(Action::Error(format!(
                    "{group}: the lines P1–P3 and P2–P4 do not cross between their ends; click the extremes again in order around the feature"
                )));
                view.assistant = None;
                return;
            };
            let image = match side {
                Side::Reference => &session.reference.image,
                Side::Target => match &session.target {
                    Some(t) => &t.image,
                    None => return,
                },
            };
            let placed = assistant_anchors(group, &guides, image);
            if let Some(a) = &mut view.assistant {
                a.guides = Some(guides);
            }
            actions.push(Action::RecordAnchors(anchor_state(session)));
            anchors_of(session, side).extend(placed);
            session.refit();
            changed(view, actions, true);
            actions.push(Action::Notice(format!(
                "{group}: 16 anchors placed by the rule on the {}",
                side.word()
            )));
        }
    }
}

fn nudge(
    view: &mut AlignView,
    session: &mut Session,
    ctx: &egui::Context,
    actions: &mut Vec<Action>,
) {
    if ctx.memory(|m| m.focused().is_some()) {
        return;
    }
    let Some((side, name)) = view.selected.clone() else {
        return;
    };
    let step = if ctx.input(|i| i.modifiers.shift) {
        10.0
    } else {
        1.0
    };
    let delta = ctx.input(|i| {
        let mut d = DVec2::ZERO;
        for (key, v) in [
            (egui::Key::ArrowLeft, DVec2::new(-1.0, 0.0)),
            (egui::Key::ArrowRight, DVec2::new(1.0, 0.0)),
            (egui::Key::ArrowUp, DVec2::new(0.0, -1.0)),
            (egui::Key::ArrowDown, DVec2::new(0.0, 1.0)),
        ] {
            if i.key_pressed(key) {
                d += v;
            }
        }
        d * step
    });
    if delta == DVec2::ZERO {
        return;
    }
    let before = anchor_state(session);
    let Some(p) = anchors_of(session, side).get_mut(&name) else {
        return;
    };
    *p += delta;
    actions.push(Action::RecordAnchors(before));
    session.refit();
    changed(view, actions, true);
}

/// The anchors of `mesh` found on its frontal render, in `frame`'s pixels,
/// and the detector's score.
fn found_anchors(
    mesh: &movemap_core::Mesh,
    frame: &movemap_core::MapFrame,
    what: &str,
) -> Result<(BTreeMap<String, DVec2>, f32), String> {
    let finder = movemap_detect::FaceFinder::shared().map_err(|e| e.to_string())?;
    let face =
        movemap_detect::find_on_mesh(finder, mesh, 512).map_err(|e| format!("{what}: {e}"))?;
    let points = movemap_detect::anchors::place_on_mesh(mesh, &face)
        .map_err(|e| format!("{what}: the face found does not make anchors: {e}"))?;
    let set = model_set(mesh, points);
    let px = set.in_pixels(frame).map_err(|e| format!("{what}: {e}"))?;
    Ok((px, face.landmarks.detection.score))
}

fn model_set(
    mesh: &movemap_core::Mesh,
    points: BTreeMap<String, DVec2>,
) -> movemap_core::align::anchors::AnchorSet {
    movemap_core::align::anchors::AnchorSet {
        space: movemap_core::align::anchors::AnchorSpace::Model,
        unit: mesh.unit(),
        points,
    }
}

/// The target's face found in any orientation: its head frame (`None`:
/// facing +z), its anchors in that frame (model space) and the detector's
/// score and the turn, for the notice.
type FoundTarget = (
    Option<movemap_io::anchors_json::HeadFromModel>,
    movemap_core::align::anchors::AnchorSet,
    f32,
    [f64; 3],
);

/// The face of `mesh` (positions as its file has them) in any orientation.
fn found_oriented(mesh: &movemap_core::Mesh, what: &str) -> Result<FoundTarget, String> {
    use movemap_detect::anchors::OrientedPlacementError;
    let finder = movemap_detect::FaceFinder::shared().map_err(|e| e.to_string())?;
    let (found, points) = movemap_detect::anchors::place_on_mesh_oriented(finder, mesh, 512)
        .map_err(|e| match e {
            OrientedPlacementError::Find(e) => format!("{what}: {e}"),
            OrientedPlacementError::Place(e) => {
                format!("{what}: the face found does not make anchors: {e}")
            }
        })?;
    let head = found.frame;
    let record = (head != movemap_detect::HeadFrame::IDENTITY)
        .then(|| movemap_io::anchors_json::HeadFromModel::new(head.rotation, head.centre));
    Ok((
        record,
        model_set(mesh, points),
        found.face.landmarks.detection.score,
        head.yaw_pitch_roll_deg(),
    ))
}

/// Replaces both faces' anchors by those found on their frontal renders
/// (the same detector and rule on both, so like is paired with like; one
/// undo step).
pub fn fill_by_detection(view: &mut AlignView, session: &mut Session, actions: &mut Vec<Action>) {
    let Some(target) = session.target.clone() else {
        return;
    };
    let reference = match movemap_io::read_mesh(&session.reference.path) {
        Ok(mesh) => mesh,
        Err(e) => {
            actions.push(Action::Error(e.to_string()));
            return;
        }
    };
    // The target as its file has it: its face is looked for in any
    // orientation, and a turned head stands in its own frame.
    let model_mesh = match &target.turn {
        Some(turn) => {
            let mut mesh = target.mesh.clone();
            mesh.positions_mut().copy_from_slice(&turn.model_positions);
            std::borrow::Cow::Owned(mesh)
        }
        None => std::borrow::Cow::Borrowed(&target.mesh),
    };
    let found =
        found_anchors(&reference, &session.reference.maps.frame, "the reference").and_then(|r| {
            found_oriented(&model_mesh, &target.path.display().to_string()).map(|t| (r, t))
        });
    let ((reference_px, reference_score), (head, target_set, target_score, turn)) = match found {
        Ok(found) => found,
        Err(e) => {
            actions.push(Action::Error(format!(
                "{e}: place the anchors by hand (the assistant) or from a template"
            )));
            return;
        }
    };
    let count = target_set.points.len();
    let scores =
        format!("detector {reference_score:.2} on the reference, {target_score:.2} on the target");
    let current = target.turn.as_ref().map(|t| t.head_from_model);
    if head != current || target.is_character_asset() {
        // A new head frame: the target is loaded again standing in it,
        // with both sets of anchors found. A character is loaded again
        // too: its parts are told apart under the anchors, and its frame
        // fitted to its head.
        let mut project = session.current_project();
        project.reference_anchors = Some(movemap_core::align::anchors::AnchorSet {
            points: movemap_core::align::anchors::AnchorSet {
                space: movemap_core::align::anchors::AnchorSpace::Image {
                    size_px: session.reference.maps.frame.size_px,
                },
                unit: session.reference.maps.frame.unit,
                points: reference_px,
            }
            .in_model(&session.reference.maps.frame),
            space: movemap_core::align::anchors::AnchorSpace::Model,
            unit: session.reference.maps.frame.unit,
        });
        project.target_anchors = Some(target_set);
        project.target_head_from_model = head;
        // (+ 0.0: no "-0°".)
        let [yaw, pitch, roll] = turn.map(|a| a.round() + 0.0);
        let parts = if target.is_character_asset() {
            "; the character's parts (skin, eyes, teeth, tongue, lashes) are told apart and move with the skin"
        } else {
            ""
        };
        actions.push(Action::Notice(match head {
            Some(_) => format!(
                "{count} anchors found on both faces ({scores}); the target's head is turned yaw {yaw:.0}°, pitch {pitch:.0}°, roll {roll:.0}°: it now stands facing the camera, and exports are turned back into its file's frame{parts} (the undo history starts again)"
            ),
            None => format!(
                "{count} anchors found on both faces ({scores}); the target faces the camera as its file has it{parts}"
            ),
        }));
        actions.push(Action::Reload(Box::new(project)));
        return;
    }
    let target_px = match target_set.in_pixels(&target.frame) {
        Ok(px) => px,
        Err(e) => {
            actions.push(Action::Error(format!("{}: {e}", target.path.display())));
            return;
        }
    };
    actions.push(Action::RecordAnchors(anchor_state(session)));
    session.alignment.reference_px = reference_px;
    session.alignment.target_px = target_px;
    session.refit();
    changed(view, actions, true);
    actions.push(Action::Notice(format!(
        "{count} anchors found on both faces ({scores})"
    )));
}

/// Fills all target anchors of `session` from the bundled template whose
/// topology matches.
pub fn fill_from_template(view: &mut AlignView, session: &mut Session, actions: &mut Vec<Action>) {
    let Some(target) = &session.target else {
        return;
    };
    let assets = match crate::session::bundled_assets() {
        Ok(a) => a,
        Err(e) => {
            actions.push(Action::Error(e.to_string()));
            return;
        }
    };
    let mut tried = Vec::new();
    for (file, face, neck) in TEMPLATES {
        let path = assets.join(file);
        let Ok(bytes) = std::fs::read(&path) else {
            continue;
        };
        let groups = |g: Option<&str>| g.map(|g| vec![g.to_string()]);
        let (face, neck) = (groups(face), groups(neck));
        match movemap_io::template_json::place_anchors_from_template(
            &target.mesh,
            &target.path,
            &bytes,
            &path,
            face.as_deref(),
            neck.as_deref(),
        ) {
            Ok(set) => match set.in_pixels(&target.frame) {
                Ok(px) => {
                    actions.push(Action::RecordAnchors(anchor_state(session)));
                    session.alignment.target_px = px;
                    session.refit();
                    changed(view, actions, true);
                    actions.push(Action::Notice(format!("target anchors placed from {file}")));
                    return;
                }
                Err(e) => tried.push(format!("{file}: {e}")),
            },
            Err(e) => tried.push(e.to_string()),
        }
    }
    actions.push(Action::Error(format!(
        "no bundled template fits this target ({} vertices): {}",
        target.mesh.vertex_count(),
        tried.join("; ")
    )));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_assistant_puts_the_crossings_on_the_curve_through_the_extremes() {
        // A circle's four extremes: the curve through them is nearly the circle.
        let c = DVec2::new(100.0, 100.0);
        let r = 40.0;
        let extremes = [
            DVec2::new(-r, 0.0),
            DVec2::new(0.0, r),
            DVec2::new(r, 0.0),
            DVec2::new(0.0, -r),
        ]
        .map(|p| c + p);
        let guides = Guides::new(extremes).expect("guides");
        let image = RgbImage {
            size_px: [200, 200],
            pixels: vec![[0, 0, 0]; 200 * 200],
        };
        let eye = assistant_anchors("eye_l", &guides, &image);
        assert_eq!(eye.len(), 16);
        let curve = closed_curve(&extremes, 400);
        for (name, p) in &eye {
            let d = curve
                .iter()
                .map(|q| (*q - *p).length())
                .fold(f64::INFINITY, f64::min);
            assert!(d < 0.5, "{name} is {d:.2} px off the curve");
            // Catmull–Rom through a circle's 4 extremes bulges in by ≤ 12 %.
            assert!(
                (*p - c).length() > 0.87 * r && (*p - c).length() < 1.01 * r,
                "{name}"
            );
        }
        // The face group snaps to the silhouette: a filled disc of radius 30.
        let pixels = (0..200 * 200)
            .map(|k| {
                let p = DVec2::new((k % 200) as f64 + 0.5, (k / 200) as f64 + 0.5);
                if (p - c).length() < 30.0 {
                    [200, 200, 200]
                } else {
                    [0, 0, 0]
                }
            })
            .collect();
        let disc = RgbImage {
            size_px: [200, 200],
            pixels,
        };
        let inner = [
            DVec2::new(-20.0, 0.0),
            DVec2::new(0.0, 20.0),
            DVec2::new(20.0, 0.0),
            DVec2::new(0.0, -20.0),
        ]
        .map(|p| c + p);
        let face = assistant_anchors("face", &Guides::new(inner).expect("guides"), &disc);
        for k in 4..16 {
            let d = (face[&format!("face.{k:02}")] - c).length();
            assert!((d - 30.0).abs() < 1.5, "face.{k:02} at {d:.2}");
        }
    }
}
