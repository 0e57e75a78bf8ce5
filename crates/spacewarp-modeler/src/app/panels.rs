//! The panels: the menu, the tool panel, the recipe panel and the status bar.

use super::*;
use crate::gesture::ToolKind;
use eframe::egui::Color32;
use spacewarp::recipe::Recipe;

/// The recipe panel's text and folder, and what they gave.
type RecipeCheck = (String, PathBuf, Result<Recipe, String>);

/// The recipe panel: any recipe, applied to the current mesh as one step.
#[derive(Debug)]
pub struct RecipePanel {
    /// The text.
    pub text: String,
    /// The folder the text's files are named relative to.
    pub dir: PathBuf,
    cache: std::cell::RefCell<Option<RecipeCheck>>,
}

impl Default for RecipePanel {
    fn default() -> Self {
        Self { text: EXAMPLE_RECIPE.to_string(), dir: PathBuf::from("."), cache: std::cell::RefCell::new(None) }
    }
}

impl App {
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
        let mut cache = self.recipe.cache.borrow_mut();
        if let Some((text, dir, result)) = cache.as_ref() {
            if *text == self.recipe.text && *dir == self.recipe.dir {
                return result.clone();
            }
        }
        let result = spacewarp_mesh::run::recipe_from_text(&self.recipe.text, &self.recipe.dir)
            .and_then(|r| r.stages().map(|_| r).map_err(|e| e.to_string()));
        *cache = Some((self.recipe.text.clone(), self.recipe.dir.clone(), result.clone()));
        result
    }

    pub(super) fn menu(&mut self, ui: &mut egui::Ui) {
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
                ui.checkbox(&mut self.settings.wireframe, "Wireframe (W)");
                ui.checkbox(&mut self.camera.ortho, "Orthographic (O)");
                ui.checkbox(&mut self.settings.grid, "Grid and axes");
                if ui.button("Frame all (F)").clicked() {
                    self.frame_all();
                }
            });
            ui.toggle_value(&mut self.settings.recipe_panel, "Recipe panel");
            // Undo and redo stay in sight, however long the tool panel grows.
            ui.separator();
            let (u, r) = self.doc.session.history();
            if ui.add_enabled(u > 0, egui::Button::new("Undo")).clicked() {
                self.undo();
            }
            if ui.add_enabled(r > 0, egui::Button::new("Redo")).clicked() {
                self.redo();
            }
        });
    }

    pub(super) fn tool_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Tool");
        for kind in ToolKind::ALL {
            ui.selectable_value(&mut self.settings.brush.kind, kind, kind.label());
        }
        if self.settings.brush.kind == ToolKind::Pins {
            let n = self.settings.brush.pins.len();
            ui.label(format!(
                "{n} pins: click to pin (radius: the tool's), click a pin to remove it, drag a pin to move it"
            ));
            if ui.add_enabled(n > 0, egui::Button::new("Clear pins")).clicked() {
                self.settings.brush.pins.clear();
            }
        }
        if self.settings.brush.kind == ToolKind::Wires {
            let n = self.settings.brush.wire.points().len();
            ui.label(format!("wire of {n} points: Shift-drag on the surface draws one, a drag near it pulls it"));
            if ui.add_enabled(n > 0, egui::Button::new("Clear wire")).clicked() {
                self.settings.brush.wire.clear();
            }
        }
        if self.settings.brush.kind == ToolKind::Smooth {
            ui.label("drag to smooth: Laplacian steps flatten what the brush covers (the volume's drift shows below); Shift-drag takes Taubin's λ|μ steps, which take off fine noise and keep the volume; the strength sets each dab's");
        }
        // The mask applies to every tool: its controls show while there is one, or with the mask tool.
        let masked = !self.doc.session.mask().is_empty();
        if self.settings.brush.kind == ToolKind::Mask || masked {
            let n = self.doc.session.mask().len();
            if self.settings.brush.kind == ToolKind::Mask {
                ui.label(format!("mask of {n} dabs: drag paints it, Shift-drag erases; later gestures leave it be"));
            } else {
                ui.label(format!("mask of {n} dabs: later gestures leave it be"));
            }
            let grow = self.settings.brush.radius * 0.25;
            let mut edit = None;
            ui.horizontal(|ui| {
                if ui.add_enabled(masked, egui::Button::new("Invert")).clicked() {
                    edit = Some(crate::session::MaskEdit::Invert);
                }
                if ui.add_enabled(masked, egui::Button::new("Grow")).clicked() {
                    edit = Some(crate::session::MaskEdit::Grow(grow));
                }
                if ui.add_enabled(masked, egui::Button::new("Shrink")).clicked() {
                    edit = Some(crate::session::MaskEdit::Grow(-grow));
                }
                if ui.add_enabled(masked, egui::Button::new("Clear mask")).clicked() {
                    edit = Some(crate::session::MaskEdit::Clear);
                }
            });
            if let Some(edit) = edit {
                match self.doc.session.edit_mask(edit) {
                    Ok(_) => self.autosave(),
                    Err(e) => self.status.error = Some(e.to_string()),
                }
            }
        }
        if self.settings.brush.kind == ToolKind::Twister {
            match self.settings.brush.anchor {
                Some(_) => {
                    if ui.button("Unpin the anchor").clicked() {
                        self.settings.brush.anchor = None;
                    }
                }
                None => {
                    ui.label("Shift-click pins an anchor that stays still");
                }
            }
        }
        ui.separator();
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.settings.brush.ellipsoid, false, "Ball");
            ui.selectable_value(&mut self.settings.brush.ellipsoid, true, "Ellipsoid");
        });
        if self.settings.brush.ellipsoid {
            ui.add(egui::Slider::new(&mut self.settings.brush.flatten, 0.2..=3.0).text("Flatten"));
        }
        let scale = self.doc.session.display().bounds().map_or(1.0, |b| b.size().max_element().max(1e-9));
        match &mut self.settings.screen_radius {
            Some(px) => {
                ui.add(egui::Slider::new(px, 4.0..=400.0).logarithmic(true).suffix(" px").text("Radius (F, [ ])"));
            }
            None => {
                let slider = egui::Slider::new(&mut self.settings.brush.radius, scale * 0.01..=scale).logarithmic(true);
                ui.add(slider.text("Radius (F, [ ])"));
            }
        }
        let mut screen = self.settings.screen_radius.is_some();
        if ui.checkbox(&mut screen, "Radius in screen pixels").changed() {
            self.settings.screen_radius = screen.then_some(40.0);
        }
        ui.add(
            egui::Slider::new(&mut self.settings.brush.strength, 0.1..=4.0)
                .logarithmic(true)
                .text("Strength λ (Shift-F)"),
        );
        egui::ComboBox::from_label("Falloff")
            .selected_text(self.settings.brush.falloff.name())
            .show_ui(ui, |ui| {
                for p in spacewarp::tool::Profile::ALL {
                    ui.selectable_value(&mut self.settings.brush.falloff, p, p.name());
                }
            })
            .response
            .on_hover_text("how grab, rotate and scale fall off across λ beyond the tool: smooth (eq. 46), cos² (eq. 12), (1 − x²)² or (1 − x²)⁴ (eq. 7–9)");
        egui::ComboBox::from_label("Pen pressure")
            .selected_text(self.settings.pressure.name())
            .show_ui(ui, |ui| {
                for p in super::settings::Pressure::ALL {
                    ui.selectable_value(&mut self.settings.pressure, p, p.name());
                }
            })
            .response
            .on_hover_text("what a pen's pressure scales, where the device reports it");
        ui.horizontal(|ui| {
            ui.label("Mirror");
            ui.checkbox(&mut self.settings.brush.mirror[0], "Mirror X");
            ui.checkbox(&mut self.settings.brush.mirror[1], "Mirror Y");
            ui.checkbox(&mut self.settings.brush.mirror[2], "Mirror Z");
        });
        ui.separator();
        ui.heading("Shading");
        let shading = &mut self.settings.shading;
        egui::ComboBox::from_label("Material").selected_text(shading.material.name()).show_ui(ui, |ui| {
            for m in crate::viewport::Material::ALL {
                ui.selectable_value(&mut shading.material, m, m.name());
            }
        });
        ui.horizontal(|ui| {
            ui.checkbox(&mut shading.flat, "Flat");
            ui.checkbox(&mut shading.cavity, "Cavity").on_hover_text("darker in the hollows, lighter on the ridges");
        });
        ui.separator();
        ui.heading("Surface");
        let modeling = !self.doc.session.entries().is_empty();
        ui.add_enabled_ui(!modeling, |ui| {
            let on = self.doc.session.adaptive().is_some();
            let mut adaptive = on;
            ui.checkbox(&mut adaptive, "Adaptive surface");
            let mut detail = self.settings.detail;
            ui.add(egui::Slider::new(&mut detail, 0.3..=3.0).logarithmic(true).text("Detail L_max"));
            if adaptive != on || (detail - self.settings.detail).abs() > 1e-12 {
                self.settings.adaptive = adaptive;
                self.settings.detail = detail;
                self.restart_surface();
            }
        })
        .response
        .on_disabled_hover_text("Fixed once modeling starts: a session is one recipe with one [adaptive] table.");
        // While modeling, each gesture may have its own L_max (its entry's `edge_max`).
        if let (true, Some(table)) = (modeling, self.doc.session.adaptive().map(|a| a.edge_max)) {
            let mut e = self.doc.session.gesture_edge_max().unwrap_or(table);
            let slider = egui::Slider::new(&mut e, table / 4.0..=table * 4.0).logarithmic(true);
            if ui
                .add(slider.text("Gesture L_max"))
                .on_hover_text(
                    "the adaptive surface's longest edge in the next gestures; the session records it per gesture",
                )
                .changed()
            {
                self.doc.session.set_gesture_edge_max((e != table).then_some(e));
            }
        }
        ui.separator();
        ui.heading("New");
        ui.add(egui::Slider::new(&mut self.settings.level, 1..=7).text("Icosphere level"));
        if ui.button("New sphere").clicked() {
            self.new_sphere();
        }
        ui.separator();
        let (u, r) = self.doc.session.history();
        ui.label(format!("history: {u} undo, {r} redo, {:.1} MB", self.doc.session.history_bytes() as f64 / 1e6));
    }

    pub(super) fn recipe_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Recipe");
        ui.label("Any recipe, applied to the current mesh (Apply), as one step of the history.");
        let problem = self.recipe_problem();
        let label = ui.label("Recipe TOML").id;
        egui::ScrollArea::vertical().max_height(ui.available_height() - 90.0).show(ui, |ui| {
            let edit = egui::TextEdit::multiline(&mut self.recipe.text)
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

    pub(super) fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let [vertices, faces] = self.doc.session.display().counts();
            ui.label(format!("vertices {vertices}"));
            ui.label(format!("faces {faces}"));
            ui.label(format!("volume {:.3} %", 100.0 * self.doc.session.relative_volume()));
            ui.label(format!("frame {:.1} ms", self.view.frame_ms));
            if let Some(u) = self.uploads() {
                ui.label(format!("sent {:.1} KiB", u.last as f64 / 1024.0))
                    .on_hover_text("what the last frame that changed the mesh sent the GPU");
            }
            ui.label(format!("gestures {}", self.doc.session.entries().len()));
            if self.doc.session.unsaved() {
                ui.label("unsaved");
            }
            if ui.small_button(format!("Messages ({})", self.status.log.len())).clicked() {
                self.status.log_open = !self.status.log_open;
            }
            // One line, cut to the bar's width: the bar never grows (the whole text is in the toast and the log).
            let line = match &self.status.error {
                Some(e) => Some((format!("error: {}", e.lines().next().unwrap_or_default()), ERROR)),
                None => {
                    (!self.status.message.is_empty()).then(|| (self.status.message.clone(), ui.visuals().text_color()))
                }
            };
            if let Some((text, color)) = line {
                ui.add(egui::Label::new(egui::RichText::new(text).color(color)).truncate());
            }
        });
    }

    /// The last error over the viewport's top right corner, whole, until
    /// dismissed: an overlay, so the viewport keeps its size.
    pub(super) fn toast(&mut self, ctx: &egui::Context) {
        let Some(e) = self.status.error.clone() else { return };
        let corner = self.view.rect.right_top() + egui::vec2(-12.0, 12.0);
        egui::Area::new(egui::Id::unique("error toast"))
            .order(egui::Order::Foreground)
            .pivot(egui::Align2::RIGHT_TOP)
            .fixed_pos(corner)
            .show(ctx, |ui| {
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.set_max_width(420.0);
                    ui.horizontal(|ui| {
                        ui.colored_label(ERROR, "error");
                        if ui.small_button("Dismiss").clicked() {
                            self.status.error = None;
                        }
                        if ui.small_button("Log").clicked() {
                            self.status.log_open = true;
                        }
                    });
                    egui::ScrollArea::vertical().max_height(160.0).show(ui, |ui| {
                        ui.add(egui::Label::new(egui::RichText::new(e).color(ERROR)).wrap());
                    });
                });
            });
    }

    /// The Messages window: every error and message of the run, whole.
    pub(super) fn messages_window(&mut self, ctx: &egui::Context) {
        let mut open = self.status.log_open;
        egui::Window::new("Messages").open(&mut open).default_size([520.0, 300.0]).show(ctx, |ui| {
            ui.horizontal(|ui| {
                if ui.button("Clear").clicked() {
                    self.status.log.clear();
                }
                if ui.button("Copy").clicked() {
                    ui.ctx().copy_text(self.status.log.join("\n"));
                }
            });
            egui::ScrollArea::vertical().stick_to_bottom(true).show(ui, |ui| {
                for line in &self.status.log {
                    let text = egui::RichText::new(line).monospace();
                    ui.add(egui::Label::new(if line.starts_with("error:") { text.color(ERROR) } else { text }).wrap());
                }
            });
        });
        self.status.log_open = open && self.status.log_open;
    }
}

/// The colour of errors.
const ERROR: Color32 = Color32::from_rgb(240, 110, 100);

/// The recipe panel's first text: a twist, to show what a recipe looks like.
pub const EXAMPLE_RECIPE: &str = r#"# Any recipe: edit it, then Apply recipe.
[[deform]]
kind = "twist"
axis = "z"
range = [-1.0, 1.0]
angle_deg = 60.0
"#;
