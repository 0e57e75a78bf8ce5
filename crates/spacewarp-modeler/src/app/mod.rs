//! The window: viewport, tool panel, recipe panel, status bar, file browser
//! and dialogs, on eframe/egui. Every change to the shape goes through the
//! [`Session`]; this module turns mouse and keys into its calls.
//!
//! The state is grouped as egui's own demo app groups it: what the user set
//! and would find again ([`Settings`], written to a settings file between
//! runs), the document ([`Document`]: the session and its files), the recipe
//! panel ([`RecipePanel`]), and what lives only while the window does
//! (input, dialogs, the view). One module a role:
//! * `document.rs`: open, save, export, autosave and recovery, undo, the
//!   recipe applied;
//! * `input.rs`: keys, and the viewport's camera moves, picking and gestures;
//! * `panels.rs`: the menu, the tool panel, the recipe panel, the status bar;
//! * `dialogs.rs`: the questions the window asks (restore, quit) and the
//!   file browser;
//! * `view.rs`: drawing the viewport and its overlays, the orbit benchmark;
//! * `settings.rs`: the settings and their file.

use crate::camera::Camera;
use crate::session::Session;
use crate::viewport::Gpu;
use eframe::egui;
use std::path::{Path, PathBuf};

mod dialogs;
mod document;
mod input;
mod panels;
mod settings;
mod view;

use dialogs::{Dialog, Dialogs};
pub use document::Document;
use document::{is_session, open, sphere};
use input::Input;
pub use panels::{RecipePanel, EXAMPLE_RECIPE};
pub use settings::{default_settings_file, Pressure, Settings};
pub use view::View;

/// How the app starts.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// A mesh or a session (`.toml`) to open; else a sphere.
    pub open: Option<PathBuf>,
    /// Where the session is autosaved after every gesture (None: nowhere).
    pub recovery: Option<PathBuf>,
    /// The icosphere level of the start sphere (0: the settings' level).
    pub level: u32,
    /// Where the settings are read at start and written at exit (None: the
    /// defaults, nothing written).
    pub settings: Option<PathBuf>,
    /// Orbit the camera for this many frames, print the frame rate as JSON
    /// and close (the viewport's benchmark).
    pub orbit_frames: Option<u32>,
}

/// The default recovery file: `$XDG_STATE_HOME/spacewarp-modeler/recovery.toml`
/// (else under `~/.local/state`), or `SPACEWARP_MODELER_RECOVERY`.
#[must_use]
pub fn default_recovery() -> Option<PathBuf> {
    user_file("SPACEWARP_MODELER_RECOVERY", "XDG_STATE_HOME", ".local/state", "recovery.toml")
}

/// The file `name` of the modeler's folder under the XDG base folder `xdg`
/// (else `~/home_dir`), or the path the variable `own` names.
fn user_file(own: &str, xdg: &str, home_dir: &str, name: &str) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(own) {
        return Some(PathBuf::from(p));
    }
    let base = std::env::var_os(xdg)
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(home_dir)))?;
    Some(base.join("spacewarp-modeler").join(name))
}

/// What the status bar tells.
#[derive(Clone, Debug, Default)]
pub struct Status {
    /// The last error: one line of it in the status bar and the whole in a
    /// toast over the viewport, until dismissed or the next error.
    pub error: Option<String>,
    /// The last message.
    pub message: String,
    /// Every error and message so far, oldest first (the Messages window).
    pub log: Vec<String>,
    /// Whether the Messages window is open.
    pub log_open: bool,
    /// The error and message last put in the log.
    logged: (Option<String>, String),
}

/// The log keeps this many lines (the oldest go first).
const LOG_LINES: usize = 500;

impl Status {
    /// Puts a new error or message in the log.
    fn note(&mut self) {
        if self.error != self.logged.0 {
            if let Some(e) = &self.error {
                self.log.push(format!("error: {e}"));
            }
            self.logged.0.clone_from(&self.error);
        }
        if self.message != self.logged.1 {
            if !self.message.is_empty() {
                self.log.push(self.message.clone());
            }
            self.logged.1.clone_from(&self.message);
        }
        if self.log.len() > LOG_LINES {
            self.log.drain(..self.log.len() - LOG_LINES);
        }
    }
}

/// The modeler.
pub struct App {
    /// The session and its files.
    pub doc: Document,
    /// What the user set: the tool, the view's switches, new spheres' shape.
    pub settings: Settings,
    /// The recipe panel's text.
    pub recipe: RecipePanel,
    /// The camera.
    pub camera: Camera,
    /// The last error and message.
    pub status: Status,
    /// The viewport as drawn, and what draws it.
    pub view: View,
    input: Input,
    dialogs: Dialogs,
    /// Where the settings are written at exit.
    settings_file: Option<PathBuf>,
}

impl App {
    /// The app, with the wgpu renderer of `cc` if it has one.
    #[must_use]
    pub fn new(cc: &eframe::CreationContext<'_>, options: Options) -> Self {
        let mut app = Self::headless(options);
        app.view.gpu = cc.wgpu_render_state.as_ref().map(Gpu::new);
        if let Some(rs) = &cc.wgpu_render_state {
            let info = rs.adapter.get_info();
            app.view.renderer = format!("{:?} ({})", info.backend, info.name);
        }
        #[cfg(target_arch = "wasm32")]
        crate::web::install(&cc.egui_ctx);
        app
    }

    /// Writes the settings to the settings file, if there is one (at exit).
    pub fn save_settings(&mut self) {
        if let Some(path) = &self.settings_file {
            if let Err(e) = self.settings.write(path) {
                self.status.error = Some(format!("settings: {e}"));
            }
        }
    }

    /// The app without a renderer (tests drive it so; the viewport is then not drawn).
    #[must_use]
    pub fn headless(options: Options) -> Self {
        let mut status = Status::default();
        let (mut settings, problem) = match &options.settings {
            Some(path) => Settings::read(path),
            None => (Settings::default(), None),
        };
        if let Some(p) = problem {
            status.error = Some(p);
        }
        if options.level != 0 {
            settings.level = options.level;
        }
        let session = match &options.open {
            Some(path) => match open(path, settings.adaptive) {
                Ok(s) => Some(s),
                Err(e) => {
                    status.error = Some(e);
                    None
                }
            },
            None => None,
        };
        let path = options.open.as_ref().filter(|p| is_session(p)).cloned();
        let session = session.unwrap_or_else(|| sphere(settings.level, settings.adaptive, settings.detail));
        let dialogs = Dialogs::at_start(options.recovery.as_deref());
        let mut app = Self {
            doc: Document { session, path, recovery: options.recovery, generation: 0 },
            settings,
            recipe: RecipePanel::default(),
            camera: Camera::default(),
            status,
            view: View::new(options.orbit_frames),
            settings_file: options.settings,
            input: Input::default(),
            dialogs,
        };
        app.frame_all();
        app.fit_brush();
        app
    }

    pub(super) fn fit_brush(&mut self) {
        if let Some(b) = self.doc.session.mesh().bounding_box() {
            self.settings.brush.radius = (b.size().max_element() * 0.12).max(1e-6);
        }
    }

    /// Frames the whole mesh.
    pub fn frame_all(&mut self) {
        if let Some(b) = self.doc.session.mesh().bounding_box() {
            self.camera.frame(&b);
        }
    }

    /// Whether quitting now would lose work (the window then asks first).
    #[must_use]
    pub fn asking_to_quit(&self) -> bool {
        self.dialogs.asking == Dialog::Quit
    }

    /// Whether the start asked to restore a recovery file.
    #[must_use]
    pub fn offers_restore(&self) -> bool {
        matches!(self.dialogs.asking, Dialog::Restore { .. })
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = web_time::Instant::now();
        let ctx = &ui.ctx().clone();
        // Quitting with unsaved work asks first.
        if ctx.input(|i| i.viewport().close_requested()) && self.doc.session.unsaved() && !self.dialogs.quit_ok {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.dialogs.asking = Dialog::Quit;
        }
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            self.dropped(f);
        }
        #[cfg(target_arch = "wasm32")]
        self.web_inbox();
        self.keys(ctx);
        self.status.note();
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        egui::Panel::left("tools").resizable(false).default_size(230.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.tool_panel(ui));
        });
        if self.settings.recipe_panel {
            egui::Panel::right("recipe").default_size(360.0).show(ui, |ui| self.recipe_panel(ui));
        }
        egui::CentralPanel::no_frame().show(ui, |ui| self.viewport(ui, frame));
        self.dialogs(ctx);
        self.status.note();
        self.toast(ctx);
        self.messages_window(ctx);
        if self.doc.session.dragging() || self.input.f_key.is_some() {
            ctx.request_repaint();
        }
        self.orbit_bench(ctx);
        let title = format!(
            "spacewarp-modeler — {}{}",
            self.doc.path.as_deref().and_then(Path::file_name).map_or("untitled".into(), |n| n.to_string_lossy()),
            if self.doc.session.unsaved() { " *" } else { "" }
        );
        if self.view.title != title {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.view.title = title;
        }
        self.view.frame_ms = t0.elapsed().as_secs_f64() * 1e3;
        #[cfg(target_arch = "wasm32")]
        crate::web::publish(self, self.view.frame_ms);
    }

    fn on_exit(&mut self) {
        // A clean exit with nothing unsaved leaves no recovery file behind.
        if !self.doc.session.unsaved() || self.dialogs.quit_ok {
            self.clear_recovery();
        }
        self.save_settings();
    }
}
