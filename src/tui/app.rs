//! The terminal lab's state and everything that changes it: actions from keys, snapshots from the
//! simulation thread, settled file changes from the watcher. Side effects on the simulation are
//! queued in `outbox` for the event loop to send, so all of this is testable without threads.

use std::collections::VecDeque;
use std::path::PathBuf;

use crate::lab::schema::{Effect, Field};
use crate::lab::{Lab, Shader};
use crate::sim::{Cloth, Scene, Stats};
use crate::tui::editor::{self, Editor};
use crate::tui::graphics::Graphics;
use crate::tui::keymap::{Action, InputMode};
use crate::tui::sim_thread::{SimMsg, Snapshot};
use crate::tui::study_view::StudyView;
use crate::tui::trim_view::TrimView;
use crate::tui::watch::WatchEvent;

/// How many samples the energy and steps/s charts keep.
pub const HISTORY: usize = 120;

/// dt / critical dt above this warns in the status line, before the run explodes: the predicted
/// limit is an estimate, and damping or large deformation can move the real one below it.
pub const WARN_MARGIN: f64 = 0.9;
/// Kinetic energy growing by more than this factor over `GROWTH_SAMPLES` snapshots warns too:
/// free fall from rest grows it ~36× over five UI frames at the start, a blow-up by orders more.
pub const WARN_GROWTH: f64 = 1e3;
pub const GROWTH_SAMPLES: usize = 5;
/// What to do about it, in the lab's own terms.
pub const WARN_ADVICE: &str = "lower dt: sim.steps_per_frame ↑, or ks ↓";

/// How the preview is drawn.
#[derive(Clone, Debug, PartialEq)]
pub enum PreviewMode {
    /// wgpu frames as half blocks
    Rendered,
    /// no renderer: a projected wireframe, with the reason
    Wireframe(String),
}

/// The file changed on disk while the UI holds unsaved edits.
#[derive(Clone, Debug)]
pub struct Conflict {
    pub text: String,
    pub lab: Lab,
}

pub struct App {
    pub lab: Lab,
    pub lab_path: Option<PathBuf>,
    /// the file's text as last loaded or saved: the base for write-back
    pub base_text: Option<String>,
    pub scene: Scene,
    pub fields: Vec<Field>,
    /// unsaved edits, (path, value as TOML text), latest per path
    pub edits: Vec<(String, String)>,
    /// how a lab becomes a scene (the engine's `Scene::from_lab`; tests may stand in)
    pub scene_of: fn(&Lab) -> Scene,

    pub running: bool,
    pub stats: Stats,
    pub cloth: Option<Cloth>,
    pub generation: u64,
    pub steps_per_s: f64,
    pub ui_fps: f64,
    /// dt / critical dt (the cheap bound)
    pub margin: f64,
    pub energy_history: VecDeque<f64>,
    pub rate_history: VecDeque<f64>,

    pub preview: PreviewMode,
    pub frame: Option<image::RgbaImage>,
    /// kitty / sixel / half-blocks: the user's choice, the terminal's answer and the outcome
    pub graphics: Graphics,
    /// `frame` encoded for kitty or sixel (None for half-blocks)
    pub encoded: Option<crate::tui::graphics::Frame>,
    /// the work-precision pane (`v`), with its study running or done
    pub study: Option<StudyView>,
    /// the trim pane (`t`), with its trim running or done
    pub trim: Option<TrimView>,
    /// the preview must be rendered again (new snapshot or view change)
    pub needs_render: bool,
    /// the renderer must frame the scene again before the next frame (`f`)
    pub reframe: bool,
    /// where the last frame's camera was (target, distance): with `view.fit` the renderer
    /// chooses it, and zooming starts from it
    pub camera: Option<([f64; 3], f64)>,

    pub editor: Option<Editor>,
    pub help: bool,
    /// the help box's first line shown, when it is taller than the screen (the loop clamps it)
    pub help_scroll: u16,
    pub conflict: Option<Conflict>,
    /// an error to show until the next successful change
    pub banner: Option<String>,
    /// the lab file on disk does not parse (its error is the banner): the next valid text clears it
    pub file_broken: bool,
    /// a passing message for the status line
    pub status: Option<String>,
    /// a passing error for the status line (a failed save), drawn in red; it wins over `status`
    pub status_error: Option<String>,

    /// the real-time factor the simulation aims for (`[` halves it, `]` doubles it)
    pub speed: f64,

    pub outbox: Vec<SimMsg>,
    /// messages sent to the simulation thread, and how many of them it has confirmed
    pub sent: u64,
    pub acked: u64,
    pub quit: bool,
}

/// Slowest and fastest real-time factor the speed keys reach.
pub const SPEED_RANGE: (f64, f64) = (1.0 / 64.0, 64.0);

impl App {
    pub fn new(
        lab: Lab,
        lab_path: Option<PathBuf>,
        base_text: Option<String>,
        scene: Scene,
        fields: Vec<Field>,
    ) -> App {
        App {
            lab,
            lab_path,
            base_text,
            scene,
            fields,
            edits: vec![],
            scene_of: Scene::from_lab,
            running: true,
            stats: Stats::default(),
            cloth: None,
            generation: 0,
            steps_per_s: 0.0,
            ui_fps: 0.0,
            margin: 0.0,
            energy_history: VecDeque::new(),
            rate_history: VecDeque::new(),
            preview: PreviewMode::Rendered,
            frame: None,
            graphics: Graphics::halfblocks(),
            encoded: None,
            study: None,
            trim: None,
            needs_render: true,
            reframe: false,
            camera: None,
            editor: None,
            help: false,
            help_scroll: 0,
            conflict: None,
            banner: None,
            file_broken: false,
            status: None,
            status_error: None,
            speed: 1.0,
            outbox: vec![],
            sent: 0,
            acked: 0,
            quit: false,
        }
    }

    /// The file name used in messages.
    pub fn file_label(&self) -> String {
        match &self.lab_path {
            Some(p) => p.display().to_string(),
            None => "built-in lab".to_string(),
        }
    }

    pub fn mode(&self) -> InputMode {
        if self.conflict.is_some() {
            InputMode::Conflict
        } else if let Some(e) = &self.editor {
            if e.input.is_some() {
                InputMode::EditorInput
            } else {
                InputMode::EditorList
            }
        } else if self.study.is_some() {
            InputMode::Study
        } else if self.trim.is_some() {
            InputMode::Trim
        } else if self.help {
            InputMode::Help
        } else {
            InputMode::Normal
        }
    }

    pub fn apply(&mut self, action: Action) {
        match action {
            Action::Quit => self.quit = true,
            Action::TogglePause => {
                self.running = !self.running;
                self.outbox.push(SimMsg::Pause(!self.running));
            }
            Action::StepFrame => {
                if self.running {
                    self.status = Some("n steps one frame while paused (space pauses)".into());
                } else {
                    self.outbox.push(SimMsg::StepFrame);
                }
            }
            Action::Reset => {
                self.outbox.push(SimMsg::Reset);
                self.status = Some("reset".into());
            }
            Action::ToggleWind => {
                let on = !self.lab.wind.enabled;
                self.apply_edit("wind.enabled", if on { "true" } else { "false" });
            }
            Action::CycleShader => {
                let all = Shader::ALL;
                let i = all
                    .iter()
                    .position(|&s| s == self.lab.view.shader)
                    .unwrap_or(0);
                let next = all[(i + 1) % all.len()];
                self.apply_edit("view.shader", &format!("\"{}\"", next.name()));
            }
            Action::Orbit { yaw, pitch } => {
                let v = &mut self.lab.view;
                v.yaw = (v.yaw + 5.0 * yaw as f64).rem_euclid(360.0);
                v.pitch = (v.pitch + 5.0 * pitch as f64).clamp(-85.0, 85.0);
                self.needs_render = true;
            }
            Action::Zoom { closer } => self.zoom(closer),
            Action::Frame => {
                self.lab.view.fit = true;
                self.reframe = true;
                self.needs_render = true;
                self.status = Some("camera: framing the scene".into());
            }
            Action::Speed { faster } => {
                let next = if faster {
                    self.speed * 2.0
                } else {
                    self.speed / 2.0
                };
                self.speed = next.clamp(SPEED_RANGE.0, SPEED_RANGE.1);
                self.outbox.push(SimMsg::Speed(self.speed));
                self.status = Some(format!("target speed {}× real time", fmt_speed(self.speed)));
            }
            Action::OpenEditor => {
                self.editor = Some(Editor::with_rows(editor::rows_for(&self.lab, &self.fields)));
            }
            Action::ToggleHelp => {
                self.help = !self.help;
                self.help_scroll = 0;
            }
            Action::HelpScroll(d) => {
                self.help_scroll = (self.help_scroll as i32 + d).clamp(0, u16::MAX as i32) as u16;
            }
            Action::CycleGraphics => {
                self.graphics.cycle();
                self.encoded = None;
                self.needs_render = true;
                self.status = Some(format!("graphics: {}", self.graphics.why));
            }
            Action::ToggleStudy => {
                if self.study.take().is_none() {
                    self.study = Some(StudyView::start(&self.lab, &self.file_label()));
                }
            }
            Action::RerunStudy => {
                // Dropping the old pane cancels its study.
                self.study = Some(StudyView::start(&self.lab, &self.file_label()));
            }
            Action::ToggleTrim => {
                if self.trim.take().is_none() {
                    self.trim = Some(TrimView::start(&self.lab, &self.file_label()));
                }
            }
            Action::RerunTrim => {
                // Dropping the old pane cancels its trim.
                self.trim = Some(TrimView::start(&self.lab, &self.file_label()));
            }
            Action::ApplyTrim => self.apply_trim(),
            Action::Save => self.save(),
            Action::Close => self.close(),
            Action::EditorMove(d) => {
                if let Some(e) = &mut self.editor {
                    e.move_by(d);
                }
            }
            Action::EditorBeginInput => {
                if let Some(e) = &mut self.editor {
                    e.begin_input();
                }
            }
            Action::EditorLine(edit) => {
                if let Some(line) = self.editor.as_mut().and_then(|e| e.input.as_mut()) {
                    line.apply(edit);
                }
            }
            Action::EditorCommit => self.commit_edit(),
            Action::KeepMine => {
                if let Some(c) = self.conflict.take() {
                    // Saving now applies my edits onto what is on disk, keeping their other changes.
                    self.base_text = Some(c.text);
                    self.status = Some("kept your edits; Ctrl-S writes them into the file".into());
                }
            }
            Action::TakeTheirs => {
                if let Some(c) = self.conflict.take() {
                    self.edits.clear();
                    self.adopt(c.lab, c.text);
                    self.status = Some("took the file's version; your edits are dropped".into());
                }
            }
        }
    }

    fn zoom(&mut self, closer: bool) {
        let v = &mut self.lab.view;
        // Zooming places the camera by hand, starting from where framing put it.
        if v.fit {
            if let Some((target, distance)) = self.camera {
                (v.target, v.distance) = (target, distance);
            }
            v.fit = false;
        }
        v.distance = if closer {
            v.distance / 1.1
        } else {
            v.distance * 1.1
        }
        .clamp(0.05, 1e3);
        self.needs_render = true;
    }

    /// Esc: the innermost of the editor's prompt, the editor, the study, the trim and help.
    fn close(&mut self) {
        if let Some(e) = &mut self.editor {
            if e.input.is_some() {
                e.input = None;
            } else {
                self.editor = None;
            }
        } else if self.study.is_some() {
            self.study = None;
        } else if self.trim.is_some() {
            self.trim = None;
        } else {
            self.help = false;
        }
    }

    /// Enter in the editor's prompt: the typed value into the selected field.
    fn commit_edit(&mut self) {
        let Some(e) = &mut self.editor else { return };
        let (Some(row), Some(line)) = (e.selected_row().cloned(), e.input.take()) else {
            return;
        };
        self.apply_edit(&row.path, line.text().trim());
    }

    /// Puts the trim pane's chosen combination into the lab as unsaved edits, in its order (the
    /// pins before a grid shrinks), and closes the pane; the first edit refused stops it there.
    fn apply_trim(&mut self) {
        let Some(edits) = self.trim.as_ref().and_then(|t| t.chosen_edits()) else {
            self.status = Some("the trim has no combination to apply yet".into());
            return;
        };
        let edits = edits.to_vec();
        for (path, value) in &edits {
            self.apply_edit(path, value);
            if self.banner.is_some() {
                return;
            }
        }
        self.trim = None;
        self.status = Some(if edits.is_empty() {
            "the trim drops nothing: the lab is unchanged".into()
        } else {
            format!(
                "applied {} trim edit(s), unsaved: Ctrl-S writes them",
                edits.len()
            )
        });
    }

    /// Sets one field through `Lab::set` (same validation as the file). On error the lab is
    /// unchanged and the error is shown; on success the change goes live or rebuilds the cloth.
    pub fn apply_edit(&mut self, path: &str, value: &str) {
        let mut next = self.lab.clone();
        if let Err(e) = next.set(path, value) {
            self.banner = Some(e.to_string());
            return;
        }
        let effect = editor::effect_of(&self.fields, path).unwrap_or(Effect::Rebuild);
        self.edits.retain(|(p, _)| p != path);
        // Record the value as the lab now reports it, so the file gets canonical TOML.
        let stored = next.get(path).unwrap_or_else(|| value.to_string());
        self.edits.push((path.to_string(), stored));
        self.lab = next;
        self.banner = None;
        self.status = Some(format!(
            "{path} = {value} ({})",
            match effect {
                Effect::Live => "live",
                Effect::Rebuild => "cloth rebuilt",
            }
        ));
        self.push_change(Some(effect));
        if let Some(e) = &mut self.editor {
            e.refresh(&self.lab);
        }
    }

    fn push_change(&mut self, effect: Option<Effect>) {
        match effect {
            None => {}
            Some(Effect::Live) => {
                self.scene = (self.scene_of)(&self.lab);
                self.outbox.push(SimMsg::Live(Box::new(self.scene.clone())));
            }
            Some(Effect::Rebuild) => {
                self.scene = (self.scene_of)(&self.lab);
                self.outbox
                    .push(SimMsg::Rebuild(Box::new(self.lab.clone())));
            }
        }
        self.needs_render = true;
    }

    /// Runs a lab read from disk: live fields live, structural ones rebuild.
    fn adopt(&mut self, mut lab: Lab, text: String) {
        lab.source = self.lab.source.clone().or(lab.source);
        let effect = editor::classify_change(&self.lab, &lab, &self.fields);
        self.lab = lab;
        self.base_text = Some(text);
        self.banner = None;
        self.push_change(effect);
        if let Some(e) = &mut self.editor {
            e.refresh(&self.lab);
        }
    }

    /// Writes the unsaved edits into the lab file, comments kept, atomically.
    pub fn save(&mut self) {
        let Some(path) = self.lab_path.clone() else {
            self.banner = Some("built-in lab: no file to save to (open a lab file to save)".into());
            return;
        };
        if path.extension().is_some_and(|e| e == "json") {
            self.banner = Some(format!(
                "{}: CS184 JSON scenes are read-only here; convert it to TOML with `clothlab convert`",
                path.display()
            ));
            return;
        }
        if self.edits.is_empty() {
            self.status = Some("nothing to save".into());
            return;
        }
        if self.file_broken {
            // Writing the last good text plus the edits would throw away what is being typed
            // into the file elsewhere.
            self.status_error = Some(format!(
                "not saved: {file} has an error on disk (see above); fix it there first, {} edit(s) kept",
                self.edits.len(),
                file = self.file_label()
            ));
            return;
        }
        let base = self.base_text.clone().unwrap_or_default();
        let file = self.file_label();
        let text = match crate::lab::edit::apply_edits(&base, &file, &self.edits) {
            Ok(t) => t,
            Err(e) => {
                self.banner = Some(e.to_string());
                return;
            }
        };
        if let Err(e) = crate::lab::edit::save(&path, &text) {
            // The file on disk is untouched (atomic save) and the edits stay, unsaved, to retry.
            self.status_error = Some(format!(
                "cannot save {file}: {e}; {} edit(s) kept, unsaved",
                self.edits.len()
            ));
            return;
        }
        self.status_error = None;
        self.status = Some(format!("saved {} edit(s) to {file}", self.edits.len()));
        self.edits.clear();
        self.base_text = Some(text);
    }

    /// A settled change of the lab file on disk.
    pub fn on_file_changed(&mut self, ev: WatchEvent) {
        let text = match ev {
            WatchEvent::Error(e) => {
                self.status = Some(e);
                return;
            }
            WatchEvent::Changed(t) => t,
        };
        let file = self.file_label();
        if self.base_text.as_deref() == Some(text.as_str()) {
            // Our own save, a touch, or the file put back as it was: valid, and nothing to run.
            if std::mem::take(&mut self.file_broken) {
                self.banner = None;
                self.status = Some(format!("{file} is valid again (as before the error)"));
            }
            return;
        }
        let parsed = match &self.lab_path {
            Some(p) if p.extension().is_some_and(|e| e == "json") => crate::lab::load(p),
            _ => crate::lab::parse_toml(&text, &file),
        };
        if parsed.is_ok() && std::mem::take(&mut self.file_broken) {
            self.banner = None;
        }
        match parsed {
            Err(e) => {
                // The last good lab keeps running; the error says where the file is wrong.
                self.banner = Some(format!("{e} (still running the last good lab)"));
                self.file_broken = true;
            }
            Ok(lab) if !self.edits.is_empty() => {
                self.conflict = Some(Conflict { text, lab });
            }
            Ok(lab) => {
                self.adopt(lab, text);
                self.status = Some(format!("reloaded {file}"));
            }
        }
    }

    /// The queued messages for the simulation thread, counted as sent.
    pub fn take_outbox(&mut self) -> Vec<SimMsg> {
        self.sent += self.outbox.len() as u64;
        std::mem::take(&mut self.outbox)
    }

    /// Whether the simulation thread has caught up with everything the UI asked of it.
    pub fn settled(&self) -> bool {
        self.acked >= self.sent
    }

    /// Takes the simulation thread's latest snapshot into the drawn state.
    pub fn accept_snapshot(&mut self, snap: Snapshot) {
        if snap.generation != self.generation {
            self.energy_history.clear();
            self.rate_history.clear();
            self.generation = snap.generation;
        }
        self.acked = snap.handled;
        // The thread's own word on running counts only once it has seen our last request (it
        // also stops by itself on divergence); until then the user's latest wish stands.
        if self.settled() {
            self.running = snap.running;
        }
        if snap.running || self.energy_history.is_empty() || snap.stats != self.stats {
            push_capped(&mut self.energy_history, snap.stats.kinetic_energy);
            push_capped(&mut self.rate_history, snap.steps_per_s);
        }
        // the engine's critical step (power iteration at rest, damped, per integrator), computed
        // off the UI thread; the cheap bound stands in until it is known
        self.margin = match crate::sim::integrate::critical_dt_background(&snap.cloth, &self.scene)
        {
            Some(c) => self.scene.dt / c.dt,
            None => {
                self.scene.dt / crate::sim::integrate::cheap_critical_dt(&snap.cloth, &self.scene)
            }
        };
        self.steps_per_s = snap.steps_per_s;
        self.stats = snap.stats;
        self.cloth = Some(snap.cloth);
        self.needs_render = true;
    }

    /// Whether something is drawn over the preview (kitty / sixel pixels would sit on top of it).
    /// The kitty / sixel frame the preview shows now; None while it shows half-blocks (no
    /// pixel protocol, no frame yet, or an overlay open over it).
    pub fn shown_frame(&self) -> Option<&crate::tui::graphics::Frame> {
        let pixels = self.graphics.active != crate::tui::graphics::Protocol::Halfblock;
        let rendered = self.preview == PreviewMode::Rendered && self.frame.is_some();
        self.encoded
            .as_ref()
            .filter(|_| pixels && rendered && !self.preview_covered())
    }

    pub fn preview_covered(&self) -> bool {
        self.banner.is_some()
            || self.editor.is_some()
            || self.help
            || self.study.is_some()
            || self.trim.is_some()
            || self.conflict.is_some()
    }

    /// The warning before an explosion, when the run is heading for one: the step near or past
    /// the predicted stability limit, or kinetic energy growing fast. Severe once past the limit.
    pub fn warning(&self) -> Option<(String, bool)> {
        if self.stats.diverged.is_some() {
            return None; // it has happened: the panel says so
        }
        if self.margin.is_finite() && self.margin > WARN_MARGIN {
            // Short enough for an 80-column status line, advice included. Past the predicted
            // limit a run may still survive a while (damping, a slack cloth): "may", not "will".
            let where_ = if self.margin >= 1.0 { "past" } else { "near" };
            return Some((
                format!(
                    "{where_} the stability limit (dt {:.2}×): may explode — {WARN_ADVICE}",
                    self.margin
                ),
                self.margin >= 1.0,
            ));
        }
        let e = &self.energy_history;
        if e.len() > GROWTH_SAMPLES {
            let (then, now) = (e[e.len() - 1 - GROWTH_SAMPLES], e[e.len() - 1]);
            if then > 0.0 && now.is_finite() && now / then > WARN_GROWTH {
                return Some((
                    format!(
                        "energy ×{:.0} in {GROWTH_SAMPLES} frames: blowing up — {WARN_ADVICE}",
                        now / then
                    ),
                    true,
                ));
            }
        }
        None
    }

    /// Simulated seconds per real second right now.
    pub fn real_time_factor(&self) -> f64 {
        self.steps_per_s * self.scene.dt
    }
}

/// A speed factor as people write it: 2, 1, 1/2, 1/4.
pub fn fmt_speed(speed: f64) -> String {
    if speed >= 1.0 {
        format!("{speed:.0}")
    } else {
        format!("1/{:.0}", 1.0 / speed)
    }
}

fn push_capped(v: &mut VecDeque<f64>, x: f64) {
    if v.len() == HISTORY {
        v.pop_front();
    }
    v.push_back(x);
}
