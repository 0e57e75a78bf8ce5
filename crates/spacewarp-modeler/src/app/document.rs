//! The document: the session and its files — open, save, export, autosave
//! and recovery, undo and redo, a recipe applied — and the new sphere.

use super::*;
#[cfg(not(target_arch = "wasm32"))]
use crate::files::{FileBrowser, Purpose};
use crate::session::{default_detail, detail_spec};
use spacewarp::recipe::Recipe;

/// The session being modeled and the files it belongs to.
pub struct Document {
    /// The session being modeled.
    pub session: Session,
    /// The session's file, once saved or opened.
    pub path: Option<PathBuf>,
    /// Where the session is autosaved after every gesture (None: nowhere).
    pub recovery: Option<PathBuf>,
    /// Counts the sessions replaced (a file opened, a new sphere).
    pub generation: u64,
}

impl App {
    /// Replaces the session (after a file was opened or a sphere made).
    pub(super) fn replace(&mut self, session: Session, path: Option<PathBuf>) {
        self.doc.session = session;
        self.doc.generation += 1;
        self.doc.path = path;
        self.status.error = None;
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
        match open(path, self.settings.adaptive) {
            Ok(s) => {
                let how = if s.opened_from_checkpoint() { " (from its checkpoint)" } else { "" };
                self.status.message = format!("opened {}{how}", path.display());
                self.replace(s, is_session(path).then(|| path.to_path_buf()));
            }
            Err(e) => self.status.error = Some(e),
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
        match result.and_then(|mesh| Session::from_mesh(mesh, file, self.settings.adaptive).map_err(|e| e.to_string()))
        {
            Ok(s) => self.replace(s, None),
            Err(e) => self.status.error = Some(e),
        }
    }

    /// Opens a session or a recipe given as bytes: a recipe without `[start]`
    /// goes to the recipe panel; a session's start mesh file, if it names
    /// one, is read relative to the working folder.
    pub(super) fn open_text(&mut self, name: &str, bytes: &[u8]) {
        let text = match std::str::from_utf8(bytes) {
            Ok(t) => t,
            Err(e) => {
                self.status.error = Some(format!("{name}: not UTF-8 text: {e}"));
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
                self.status.message = format!("opened {name}");
                self.replace(s, Some(PathBuf::from(name)));
            }
            Err(e) => self.status.error = Some(e.to_string()),
        }
    }

    /// Asks for a mesh, session or recipe to open: the file browser, or in
    /// a web page the browser's file chooser.
    pub fn ask_open(&mut self) {
        #[cfg(not(target_arch = "wasm32"))]
        {
            self.dialogs.files = Some(FileBrowser::new(Purpose::Open, self.doc.path.as_deref()));
        }
        #[cfg(target_arch = "wasm32")]
        crate::web::pick_file();
    }

    /// Saves the session: to its file (asking for one first if it has none,
    /// or `as_new`); in a web page, as a download.
    pub fn ask_save(&mut self, as_new: bool) {
        #[cfg(not(target_arch = "wasm32"))]
        match self.doc.path.clone() {
            Some(p) if !as_new => self.save_session(&p),
            _ => self.dialogs.files = Some(FileBrowser::new(Purpose::SaveSession, self.doc.path.as_deref())),
        }
        #[cfg(target_arch = "wasm32")]
        {
            let _ = as_new;
            let name = self
                .doc
                .path
                .as_deref()
                .and_then(Path::file_name)
                .map_or_else(|| "session.toml".to_string(), |n| n.to_string_lossy().into_owned());
            let sent = self
                .doc
                .session
                .to_toml(None)
                .map_err(|e| e.to_string())
                .and_then(|text| crate::web::download(&name, text.as_bytes(), "application/toml"));
            match sent {
                Ok(()) => {
                    self.doc.session.mark_saved();
                    self.status.message = format!("downloaded {name}");
                }
                Err(e) => self.status.error = Some(e),
            }
        }
    }

    /// Exports the mesh: asks for a file (whose extension names the
    /// format); in a web page, downloads it in `format`.
    pub fn ask_export(&mut self, format: spacewarp_mesh::io::Format) {
        #[cfg(not(target_arch = "wasm32"))]
        {
            let _ = format;
            self.dialogs.files = Some(FileBrowser::new(Purpose::Export, None));
        }
        #[cfg(target_arch = "wasm32")]
        {
            let stem = self
                .doc
                .path
                .as_deref()
                .and_then(Path::file_stem)
                .map_or_else(|| "mesh".to_string(), |n| n.to_string_lossy().into_owned());
            let name = format!("{stem}.{}", format.extension());
            let sent = spacewarp_mesh::io::to_bytes(self.doc.session.mesh(), format, Default::default())
                .and_then(|bytes| crate::web::download(&name, &bytes, "application/octet-stream"));
            match sent {
                Ok(()) => self.status.message = format!("downloaded {name}"),
                Err(e) => self.status.error = Some(e),
            }
        }
    }

    /// A new sphere session at the current level, detail and adaptive switch.
    pub fn new_sphere(&mut self) {
        let s = sphere(self.settings.level, self.settings.adaptive, self.settings.detail);
        self.replace(s, None);
    }

    /// Saves the session to `path`.
    pub fn save_session(&mut self, path: &Path) {
        match self.doc.session.save(path) {
            Ok(()) => {
                self.doc.path = Some(path.to_path_buf());
                self.status.message = format!("saved {}", path.display());
            }
            Err(e) => self.status.error = Some(e.to_string()),
        }
    }

    /// Writes the mesh to `path`.
    pub fn export(&mut self, path: &Path) {
        match self.doc.session.export(path) {
            Ok(()) => self.status.message = format!("wrote {}", path.display()),
            Err(e) => self.status.error = Some(e.to_string()),
        }
    }

    /// Applies the recipe panel's text to the mesh.
    pub fn apply_recipe_text(&mut self) {
        match self.parsed_recipe().and_then(|r| self.doc.session.apply_recipe(&r).map_err(|e| e.to_string())) {
            Ok(()) => {
                self.status.error = None;
                self.status.message = "recipe applied".into();
                self.autosave();
            }
            Err(e) => self.status.error = Some(format!("recipe: {e}")),
        }
    }

    /// Loads a recipe file into the recipe panel (its files are named relative to it).
    pub fn load_recipe(&mut self, path: &Path) {
        match std::fs::read_to_string(path) {
            Ok(text) => {
                let dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
                self.show_recipe(text, dir, &path.display().to_string());
            }
            Err(e) => self.status.error = Some(format!("{}: cannot read: {e}", path.display())),
        }
    }

    /// Puts a recipe's text in the recipe panel (its files named relative to `dir`).
    pub(super) fn show_recipe(&mut self, text: String, dir: PathBuf, name: &str) {
        self.recipe.text = text;
        self.recipe.dir = dir;
        self.settings.recipe_panel = true;
        self.status.message = format!("{name}: in the recipe panel; Apply recipe applies it");
    }

    /// Undoes the last step.
    pub fn undo(&mut self) {
        if self.doc.session.undo() {
            self.autosave();
        }
    }

    /// Redoes the last undone step.
    pub fn redo(&mut self) {
        if self.doc.session.redo() {
            self.autosave();
        }
    }

    pub(super) fn autosave(&mut self) {
        if let Some(path) = &self.doc.recovery {
            if let Err(e) = self.doc.session.autosave(path) {
                self.status.error = Some(format!("autosave: {e}"));
            }
        }
    }

    /// Removes the recovery file (the work is saved or knowingly dropped).
    pub fn clear_recovery(&mut self) {
        if let Some(path) = &self.doc.recovery {
            crate::store::remove(path);
        }
    }

    /// Restores the session from the recovery file.
    pub fn restore(&mut self, path: &Path) {
        let text = crate::store::read(path).unwrap_or_default();
        let dir = path.parent().unwrap_or(Path::new("."));
        match Session::open_session_text(&text, &path.display().to_string(), dir) {
            Ok(mut s) => {
                s.mark_unsaved();
                self.replace(s, None);
                self.status.message = "restored the unsaved session".into();
            }
            Err(e) => self.status.error = Some(format!("cannot restore: {e}")),
        }
        self.dialogs.asking = Dialog::None;
    }

    /// A fresh session on the same start, with the adaptive switch and detail now set.
    pub(super) fn restart_surface(&mut self) {
        let start = self.doc.session.start().clone();
        let mesh = self.doc.session.mesh().clone();
        let spec = self.settings.adaptive.then(|| detail_spec(default_detail(&mesh) * self.settings.detail));
        match Session::new(start, Path::new("."), spec) {
            Ok(s) => self.doc.session = s,
            Err(e) => {
                self.status.error = Some(e.to_string());
                self.settings.adaptive = self.doc.session.adaptive().is_some();
            }
        }
    }
}

pub(super) fn is_session(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

pub(super) fn open(path: &Path, adaptive: bool) -> Result<Session, String> {
    if is_session(path) {
        Session::open_session(path).map_err(|e| e.to_string())
    } else {
        Session::open_mesh(path, adaptive).map_err(|e| e.to_string())
    }
}

pub(super) fn sphere(level: u32, adaptive: bool, detail: f64) -> Session {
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
