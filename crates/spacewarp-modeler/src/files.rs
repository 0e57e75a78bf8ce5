//! The in-app file browser (egui only: no GTK and no desktop portal), for
//! opening meshes and sessions, saving sessions and exporting meshes.

use eframe::egui;
use std::path::{Path, PathBuf};

/// What the chosen file is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// Open a mesh (.obj .ply .stl .off .glb) or a session (.toml).
    Open,
    /// Save the session as a recipe (.toml).
    SaveSession,
    /// Write the mesh (its extension picks the format).
    Export,
}

/// The browser's state.
#[derive(Clone, Debug)]
pub struct FileBrowser {
    purpose: Purpose,
    dir: PathBuf,
    name: String,
    entries: Vec<(String, bool)>,
    problem: Option<String>,
}

const MESH_EXTENSIONS: [&str; 7] = ["obj", "ply", "stl", "off", "glb", "xyz", "csv"];

impl FileBrowser {
    /// A browser in the folder of `near` (else the working folder).
    #[must_use]
    pub fn new(purpose: Purpose, near: Option<&Path>) -> Self {
        let dir = near
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .filter(|d| d.is_dir())
            .or_else(|| std::env::current_dir().ok())
            .unwrap_or_else(|| PathBuf::from("."));
        let name = match purpose {
            Purpose::Open => String::new(),
            Purpose::SaveSession => {
                near.and_then(Path::file_name).map_or("session.toml".into(), |n| n.to_string_lossy().into_owned())
            }
            Purpose::Export => "model.obj".into(),
        };
        let mut b = Self { purpose, dir, name, entries: Vec::new(), problem: None };
        b.list();
        b
    }

    fn list(&mut self) {
        self.entries.clear();
        match std::fs::read_dir(&self.dir) {
            Ok(rd) => {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().into_owned();
                    if name.starts_with('.') {
                        continue;
                    }
                    let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
                    let ext = Path::new(&name).extension().map(|x| x.to_string_lossy().to_ascii_lowercase());
                    let shown = is_dir || ext.as_deref().is_some_and(|x| x == "toml" || MESH_EXTENSIONS.contains(&x));
                    if shown {
                        self.entries.push((name, is_dir));
                    }
                }
                self.entries.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
                self.problem = None;
            }
            Err(e) => self.problem = Some(format!("{}: {e}", self.dir.display())),
        }
    }

    /// Draws the browser; returns the purpose and the chosen path (None:
    /// cancelled) once the user is done.
    pub fn show(&mut self, ctx: &egui::Context) -> Option<(Purpose, Option<PathBuf>)> {
        let mut done = None;
        let title = match self.purpose {
            Purpose::Open => "Open a mesh or a session",
            Purpose::SaveSession => "Save the session",
            Purpose::Export => "Export the mesh",
        };
        egui::Window::new(title).collapsible(false).default_width(420.0).show(ctx, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Up").clicked() {
                    if let Some(p) = self.dir.parent() {
                        self.dir = p.to_path_buf();
                        self.list();
                    }
                }
                ui.label(self.dir.display().to_string());
            });
            egui::ScrollArea::vertical().max_height(260.0).show(ui, |ui| {
                let mut go = None;
                for (name, is_dir) in &self.entries {
                    let label = if *is_dir { format!("{name}/") } else { name.clone() };
                    let r = ui.selectable_label(self.name == *name, label);
                    if r.clicked() {
                        if *is_dir {
                            go = Some(self.dir.join(name));
                        } else {
                            self.name.clone_from(name);
                        }
                    }
                    if r.double_clicked() && !*is_dir {
                        done = Some((self.purpose, Some(self.dir.join(name))));
                    }
                }
                if let Some(d) = go {
                    self.dir = d;
                    self.list();
                }
            });
            ui.horizontal(|ui| {
                let label = ui.label("File name");
                ui.text_edit_singleline(&mut self.name).labelled_by(label.id);
            });
            if let Some(p) = &self.problem {
                ui.colored_label(egui::Color32::from_rgb(240, 110, 100), p);
            }
            ui.horizontal(|ui| {
                let ok = match self.purpose {
                    Purpose::Open => "Open",
                    _ => "Save",
                };
                if ui.add_enabled(!self.name.is_empty(), egui::Button::new(ok)).clicked() {
                    let p = Path::new(&self.name);
                    let path = if p.is_absolute() { p.to_path_buf() } else { self.dir.join(p) };
                    done = Some((self.purpose, Some(path)));
                }
                if ui.button("Cancel").clicked() {
                    done = Some((self.purpose, None));
                }
            });
        });
        done
    }
}
