//! The window: viewport, tool panel, recipe panel, status bar, file browser
//! and dialogs, on eframe/egui. Every change to the shape goes through the
//! [`Session`]; this module turns mouse and keys into its calls.

use crate::camera::Camera;
use crate::files::{FileBrowser, Purpose};
use crate::gesture::{Brush, FrameMotion, ToolKind};
use crate::pick::{pick, Hit};
use crate::session::{default_detail, detail_spec, Session};
use crate::viewport::{grid_and_axes, Gpu, Scene};
use eframe::egui::{self, Color32, Key, Modifiers, Pos2, Rect, Sense, Stroke, Vec2};
use glam::{DVec2, DVec3};
use spacewarp::math::real::exp;
use spacewarp::recipe::Recipe;
use std::path::{Path, PathBuf};

/// How the app starts.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// A mesh or a session (`.toml`) to open; else a sphere.
    pub open: Option<PathBuf>,
    /// Where the session is autosaved after every gesture (None: nowhere).
    pub recovery: Option<PathBuf>,
    /// The icosphere level of a new sphere.
    pub level: u32,
    /// Orbit the camera for this many frames, print the frame rate as JSON
    /// and close (the viewport's benchmark).
    pub orbit_frames: Option<u32>,
}

/// The default recovery file: `$XDG_STATE_HOME/spacewarp-modeler/recovery.toml`
/// (else under `~/.local/state`), or `SPACEWARP_MODELER_RECOVERY`.
#[must_use]
pub fn default_recovery() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("SPACEWARP_MODELER_RECOVERY") {
        return Some(PathBuf::from(p));
    }
    let state = std::env::var_os("XDG_STATE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state")))?;
    Some(state.join("spacewarp-modeler").join("recovery.toml"))
}

/// The recipe panel's text and folder, and what they gave.
type RecipeCheck = (String, PathBuf, Result<Recipe, String>);

/// What the mouse is doing in the viewport.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Drag {
    None,
    Tool { last: Pos2, normal: DVec3 },
    Orbit,
    Pan,
}

/// A question the window asks before going on.
#[derive(Clone, Debug, PartialEq)]
enum Dialog {
    None,
    /// A recovery file was found at start.
    Restore {
        path: PathBuf,
        gestures: usize,
    },
    /// Quitting with unsaved work.
    Quit,
}

/// The modeler.
pub struct App {
    /// The session being modeled.
    pub session: Session,
    /// The tool's settings.
    pub brush: Brush,
    /// The camera.
    pub camera: Camera,
    /// Draw the mesh's edges.
    pub wireframe: bool,
    /// Draw the ground grid and axes.
    pub grid: bool,
    /// The adaptive surface for new sessions.
    pub adaptive: bool,
    /// L_max for new sessions, relative to the default (1.5 × the mean edge).
    pub detail: f64,
    /// The icosphere level of a new sphere.
    pub level: u32,
    /// The recipe panel's text.
    pub recipe_text: String,
    /// The folder the recipe panel's files are named relative to.
    pub recipe_dir: PathBuf,
    recipe_cache: std::cell::RefCell<Option<RecipeCheck>>,
    /// Show the recipe panel.
    pub recipe_panel: bool,
    /// The tool's radius in screen pixels (converted to world units where the
    /// cursor meets the surface), instead of world units.
    pub screen_radius: Option<f64>,
    /// The last error, shown until the next action.
    pub error: Option<String>,
    /// The last message.
    pub message: String,
    /// The session's file, once saved or opened.
    pub session_path: Option<PathBuf>,
    recovery: Option<PathBuf>,
    drag: Drag,
    dialog: Dialog,
    hover: Option<Hit>,
    files: Option<FileBrowser>,
    gpu: Option<Gpu>,
    frame_ms: f64,
    f_key: Option<(Pos2, bool, bool)>,
    quit_ok: bool,
    title: String,
    orbit: Option<(u32, u32, Option<web_time::Instant>)>,
    /// The viewport's rectangle in the window (points), as last drawn.
    pub view_rect: Rect,
    /// The graphics adapter that draws the viewport: its backend and name.
    pub renderer: String,
    /// Counts the sessions replaced (a file opened, a new sphere).
    pub generation: u64,
}

impl App {
    /// The app, with the wgpu renderer of `cc` if it has one.
    #[must_use]
    pub fn new(cc: &eframe::CreationContext<'_>, options: Options) -> Self {
        let mut app = Self::headless(options);
        app.gpu = cc.wgpu_render_state.as_ref().map(Gpu::new);
        if let Some(rs) = &cc.wgpu_render_state {
            let info = rs.adapter.get_info();
            app.renderer = format!("{:?} ({})", info.backend, info.name);
        }
        #[cfg(target_arch = "wasm32")]
        crate::web::install(&cc.egui_ctx);
        app
    }

    /// The app without a renderer (tests drive it so; the viewport is then not drawn).
    #[must_use]
    pub fn headless(options: Options) -> Self {
        let level = if options.level == 0 { 5 } else { options.level };
        let mut error = None;
        let session = match &options.open {
            Some(path) => match open(path, true) {
                Ok(s) => Some(s),
                Err(e) => {
                    error = Some(e);
                    None
                }
            },
            None => None,
        };
        let session_path = options.open.as_ref().filter(|p| is_session(p)).cloned();
        let session = session.unwrap_or_else(|| sphere(level, true, 1.0));
        let mut dialog = Dialog::None;
        if let Some(path) = &options.recovery {
            if let Ok(text) = std::fs::read_to_string(path) {
                if let Ok(r) = Recipe::from_toml(&text) {
                    dialog = Dialog::Restore { path: path.clone(), gestures: r.deform.len() };
                }
            }
        }
        let mut app = Self {
            session,
            brush: Brush::default(),
            camera: Camera::default(),
            wireframe: false,
            grid: true,
            adaptive: true,
            detail: 1.0,
            level,
            recipe_text: EXAMPLE_RECIPE.to_string(),
            recipe_dir: PathBuf::from("."),
            recipe_cache: std::cell::RefCell::new(None),
            recipe_panel: false,
            screen_radius: None,
            error,
            message: String::new(),
            session_path,
            recovery: options.recovery,
            drag: Drag::None,
            dialog,
            hover: None,
            files: None,
            gpu: None,
            frame_ms: 0.0,
            f_key: None,
            quit_ok: false,
            title: String::new(),
            orbit: options.orbit_frames.map(|n| (n, 0, None)),
            view_rect: Rect::NOTHING,
            renderer: "none".into(),
            generation: 0,
        };
        app.frame_all();
        app.fit_brush();
        app
    }

    fn fit_brush(&mut self) {
        if let Some(b) = self.session.mesh().bounding_box() {
            self.brush.radius = (b.size().max_element() * 0.12).max(1e-6);
        }
    }

    /// Frames the whole mesh.
    pub fn frame_all(&mut self) {
        if let Some(b) = self.session.mesh().bounding_box() {
            self.camera.frame(&b);
        }
    }

    /// Replaces the session (after a file was opened or a sphere made).
    fn replace(&mut self, session: Session, path: Option<PathBuf>) {
        self.session = session;
        self.generation += 1;
        self.session_path = path;
        self.error = None;
        self.frame_all();
        self.fit_brush();
        self.autosave();
    }

    /// Opens a mesh or a session; on error, the current one is kept and the error shown.
    pub fn open(&mut self, path: &Path) {
        // A recipe without [start] is no session: it goes to the recipe panel.
        if is_session(path) {
            if let Ok(text) = std::fs::read_to_string(path) {
                if let Ok(r) = Recipe::from_toml(&text) {
                    if r.start.is_none() {
                        self.load_recipe(path);
                        return;
                    }
                }
            }
        }
        match open(path, self.adaptive) {
            Ok(s) => {
                let how = if s.opened_from_checkpoint() { " (from its checkpoint)" } else { "" };
                self.message = format!("opened {}{how}", path.display());
                self.replace(s, is_session(path).then(|| path.to_path_buf()));
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Opens a dropped file given by its bytes (the browser gives no path).
    pub fn open_bytes(&mut self, name: &str, bytes: &[u8]) {
        if is_session(Path::new(name)) {
            self.open_text(name, bytes);
            return;
        }
        let result = {
            match spacewarp_mesh::io::Format::from_path(Path::new(name)) {
                Some(format) => spacewarp_mesh::io::from_bytes(bytes, format, name).map_err(|e| e.to_string()),
                None => Err(format!("{name}: unknown mesh format (.obj .ply .stl .off .glb)")),
            }
        };
        let file = name.rsplit(['/', '\\']).next().unwrap_or(name);
        match result.and_then(|mesh| Session::from_mesh(mesh, file, self.adaptive).map_err(|e| e.to_string())) {
            Ok(s) => self.replace(s, None),
            Err(e) => self.error = Some(e),
        }
    }

    /// Opens a session or a recipe given as bytes: a recipe without `[start]`
    /// goes to the recipe panel; a session's start mesh file, if it names
    /// one, is read relative to the working folder.
    fn open_text(&mut self, name: &str, bytes: &[u8]) {
        let text = match std::str::from_utf8(bytes) {
            Ok(t) => t,
            Err(e) => {
                self.error = Some(format!("{name}: not UTF-8 text: {e}"));
                return;
            }
        };
        if let Ok(r) = Recipe::from_toml(text) {
            if r.start.is_none() {
                self.show_recipe(text.to_string(), PathBuf::from("."), name);
                return;
            }
        }
        match Session::open_session_text(text, name, Path::new(".")) {
            Ok(s) => {
                self.message = format!("opened {name}");
                self.replace(s, Some(PathBuf::from(name)));
            }
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Asks for a mesh, session or recipe to open: the file browser, or in
    /// a web page the browser's file chooser.
    pub fn ask_open(&mut self) {
        #[cfg(not(target_arch = "wasm32"))]
        {
            self.files = Some(FileBrowser::new(Purpose::Open, self.session_path.as_deref()));
        }
        #[cfg(target_arch = "wasm32")]
        crate::web::pick_file();
    }

    /// Saves the session: to its file (asking for one first if it has none,
    /// or `as_new`); in a web page, as a download.
    pub fn ask_save(&mut self, as_new: bool) {
        #[cfg(not(target_arch = "wasm32"))]
        match self.session_path.clone() {
            Some(p) if !as_new => self.save_session(&p),
            _ => self.files = Some(FileBrowser::new(Purpose::SaveSession, self.session_path.as_deref())),
        }
        #[cfg(target_arch = "wasm32")]
        {
            let _ = as_new;
            let name = self
                .session_path
                .as_deref()
                .and_then(Path::file_name)
                .map_or_else(|| "session.toml".to_string(), |n| n.to_string_lossy().into_owned());
            let sent = self
                .session
                .to_toml(None)
                .map_err(|e| e.to_string())
                .and_then(|text| crate::web::download(&name, text.as_bytes(), "application/toml"));
            match sent {
                Ok(()) => {
                    self.session.mark_saved();
                    self.message = format!("downloaded {name}");
                }
                Err(e) => self.error = Some(e),
            }
        }
    }

    /// Exports the mesh: asks for a file (whose extension names the
    /// format); in a web page, downloads it in `format`.
    pub fn ask_export(&mut self, format: spacewarp_mesh::io::Format) {
        #[cfg(not(target_arch = "wasm32"))]
        {
            let _ = format;
            self.files = Some(FileBrowser::new(Purpose::Export, None));
        }
        #[cfg(target_arch = "wasm32")]
        {
            let stem = self
                .session_path
                .as_deref()
                .and_then(Path::file_stem)
                .map_or_else(|| "mesh".to_string(), |n| n.to_string_lossy().into_owned());
            let name = format!("{stem}.{}", format.extension());
            let sent = spacewarp_mesh::io::to_bytes(self.session.mesh(), format, Default::default())
                .and_then(|bytes| crate::web::download(&name, &bytes, "application/octet-stream"));
            match sent {
                Ok(()) => self.message = format!("downloaded {name}"),
                Err(e) => self.error = Some(e),
            }
        }
    }

    /// A new sphere session at the current level, detail and adaptive switch.
    pub fn new_sphere(&mut self) {
        let s = sphere(self.level, self.adaptive, self.detail);
        self.replace(s, None);
    }

    /// Saves the session to `path`.
    pub fn save_session(&mut self, path: &Path) {
        match self.session.save(path) {
            Ok(()) => {
                self.session_path = Some(path.to_path_buf());
                self.message = format!("saved {}", path.display());
            }
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Writes the mesh to `path`.
    pub fn export(&mut self, path: &Path) {
        match self.session.export(path) {
            Ok(()) => self.message = format!("wrote {}", path.display()),
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Applies the recipe panel's text to the mesh.
    pub fn apply_recipe_text(&mut self) {
        match self.parsed_recipe().and_then(|r| self.session.apply_recipe(&r).map_err(|e| e.to_string())) {
            Ok(()) => {
                self.error = None;
                self.message = "recipe applied".into();
                self.autosave();
            }
            Err(e) => self.error = Some(format!("recipe: {e}")),
        }
    }

    /// The recipe panel's problem, if its text is not a valid recipe.
    #[must_use]
    pub fn recipe_problem(&self) -> Option<String> {
        self.parsed_recipe().err()
    }

    /// The recipe panel's text as a recipe, its files read from the folder
    /// it was opened from, validated; kept until the text changes.
    ///
    /// # Errors
    /// The text's problem: its line and column, or the field path of a bad parameter.
    pub fn parsed_recipe(&self) -> Result<Recipe, String> {
        let mut cache = self.recipe_cache.borrow_mut();
        if let Some((text, dir, result)) = cache.as_ref() {
            if *text == self.recipe_text && *dir == self.recipe_dir {
                return result.clone();
            }
        }
        let result = spacewarp_mesh::run::recipe_from_text(&self.recipe_text, &self.recipe_dir)
            .and_then(|r| r.stages().map(|_| r).map_err(|e| e.to_string()));
        *cache = Some((self.recipe_text.clone(), self.recipe_dir.clone(), result.clone()));
        result
    }

    /// Loads a recipe file into the recipe panel (its files are named relative to it).
    pub fn load_recipe(&mut self, path: &Path) {
        match std::fs::read_to_string(path) {
            Ok(text) => {
                let dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
                self.show_recipe(text, dir, &path.display().to_string());
            }
            Err(e) => self.error = Some(format!("{}: cannot read: {e}", path.display())),
        }
    }

    /// Puts a recipe's text in the recipe panel (its files named relative to `dir`).
    fn show_recipe(&mut self, text: String, dir: PathBuf, name: &str) {
        self.recipe_text = text;
        self.recipe_dir = dir;
        self.recipe_panel = true;
        self.message = format!("{name}: in the recipe panel; Apply recipe applies it");
    }

    /// Undoes the last step.
    pub fn undo(&mut self) {
        if self.session.undo() {
            self.autosave();
        }
    }

    /// Redoes the last undone step.
    pub fn redo(&mut self) {
        if self.session.redo() {
            self.autosave();
        }
    }

    fn autosave(&mut self) {
        if let Some(path) = &self.recovery {
            if let Err(e) = self.session.autosave(path) {
                self.error = Some(format!("autosave: {e}"));
            }
        }
    }

    /// Removes the recovery file (the work is saved or knowingly dropped).
    pub fn clear_recovery(&mut self) {
        if let Some(path) = &self.recovery {
            let _ = std::fs::remove_file(path);
        }
    }

    /// Restores the session from the recovery file.
    pub fn restore(&mut self, path: &Path) {
        match Session::open_session(path) {
            Ok(s) => {
                self.replace(s, None);
                self.message = "restored the unsaved session".into();
            }
            Err(e) => self.error = Some(format!("cannot restore: {e}")),
        }
        self.dialog = Dialog::None;
    }

    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let cmd_z = egui::KeyboardShortcut::new(Modifiers::COMMAND, Key::Z);
        let cmd_shift_z = egui::KeyboardShortcut::new(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z);
        let cmd_y = egui::KeyboardShortcut::new(Modifiers::COMMAND, Key::Y);
        let cmd_s = egui::KeyboardShortcut::new(Modifiers::COMMAND, Key::S);
        if ctx.input_mut(|i| i.consume_shortcut(&cmd_shift_z) || i.consume_shortcut(&cmd_y)) {
            self.redo();
        }
        if ctx.input_mut(|i| i.consume_shortcut(&cmd_z)) {
            self.undo();
        }
        if ctx.input_mut(|i| i.consume_shortcut(&cmd_s)) {
            self.ask_save(false);
        }
        ctx.input(|i| {
            if i.modifiers.command {
                return;
            }
            for (key, kind) in [
                (Key::G, ToolKind::Grab),
                (Key::R, ToolKind::Rotate),
                (Key::S, ToolKind::Scale),
                (Key::P, ToolKind::Pull),
            ] {
                if i.key_pressed(key) {
                    self.brush.kind = kind;
                }
            }
            for (axis, key) in [Key::X, Key::Y, Key::Z].into_iter().enumerate() {
                if i.key_pressed(key) {
                    self.brush.mirror[axis] = !self.brush.mirror[axis];
                }
            }
            if i.key_pressed(Key::W) {
                self.wireframe = !self.wireframe;
            }
            if i.key_pressed(Key::O) {
                self.camera.ortho = !self.camera.ortho;
            }
            for (key, k) in [(Key::OpenBracket, 1.0 / 1.15), (Key::CloseBracket, 1.15)] {
                if i.key_pressed(key) {
                    match &mut self.screen_radius {
                        Some(px) => *px *= k,
                        None => self.brush.radius *= k,
                    }
                }
            }
        });
        // F: tapped, frame all; held while the mouse moves, the radius (Shift: the strength).
        let (f_down, f_pressed, pos, shift, dx) = ctx.input(|i| {
            (
                i.key_down(Key::F),
                i.key_pressed(Key::F),
                i.pointer.hover_pos().unwrap_or_default(),
                i.modifiers.shift,
                i.pointer.delta().x,
            )
        });
        if f_pressed && self.f_key.is_none() {
            self.f_key = Some((pos, shift, false));
        }
        if let Some((start, strength, moved)) = &mut self.f_key {
            if f_down && dx != 0.0 {
                *moved = true;
                let k = exp(f64::from(dx) * 0.01);
                if *strength {
                    self.brush.strength = (self.brush.strength * k).clamp(0.05, 8.0);
                } else if let Some(px) = &mut self.screen_radius {
                    *px = (*px * k).clamp(2.0, 2000.0);
                } else {
                    self.brush.radius *= k;
                }
            }
            let _ = start;
            if !f_down {
                if !*moved {
                    self.frame_all();
                }
                self.f_key = None;
            }
        }
    }

    fn tool_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Tool");
        for kind in ToolKind::ALL {
            let label = match kind {
                ToolKind::Grab => "Grab (G)",
                ToolKind::Rotate => "Rotate (R)",
                ToolKind::Scale => "Scale (S)",
                ToolKind::Pull => "Pull (P)",
            };
            ui.selectable_value(&mut self.brush.kind, kind, label);
        }
        ui.separator();
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.brush.ellipsoid, false, "Ball");
            ui.selectable_value(&mut self.brush.ellipsoid, true, "Ellipsoid");
        });
        if self.brush.ellipsoid {
            ui.add(egui::Slider::new(&mut self.brush.flatten, 0.2..=3.0).text("Flatten"));
        }
        let scale = self.session.display().bounds().map_or(1.0, |b| b.size().max_element().max(1e-9));
        match &mut self.screen_radius {
            Some(px) => {
                ui.add(egui::Slider::new(px, 4.0..=400.0).logarithmic(true).suffix(" px").text("Radius (F, [ ])"));
            }
            None => {
                let slider = egui::Slider::new(&mut self.brush.radius, scale * 0.01..=scale).logarithmic(true);
                ui.add(slider.text("Radius (F, [ ])"));
            }
        }
        let mut screen = self.screen_radius.is_some();
        if ui.checkbox(&mut screen, "Radius in screen pixels").changed() {
            self.screen_radius = screen.then_some(40.0);
        }
        ui.add(egui::Slider::new(&mut self.brush.strength, 0.1..=4.0).logarithmic(true).text("Strength λ (Shift-F)"));
        ui.horizontal(|ui| {
            ui.label("Mirror");
            ui.checkbox(&mut self.brush.mirror[0], "Mirror X");
            ui.checkbox(&mut self.brush.mirror[1], "Mirror Y");
            ui.checkbox(&mut self.brush.mirror[2], "Mirror Z");
        });
        ui.separator();
        ui.heading("Surface");
        let modeling = !self.session.entries().is_empty();
        ui.add_enabled_ui(!modeling, |ui| {
            let on = self.session.adaptive().is_some();
            let mut adaptive = on;
            ui.checkbox(&mut adaptive, "Adaptive surface");
            let mut detail = self.detail;
            ui.add(egui::Slider::new(&mut detail, 0.3..=3.0).logarithmic(true).text("Detail L_max"));
            if adaptive != on || (detail - self.detail).abs() > 1e-12 {
                self.adaptive = adaptive;
                self.detail = detail;
                self.restart_surface();
            }
        })
        .response
        .on_disabled_hover_text("Fixed once modeling starts: a session is one recipe with one [adaptive] table.");
        ui.separator();
        ui.heading("New");
        ui.add(egui::Slider::new(&mut self.level, 1..=7).text("Icosphere level"));
        if ui.button("New sphere").clicked() {
            self.new_sphere();
        }
        ui.separator();
        let (u, r) = self.session.history();
        ui.horizontal(|ui| {
            if ui.add_enabled(u > 0, egui::Button::new("Undo")).clicked() {
                self.undo();
            }
            if ui.add_enabled(r > 0, egui::Button::new("Redo")).clicked() {
                self.redo();
            }
        });
        ui.label(format!("history: {u} undo, {r} redo, {:.1} MB", self.session.history_bytes() as f64 / 1e6));
    }

    /// A fresh session on the same start, with the adaptive switch and detail now set.
    fn restart_surface(&mut self) {
        let start = self.session.start().clone();
        let mesh = self.session.mesh().clone();
        let spec = self.adaptive.then(|| detail_spec(default_detail(&mesh) * self.detail));
        match Session::new(start, Path::new("."), spec) {
            Ok(s) => self.session = s,
            Err(e) => {
                self.error = Some(e.to_string());
                self.adaptive = self.session.adaptive().is_some();
            }
        }
    }

    fn recipe_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Recipe");
        ui.label("Any recipe, applied to the current mesh (Apply), as one step of the history.");
        let problem = self.recipe_problem();
        let label = ui.label("Recipe TOML").id;
        egui::ScrollArea::vertical().max_height(ui.available_height() - 90.0).show(ui, |ui| {
            let edit = egui::TextEdit::multiline(&mut self.recipe_text)
                .code_editor()
                .desired_width(f32::INFINITY)
                .desired_rows(20);
            ui.add(edit).labelled_by(label);
        });
        match &problem {
            Some(p) => {
                ui.colored_label(Color32::from_rgb(240, 110, 100), p).on_hover_text("the recipe's problem");
            }
            None => {
                ui.colored_label(Color32::from_rgb(120, 200, 120), "valid recipe");
            }
        }
        if ui.add_enabled(problem.is_none(), egui::Button::new("Apply recipe")).clicked() {
            self.apply_recipe_text();
        }
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let [vertices, faces] = self.session.display().counts();
            ui.label(format!("vertices {vertices}"));
            ui.label(format!("faces {faces}"));
            ui.label(format!("volume {:.3} %", 100.0 * self.session.relative_volume()));
            ui.label(format!("frame {:.1} ms", self.frame_ms));
            if let Some(u) = self.uploads() {
                ui.label(format!("sent {:.1} KiB", u.last as f64 / 1024.0))
                    .on_hover_text("what the last frame that changed the mesh sent the GPU");
            }
            ui.label(format!("gestures {}", self.session.entries().len()));
            if self.session.unsaved() {
                ui.label("unsaved");
            }
            if let Some(e) = &self.error {
                ui.colored_label(Color32::from_rgb(240, 110, 100), format!("error: {e}"));
            } else if !self.message.is_empty() {
                ui.label(&self.message);
            }
        });
    }

    fn menu(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open…").clicked() {
                    self.ask_open();
                }
                if ui.button("Save session").clicked() {
                    self.ask_save(false);
                }
                #[cfg(not(target_arch = "wasm32"))]
                {
                    if ui.button("Save session as…").clicked() {
                        self.ask_save(true);
                    }
                    if ui.button("Export mesh…").clicked() {
                        self.ask_export(spacewarp_mesh::io::Format::Obj);
                    }
                    if ui.button("Quit").clicked() {
                        ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                    }
                }
                #[cfg(target_arch = "wasm32")]
                ui.menu_button("Export mesh", |ui| {
                    use spacewarp_mesh::io::Format;
                    for (format, label) in
                        [(Format::Obj, "OBJ"), (Format::Ply, "PLY"), (Format::Stl, "STL"), (Format::Glb, "glTF (.glb)")]
                    {
                        if ui.button(label).clicked() {
                            self.ask_export(format);
                        }
                    }
                });
            });
            ui.menu_button("View", |ui| {
                ui.checkbox(&mut self.wireframe, "Wireframe (W)");
                ui.checkbox(&mut self.camera.ortho, "Orthographic (O)");
                ui.checkbox(&mut self.grid, "Grid and axes");
                if ui.button("Frame all (F)").clicked() {
                    self.frame_all();
                }
            });
            ui.toggle_value(&mut self.recipe_panel, "Recipe panel");
        });
    }

    fn viewport(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame) {
        let size = ui.available_size().max(Vec2::splat(16.0));
        let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
        self.view_rect = rect;
        response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Canvas, true, "Viewport"));
        let vsize = DVec2::new(f64::from(rect.width()), f64::from(rect.height()));
        let local = |p: Pos2| DVec2::new(f64::from(p.x - rect.min.x), f64::from(p.y - rect.min.y));
        let (modifiers, zoom, pointer, wheels) = ui.input(|i| {
            let wheels: Vec<(bool, Vec2)> = i
                .events
                .iter()
                .filter_map(|e| match e {
                    egui::Event::MouseWheel { unit, delta, modifiers, source, .. }
                        if !modifiers.ctrl && !modifiers.command =>
                    {
                        // Fingers on a trackpad (or, when the platform does not say, scrolling by points).
                        let fingers = match source {
                            egui::MouseWheelSource::Trackpad | egui::MouseWheelSource::Momentum => true,
                            egui::MouseWheelSource::Wheel => false,
                            egui::MouseWheelSource::Unknown => *unit == egui::MouseWheelUnit::Point,
                        };
                        let points = match unit {
                            egui::MouseWheelUnit::Point => 1.0,
                            egui::MouseWheelUnit::Line => 40.0,
                            egui::MouseWheelUnit::Page => 400.0,
                        };
                        Some((fingers, *delta * points))
                    }
                    _ => None,
                })
                .collect();
            (i.modifiers, i.zoom_delta(), i.pointer.clone(), wheels)
        });
        if response.contains_pointer() {
            // A mouse wheel zooms; a trackpad's two fingers orbit (with Shift, pan);
            // a pinch or Ctrl-wheel zooms.
            for (fingers, delta) in wheels {
                let d = DVec2::new(f64::from(delta.x), f64::from(delta.y));
                match fingers {
                    true if modifiers.shift => self.camera.pan(-d, vsize.y),
                    true => self.camera.orbit(-d),
                    false => self.camera.zoom(exp(d.y * 0.0025)),
                }
            }
            if zoom != 1.0 {
                self.camera.zoom(f64::from(zoom));
            }
        }
        let hover_pos = pointer.hover_pos().filter(|p| rect.contains(*p));
        self.hover = match (self.drag, hover_pos) {
            // During a drag the tool is where the session has it: no pick.
            (Drag::None, Some(p)) => pick(self.session.mesh(), &self.camera.ray(local(p), vsize)),
            _ => None,
        };
        if let (Some(px), Some(h), false) = (self.screen_radius, self.hover, self.session.dragging()) {
            self.brush.radius = px * self.camera.world_per_pixel(h.point, vsize.y);
        }
        if response.drag_started() {
            let press = pointer.press_origin().unwrap_or(rect.center());
            let primary = pointer.button_down(egui::PointerButton::Primary);
            let middle = pointer.button_down(egui::PointerButton::Middle);
            let hit = pick(self.session.mesh(), &self.camera.ray(local(press), vsize));
            self.drag = if middle || (!primary && modifiers.shift) {
                Drag::Pan
            } else if primary {
                if let (Some(px), Some(h)) = (self.screen_radius, hit) {
                    self.brush.radius = px * self.camera.world_per_pixel(h.point, vsize.y);
                }
                match hit {
                    Some(h) if !modifiers.alt => match self.session.begin(&self.brush, h.point) {
                        Ok(()) => Drag::Tool { last: press, normal: h.normal },
                        Err(e) => {
                            self.error = Some(e.to_string());
                            Drag::None
                        }
                    },
                    _ => Drag::Orbit,
                }
            } else {
                Drag::Orbit
            };
        }
        if response.dragged() {
            let delta = response.drag_delta();
            match self.drag {
                Drag::Orbit => self.camera.orbit(DVec2::new(f64::from(delta.x), f64::from(delta.y))),
                Drag::Pan => self.camera.pan(DVec2::new(f64::from(delta.x), f64::from(delta.y)), vsize.y),
                Drag::Tool { last, normal } => {
                    if let Some(now) = pointer.interact_pos() {
                        let d = now - last;
                        if d != Vec2::ZERO {
                            let motion = self.motion(d, normal, modifiers, vsize.y);
                            if let Err(e) = self.session.drag(&self.brush, motion) {
                                self.error = Some(e.to_string());
                            }
                            self.drag = Drag::Tool { last: now, normal };
                        }
                    }
                }
                Drag::None => {}
            }
        }
        if response.drag_stopped() {
            if let Drag::Tool { .. } = self.drag {
                self.session.end();
                self.autosave();
            }
            self.drag = Drag::None;
        }
        // Draw.
        let painter = ui.painter_at(rect);
        match (&mut self.gpu, frame.wgpu_render_state()) {
            (Some(gpu), Some(rs)) => {
                gpu.sync(rs, self.session.display_mut(), self.wireframe);
                let ppp = ui.ctx().pixels_per_point();
                let px = [(rect.width() * ppp).round() as u32, (rect.height() * ppp).round() as u32];
                let bounds = self.session.display().bounds();
                let half = bounds.map_or(2.0, |b| (b.size().max_element() * 1.5).max(0.5));
                let z = bounds.map_or(0.0, |b| b.min().z);
                let lines = grid_and_axes(half, 12, z, self.grid, self.grid);
                let scene = Scene {
                    view_proj: self.camera.view_proj(vsize.x / vsize.y),
                    eye: if self.camera.ortho { -self.camera.forward() } else { self.camera.eye() },
                    ortho: self.camera.ortho,
                    wireframe: self.wireframe,
                    lines: &lines,
                };
                let id = gpu.render(rs, px, &scene);
                painter.image(id, rect, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
            }
            (gpu, _) => {
                // Nothing draws it: what changed need not be kept for a GPU
                // (one that comes back gets everything).
                let _ = self.session.display_mut().take_dirty();
                if let Some(gpu) = gpu {
                    gpu.forget_geometry();
                }
                painter.rect_filled(rect, 0.0, Color32::from_rgb(41, 43, 48));
                painter.text(
                    rect.center_top() + Vec2::new(0.0, 12.0),
                    egui::Align2::CENTER_TOP,
                    "no GPU renderer: the surface is not drawn",
                    egui::FontId::proportional(13.0),
                    Color32::GRAY,
                );
            }
        }
        self.overlays(&painter, rect, vsize);
    }

    /// The frame's motion of the tool for a mouse motion `d` (points).
    fn motion(&self, d: Vec2, normal: DVec3, modifiers: Modifiers, height: f64) -> FrameMotion {
        let center = self.session.tool_center().unwrap_or(self.camera.target);
        let s = self.camera.world_per_pixel(center, height);
        let (right, up) = self.camera.right_up();
        let (dx, dy) = (f64::from(d.x), f64::from(d.y));
        match self.brush.kind {
            ToolKind::Grab | ToolKind::Pull => {
                if modifiers.ctrl && self.brush.kind == ToolKind::Grab {
                    FrameMotion::Translate(normal * (-dy * s))
                } else {
                    FrameMotion::Translate((right * dx - up * dy) * s)
                }
            }
            ToolKind::Rotate => FrameMotion::Rotate { axis: -self.camera.forward(), angle_deg: -dx * 0.5 },
            ToolKind::Scale => {
                let k = exp(-dy * 0.004);
                FrameMotion::Scale(if modifiers.ctrl { 1.0 / k } else { k })
            }
        }
    }

    fn overlays(&self, painter: &egui::Painter, rect: Rect, vsize: DVec2) {
        let to_screen = |p: DVec3| {
            self.camera.project(p, vsize).map(|q| Pos2::new(rect.min.x + q.x as f32, rect.min.y + q.y as f32))
        };
        // The tool where the cursor meets the surface (or where the drag has it), and its mirror images.
        let center = self.session.tool_center().or(self.hover.map(|h| h.point));
        if let Some(c) = center {
            let (right, _) = self.camera.right_up();
            let color = Color32::from_rgb(255, 220, 90);
            for (i, img) in self.brush.images(c).into_iter().enumerate() {
                if let (Some(a), Some(b)) = (to_screen(img), to_screen(img + right * self.brush.radius)) {
                    let r = (b - a).length();
                    let stroke = Stroke::new(if i == 0 { 2.0 } else { 1.0 }, color);
                    painter.circle_stroke(a, r, stroke);
                    painter.circle_stroke(
                        a,
                        r * (1.0 + self.brush.strength as f32),
                        Stroke::new(1.0, color.gamma_multiply(0.4)),
                    );
                }
            }
        }
        // The mirror planes.
        if let Some(b) = self.session.display().bounds() {
            let (lo, hi) = (b.min() - b.size() * 0.1, b.max() + b.size() * 0.1);
            for axis in 0..3 {
                if !self.brush.mirror[axis] {
                    continue;
                }
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let corner = |a: f64, c: f64| {
                    let mut p = DVec3::ZERO;
                    p[u] = a;
                    p[v] = c;
                    to_screen(p)
                };
                let pts: Option<Vec<Pos2>> =
                    [corner(lo[u], lo[v]), corner(hi[u], lo[v]), corner(hi[u], hi[v]), corner(lo[u], hi[v])]
                        .into_iter()
                        .collect();
                if let Some(pts) = pts {
                    let color = [
                        Color32::from_rgb(230, 80, 80),
                        Color32::from_rgb(80, 200, 80),
                        Color32::from_rgb(90, 120, 255),
                    ][axis];
                    painter.add(egui::Shape::convex_polygon(
                        pts.clone(),
                        color.gamma_multiply(0.12),
                        Stroke::new(1.0, color),
                    ));
                }
            }
        }
        // The recipe panel's handles, from the library.
        if self.recipe_panel {
            if let Ok(r) = self.parsed_recipe() {
                for h in r.handles() {
                    for [a, b] in h.segments() {
                        if let (Some(a), Some(b)) = (to_screen(a), to_screen(b)) {
                            painter.line_segment([a, b], Stroke::new(1.5, Color32::from_rgb(120, 220, 255)));
                        }
                    }
                }
            }
        }
    }

    fn dialogs(&mut self, ctx: &egui::Context) {
        match self.dialog.clone() {
            Dialog::None => {}
            Dialog::Restore { path, gestures } => {
                egui::Window::new("Restore unsaved work?").collapsible(false).resizable(false).show(ctx, |ui| {
                    ui.label(format!(
                        "The last session ended without saving; its recovery file has {gestures} entries:\n{}",
                        path.display()
                    ));
                    ui.horizontal(|ui| {
                        if ui.button("Restore").clicked() {
                            self.restore(&path);
                        }
                        if ui.button("Discard").clicked() {
                            self.clear_recovery();
                            self.dialog = Dialog::None;
                        }
                    });
                });
            }
            Dialog::Quit => {
                egui::Window::new("Quit with unsaved work?").collapsible(false).resizable(false).show(ctx, |ui| {
                    ui.label("The session has gestures that are not saved.");
                    ui.horizontal(|ui| {
                        if ui.button("Save and quit").clicked() {
                            match self.session_path.clone() {
                                Some(p) => {
                                    self.save_session(&p);
                                    if self.error.is_none() {
                                        self.quit_ok = true;
                                    }
                                }
                                None => self.ask_save(true),
                            }
                            self.dialog = Dialog::None;
                        }
                        if ui.button("Quit without saving").clicked() {
                            self.quit_ok = true;
                            self.dialog = Dialog::None;
                        }
                        if ui.button("Cancel").clicked() {
                            self.dialog = Dialog::None;
                        }
                    });
                });
                if self.quit_ok {
                    self.clear_recovery();
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
        }
        if let Some(browser) = &mut self.files {
            if let Some((purpose, path)) = browser.show(ctx) {
                self.files = None;
                if let Some(path) = path {
                    match purpose {
                        Purpose::Open => self.open(&path),
                        Purpose::SaveSession => self.save_session(&path),
                        Purpose::Export => self.export(&path),
                    }
                }
            }
        }
    }

    /// Opens a file dropped on the window.
    #[cfg(not(target_arch = "wasm32"))]
    fn dropped(&mut self, f: std::sync::Arc<dyn egui::DroppedFile>) {
        let path = f.path().to_path_buf();
        if path.is_file() {
            self.open(&path);
            return;
        }
        match f.bytes() {
            Ok(bytes) => self.open_bytes(&path.to_string_lossy(), &bytes),
            Err(e) => self.error = Some(format!("{}: {e}", path.display())),
        }
    }

    /// Files dropped in the browser arrive asynchronously: they are read
    /// into the page's inbox, which the next frames open.
    #[cfg(target_arch = "wasm32")]
    fn dropped(&mut self, f: std::sync::Arc<dyn egui::DroppedFile>) {
        self.message = format!("{}: reading…", f.path().display());
        crate::web::read_dropped(f);
    }

    /// Opens the files the page has read, and runs the commands its scripts sent.
    #[cfg(target_arch = "wasm32")]
    fn web_inbox(&mut self) {
        use spacewarp_mesh::io::Format;
        for (name, bytes) in crate::web::take_inbox() {
            match bytes {
                Ok(bytes) => self.open_bytes(&name, &bytes),
                Err(e) => self.error = Some(e),
            }
        }
        for command in crate::web::take_commands() {
            let (verb, arg) = command.split_once(':').unwrap_or((command.as_str(), ""));
            match verb {
                "save" => self.ask_save(false),
                "undo" => self.undo(),
                "redo" => self.redo(),
                "frame" => self.frame_all(),
                "new" => {
                    if let Ok(level) = arg.parse::<u32>() {
                        self.level = level.clamp(1, 7);
                    }
                    self.new_sphere();
                }
                "adaptive" => self.adaptive = arg != "off",
                "recipe" => {
                    self.recipe_text = arg.to_string();
                    self.recipe_dir = PathBuf::from(".");
                    self.apply_recipe_text();
                }
                "export" => match Format::from_path(Path::new(&format!("m.{arg}"))) {
                    Some(format) => self.ask_export(format),
                    None => self.error = Some(format!("export:{arg}: unknown mesh format")),
                },
                _ => {
                    self.error =
                        Some(format!("unknown command {verb:?} (save, undo, redo, frame, adaptive:on|off, new[:LEVEL], recipe:TEXT, export:EXT)"));
                }
            }
        }
    }

    /// The orbit benchmark: turn the camera every frame; after the frames,
    /// print the rate and close.
    fn orbit_bench(&mut self, ctx: &egui::Context) {
        let Some((total, done, start)) = &mut self.orbit else { return };
        // The first frames open the window and upload the mesh: time from the third.
        if *done == 2 {
            *start = Some(web_time::Instant::now());
        }
        *done += 1;
        self.camera.orbit(DVec2::new(6.0, 0.0));
        if *done >= *total + 2 {
            let secs = start.map_or(0.0, |s| s.elapsed().as_secs_f64());
            let m = self.session.mesh();
            println!(
                "{{\"frames\": {total}, \"seconds\": {secs:.3}, \"fps\": {:.1}, \"vertices\": {}, \"faces\": {}, \"gpu\": {}}}",
                f64::from(*total) / secs.max(1e-9),
                m.vertex_count(),
                m.faces().len(),
                self.gpu.is_some()
            );
            self.orbit = None;
            self.quit_ok = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        } else {
            ctx.request_repaint();
        }
    }

    /// What the viewport sent the GPU of the mesh (`None` without a GPU renderer).
    #[must_use]
    pub fn uploads(&self) -> Option<crate::viewport::Uploads> {
        self.gpu.as_ref().map(Gpu::uploads)
    }

    /// Whether quitting now would lose work (the window then asks first).
    #[must_use]
    pub fn asking_to_quit(&self) -> bool {
        self.dialog == Dialog::Quit
    }

    /// Whether the start asked to restore a recovery file.
    #[must_use]
    pub fn offers_restore(&self) -> bool {
        matches!(self.dialog, Dialog::Restore { .. })
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = web_time::Instant::now();
        let ctx = &ui.ctx().clone();
        // Quitting with unsaved work asks first.
        if ctx.input(|i| i.viewport().close_requested()) && self.session.unsaved() && !self.quit_ok {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.dialog = Dialog::Quit;
        }
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            self.dropped(f);
        }
        #[cfg(target_arch = "wasm32")]
        self.web_inbox();
        self.keys(ctx);
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        egui::Panel::bottom("status").show(ui, |ui| self.status_bar(ui));
        egui::Panel::left("tools").resizable(false).default_size(230.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.tool_panel(ui));
        });
        if self.recipe_panel {
            egui::Panel::right("recipe").default_size(360.0).show(ui, |ui| self.recipe_panel(ui));
        }
        egui::CentralPanel::no_frame().show(ui, |ui| self.viewport(ui, frame));
        self.dialogs(ctx);
        if self.session.dragging() || self.f_key.is_some() {
            ctx.request_repaint();
        }
        self.orbit_bench(ctx);
        let title = format!(
            "spacewarp-modeler — {}{}",
            self.session_path.as_deref().and_then(Path::file_name).map_or("untitled".into(), |n| n.to_string_lossy()),
            if self.session.unsaved() { " *" } else { "" }
        );
        if self.title != title {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.title = title;
        }
        self.frame_ms = t0.elapsed().as_secs_f64() * 1e3;
        #[cfg(target_arch = "wasm32")]
        crate::web::publish(self, self.frame_ms);
    }

    fn on_exit(&mut self) {
        // A clean exit with nothing unsaved leaves no recovery file behind.
        if !self.session.unsaved() || self.quit_ok {
            self.clear_recovery();
        }
    }
}

fn is_session(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

fn open(path: &Path, adaptive: bool) -> Result<Session, String> {
    if is_session(path) {
        Session::open_session(path).map_err(|e| e.to_string())
    } else {
        Session::open_mesh(path, adaptive).map_err(|e| e.to_string())
    }
}

fn sphere(level: u32, adaptive: bool, detail: f64) -> Session {
    let level = level.clamp(1, 7);
    // Levels 1–7 on a unit sphere build; a detail out of range falls back to the default.
    match Session::sphere_detail(level, adaptive.then_some(detail)) {
        Ok(s) => s,
        Err(_) => match Session::sphere_detail(level, adaptive.then_some(1.0)) {
            Ok(s) => s,
            Err(_) => Session::plain_sphere(level),
        },
    }
}

/// The recipe panel's first text: a twist, to show what a recipe looks like.
pub const EXAMPLE_RECIPE: &str = r#"# Any recipe: edit it, then Apply recipe.
[[deform]]
kind = "twist"
axis = "z"
range = [-1.0, 1.0]
angle_deg = 60.0
"#;
