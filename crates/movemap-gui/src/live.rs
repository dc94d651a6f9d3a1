//! Live input: ARKit weights from Live Link Face or the VMC protocol drive
//! the rig at display rate, and a take can be recorded and written as an
//! animation GLB (and a CSV of the weights as they came, which
//! `movemap animate --arkit` reads back).

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use movemap_core::arkit::ShapeMapping;
use movemap_io::gltf::MorphAnimation;
use movemap_io::live::{LiveFrame, LiveReceiver, LiveSource, LiveStats, MAX_RECORDED};

use crate::session::Session;

/// A take being recorded: the frames as they came.
#[derive(Default)]
struct Recording {
    frames: Vec<LiveFrame>,
    /// Frames beyond [`MAX_RECORDED`], not kept.
    dropped: u64,
}

/// State of the live input (its window, the receiver, the recording).
pub struct LivePanel {
    /// Whether the window is shown.
    pub open: bool,
    /// The source listened to.
    pub source: LiveSource,
    /// The UDP port.
    pub port: u16,
    /// Listen on every interface (another machine sends), not loopback alone.
    pub all_interfaces: bool,
    receiver: Option<LiveReceiver>,
    /// When the frame applied last arrived.
    applied: Option<Instant>,
    /// The mapping of a list of names onto a number of channels.
    mapping: Option<(Arc<[String]>, usize, ShapeMapping)>,
    recording: Option<Recording>,
    /// From the newest applied frame's arrival to its pose, ms.
    pub last_latency_ms: f64,
    /// Names of the newest frame that no rig channel takes.
    pub unused: Vec<String>,
    /// A take stopped and waiting for a path.
    finished: Option<Recording>,
}

impl Default for LivePanel {
    fn default() -> Self {
        LivePanel {
            open: false,
            source: LiveSource::LiveLinkFace,
            port: LiveSource::LiveLinkFace.default_port(),
            all_interfaces: false,
            receiver: None,
            applied: None,
            mapping: None,
            recording: None,
            last_latency_ms: 0.0,
            unused: Vec::new(),
            finished: None,
        }
    }
}

/// What the live window asks the application to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LiveAction {
    /// Ask where to write the take just stopped.
    AskRecordingPath,
}

impl LivePanel {
    /// Starts listening (replacing a receiver already running).
    pub fn start(&mut self) -> Result<SocketAddr> {
        self.stop();
        let ip = if self.all_interfaces {
            IpAddr::V4(Ipv4Addr::UNSPECIFIED)
        } else {
            IpAddr::V4(Ipv4Addr::LOCALHOST)
        };
        let receiver = LiveReceiver::start(self.source, SocketAddr::new(ip, self.port))
            .with_context(|| format!("cannot listen on UDP {ip}:{}", self.port))?;
        let address = receiver.local_addr();
        self.receiver = Some(receiver);
        self.applied = None;
        Ok(address)
    }

    /// Stops listening (a recording in progress is kept for writing).
    pub fn stop(&mut self) {
        if self.recording.is_some() {
            self.stop_recording();
        }
        self.receiver = None;
    }

    /// Whether a receiver runs.
    pub fn listening(&self) -> bool {
        self.receiver.is_some()
    }

    /// The address listened on.
    pub fn address(&self) -> Option<SocketAddr> {
        self.receiver.as_ref().map(LiveReceiver::local_addr)
    }

    /// What the receiver got, and why it dropped its last bad datagram.
    pub fn stats(&self) -> Option<(LiveStats, Option<String>)> {
        self.receiver.as_ref().map(LiveReceiver::stats)
    }

    /// Whether a take is being recorded.
    pub fn recording(&self) -> bool {
        self.recording.is_some()
    }

    /// Starts recording a take.
    pub fn start_recording(&mut self) {
        if let Some(r) = &self.receiver {
            // Frames before the button press are not the take's.
            let _ = r.take_recorded();
        }
        self.recording = Some(Recording::default());
    }

    /// Stops recording; the take waits for [`LivePanel::write_take`].
    pub fn stop_recording(&mut self) {
        self.collect();
        self.finished = self.recording.take();
    }

    /// Frames in the take being recorded or waiting to be written.
    pub fn take_frames(&self) -> usize {
        self.recording
            .as_ref()
            .or(self.finished.as_ref())
            .map_or(0, |r| r.frames.len())
    }

    fn collect(&mut self) {
        let Some(receiver) = &self.receiver else {
            return;
        };
        // Drained every frame: not recording, the frames are let go.
        let frames = receiver.take_recorded();
        let Some(recording) = &mut self.recording else {
            return;
        };
        for frame in frames {
            if recording.frames.len() < MAX_RECORDED {
                recording.frames.push(frame);
            } else {
                recording.dropped += 1;
            }
        }
    }

    /// Applies the newest frame to `session` (once per frame that came);
    /// returns whether the pose changed.
    pub fn update(&mut self, session: &mut Session) -> bool {
        self.collect();
        let Some(frame) = self.receiver.as_ref().and_then(LiveReceiver::latest) else {
            return false;
        };
        if self.applied == Some(frame.received) {
            return false;
        }
        self.applied = Some(frame.received);
        let weights = self.channel_weights(&frame, &session.channel_names);
        session.weights = weights;
        session.pose();
        self.last_latency_ms = frame.received.elapsed().as_secs_f64() * 1e3;
        true
    }

    /// The rig's channel weights of one frame (the mapping is made once per
    /// list of names).
    pub fn channel_weights(&mut self, frame: &LiveFrame, channels: &[String]) -> Vec<f32> {
        let stale = self.mapping.as_ref().is_none_or(|(names, count, _)| {
            !Arc::ptr_eq(names, &frame.names) || *count != channels.len()
        });
        if stale {
            let mapping = ShapeMapping::new(&frame.names, channels);
            self.unused = mapping
                .unknown
                .iter()
                .chain(&mapping.not_in_rig)
                .cloned()
                .collect();
            self.mapping = Some((frame.names.clone(), channels.len(), mapping));
        }
        let (_, _, mapping) = self.mapping.as_ref().expect("made above");
        let mut out = vec![0.0; channels.len()];
        mapping.channel_weights(&frame.weights, &mut out);
        out
    }

    /// Writes the take stopped last: `path` (GLB: the rig with the take as
    /// its animation, the head's turn where the source sent it) and beside
    /// it `path` with `.csv` (time and the weights as they came, by name).
    pub fn write_take(&mut self, path: &Path, session: &Session) -> Result<()> {
        let Some(take) = self.finished.take() else {
            bail!("no take recorded");
        };
        // Kept for another try if writing fails.
        let result = self.write_frames(&take, path, session);
        if result.is_err() {
            self.finished = Some(take);
        }
        result
    }

    fn write_frames(&mut self, take: &Recording, path: &Path, session: &Session) -> Result<()> {
        if take.frames.len() < 2 {
            bail!(
                "the take has {} frames: nothing to animate",
                take.frames.len()
            );
        }
        if movemap_io::MeshFormat::from_path(path)? != movemap_io::MeshFormat::Glb {
            bail!("{}: a take is written as .glb", path.display());
        }
        let rig = session.rigged_mesh()?;
        let channels = &session.channel_names;
        let start = take.frames[0].received;
        let mut times_s = Vec::with_capacity(take.frames.len());
        let mut weights = Vec::with_capacity(take.frames.len());
        let mut heads = Vec::with_capacity(take.frames.len());
        let mut kept = Vec::with_capacity(take.frames.len());
        for frame in &take.frames {
            let t = (frame.received - start).as_secs_f64() as f32;
            // Key times strictly increase: frames of one instant keep the last.
            if times_s.last().is_some_and(|last: &f32| t <= *last) {
                weights.pop();
                heads.pop();
                kept.pop();
                times_s.pop();
            }
            times_s.push(t);
            weights.push(self.channel_weights(frame, channels));
            heads.push(frame.head_deg);
            kept.push(frame);
        }
        let rotations = if heads.iter().all(Option::is_some) {
            heads
                .iter()
                .flatten()
                .map(|h| movemap_core::arkit::head_rotation(*h).to_array())
                .collect()
        } else {
            Vec::new()
        };
        let animation = MorphAnimation {
            name: path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("take")
                .to_string(),
            times_s: times_s.clone(),
            weights,
            rotations,
        };
        // The CSV: one column per name in the order names first came.
        let mut names: Vec<String> = Vec::new();
        for frame in &kept {
            for n in frame.names.iter() {
                if !names.contains(n) {
                    names.push(n.clone());
                }
            }
        }
        let mut csv = String::from("time");
        for n in &names {
            csv.push(',');
            csv.push_str(n);
        }
        csv.push('\n');
        for (t, frame) in times_s.iter().zip(&kept) {
            csv.push_str(&format!("{t}"));
            for n in &names {
                csv.push(',');
                if let Some(k) = frame.names.iter().position(|x| x == n) {
                    csv.push_str(&format!("{}", frame.weights[k]));
                }
            }
            csv.push('\n');
        }
        movemap_io::gltf::write_glb_animated_file(path, &rig, &animation)?;
        let mut csv_path = path.as_os_str().to_owned();
        csv_path.push(".csv");
        movemap_io::write_bytes_atomic(Path::new(&csv_path), csv.as_bytes())?;
        Ok(())
    }

    /// The live window: source, port, listen, what came, record.
    pub fn window(&mut self, ctx: &egui::Context, errors: &mut Vec<String>) -> Vec<LiveAction> {
        let mut actions = Vec::new();
        let mut open = self.open;
        egui::Window::new("Live input")
            .open(&mut open)
            .resizable(false)
            .show(ctx, |ui| {
                let listening = self.listening();
                ui.add_enabled_ui(!listening, |ui| {
                    ui.horizontal(|ui| {
                        let before = self.source;
                        egui::ComboBox::from_label("source")
                            .selected_text(self.source.label())
                            .show_ui(ui, |ui| {
                                for s in [LiveSource::LiveLinkFace, LiveSource::Vmc] {
                                    ui.selectable_value(&mut self.source, s, s.label());
                                }
                            });
                        if self.source != before {
                            self.port = self.source.default_port();
                        }
                    });
                    ui.horizontal(|ui| {
                        ui.label("UDP port");
                        ui.add(egui::DragValue::new(&mut self.port).range(1..=65535));
                        ui.checkbox(&mut self.all_interfaces, "listen on all interfaces")
                            .on_hover_text("off: this machine only (127.0.0.1)");
                    });
                });
                ui.horizontal(|ui| {
                    if listening {
                        if ui.button("Stop").clicked() {
                            let was_recording = self.recording();
                            self.stop();
                            if was_recording {
                                actions.push(LiveAction::AskRecordingPath);
                            }
                        }
                    } else if ui.button("Listen").clicked() {
                        if let Err(e) = self.start() {
                            errors.push(format!("{e:#}"));
                        }
                    }
                    if let Some(a) = self.address() {
                        ui.label(format!("on {a}"));
                    }
                });
                if let Some((stats, why)) = self.stats() {
                    ui.label(format!(
                        "{} frames · {} datagrams · {} dropped · pose {:.1} ms after arrival",
                        stats.frames, stats.datagrams, stats.dropped, self.last_latency_ms
                    ));
                    if let (true, Some(why)) = (stats.dropped > 0, why) {
                        ui.label(format!("last dropped: {why}"));
                    }
                    if !self.unused.is_empty() {
                        ui.label(format!("not in the rig: {}", self.unused.join(" ")));
                    }
                    ui.horizontal(|ui| {
                        if self.recording() {
                            if ui.button("Stop recording…").clicked() {
                                self.stop_recording();
                                actions.push(LiveAction::AskRecordingPath);
                            }
                            let beyond = self.recording.as_ref().map_or(0, |r| r.dropped);
                            ui.label(if beyond > 0 {
                                format!(
                                    "recording: {} frames (full: {beyond} more not kept)",
                                    self.take_frames()
                                )
                            } else {
                                format!("recording: {} frames", self.take_frames())
                            });
                        } else if ui.button("Record").clicked() {
                            self.start_recording();
                        }
                    });
                }
            });
        // Closing the window keeps listening; Stop ends it.
        self.open = open;
        actions
    }
}
