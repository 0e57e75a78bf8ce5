//! The questions the window asks before going on (restore unsaved work,
//! quit with unsaved work) and the file browser.

use super::*;
use crate::files::{FileBrowser, Purpose};
use spacewarp::recipe::Recipe;

/// A question the window asks before going on.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) enum Dialog {
    #[default]
    None,
    /// A recovery file was found at start.
    Restore { path: PathBuf, gestures: usize },
    /// Quitting with unsaved work.
    Quit,
}

/// The dialogs open.
#[derive(Default)]
pub(super) struct Dialogs {
    /// The question asked.
    pub(super) asking: Dialog,
    /// The file browser, while it is open.
    pub(super) files: Option<FileBrowser>,
    /// Quitting was confirmed (or nothing is unsaved).
    pub(super) quit_ok: bool,
}

impl Dialogs {
    /// At start: the question whether to restore the recovery file, if one
    /// holds a session.
    pub(super) fn at_start(recovery: Option<&Path>) -> Self {
        let mut asking = Dialog::None;
        if let Some(path) = recovery {
            if let Some(text) = crate::store::read(path) {
                if let Ok(r) = Recipe::from_toml(&text) {
                    asking = Dialog::Restore { path: path.to_path_buf(), gestures: r.deform.len() };
                }
            }
        }
        Self { asking, files: None, quit_ok: false }
    }
}

impl App {
    /// Answers the question to restore unsaved work: restore it, or discard it.
    pub fn answer_restore(&mut self, restore: bool) {
        let Dialog::Restore { path, .. } = self.dialogs.asking.clone() else { return };
        if restore {
            self.restore(&path);
        } else {
            self.clear_recovery();
            self.dialogs.asking = Dialog::None;
        }
    }

    pub(super) fn dialogs(&mut self, ctx: &egui::Context) {
        match self.dialogs.asking.clone() {
            Dialog::None => {}
            Dialog::Restore { path, gestures } => {
                egui::Window::new("Restore unsaved work?").collapsible(false).resizable(false).show(ctx, |ui| {
                    #[cfg(not(target_arch = "wasm32"))]
                    ui.label(format!(
                        "The last session ended without saving; its recovery file has {gestures} entries:\n{}",
                        path.display()
                    ));
                    #[cfg(target_arch = "wasm32")]
                    ui.label(format!(
                        "The last visit ended without saving; the page kept its session of {gestures} entries."
                    ));
                    ui.horizontal(|ui| {
                        if ui.button("Restore").clicked() {
                            self.restore(&path);
                        }
                        if ui.button("Discard").clicked() {
                            self.answer_restore(false);
                        }
                    });
                });
            }
            Dialog::Quit => {
                egui::Window::new("Quit with unsaved work?").collapsible(false).resizable(false).show(ctx, |ui| {
                    ui.label("The session has gestures that are not saved.");
                    ui.horizontal(|ui| {
                        if ui.button("Save and quit").clicked() {
                            match self.doc.path.clone() {
                                Some(p) => {
                                    self.save_session(&p);
                                    if self.status.error.is_none() {
                                        self.dialogs.quit_ok = true;
                                    }
                                }
                                None => self.ask_save(true),
                            }
                            self.dialogs.asking = Dialog::None;
                        }
                        if ui.button("Quit without saving").clicked() {
                            self.dialogs.quit_ok = true;
                            self.dialogs.asking = Dialog::None;
                        }
                        if ui.button("Cancel").clicked() {
                            self.dialogs.asking = Dialog::None;
                        }
                    });
                });
                if self.dialogs.quit_ok {
                    self.clear_recovery();
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
        }
        if let Some(browser) = &mut self.dialogs.files {
            if let Some((purpose, path)) = browser.show(ctx) {
                self.dialogs.files = None;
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
}
