//! Input: keys, and in the viewport the camera's moves (orbit, pan, zoom,
//! by mouse, wheel or trackpad), picking, and the tool's gestures; files
//! dropped on the window.

use super::*;
use crate::gesture::{FrameMotion, ToolKind};
use crate::pick::{pick, Hit};
use eframe::egui::{Key, Modifiers, Pos2, Sense, Vec2};
use glam::{DVec2, DVec3};
use spacewarp::math::real::exp;

/// What the mouse is doing in the viewport.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) enum Drag {
    #[default]
    None,
    Tool {
        last: Pos2,
        normal: DVec3,
    },
    Orbit,
    Pan,
    /// Drawing the wires tool's wire on the surface.
    Draw,
    /// A painting tool's stroke (smooth, mask): where its last dab went,
    /// and whether Shift was held (the mask tool erases, the smoothing
    /// tool takes Taubin's volume-keeping steps).
    Paint {
        last: DVec3,
        erase: bool,
    },
}

/// What the mouse and keys are doing.
#[derive(Debug, Default)]
pub(super) struct Input {
    pub(super) drag: Drag,
    /// Where the cursor meets the surface.
    pub(super) hover: Option<Hit>,
    /// The F key held: where it went down, whether with Shift, whether the mouse moved since.
    pub(super) f_key: Option<(Pos2, bool, bool)>,
    /// The pen's (or finger's) pressure in [0, 1], while the device reports one.
    pub(super) pressure: Option<f32>,
}

impl App {
    pub(super) fn keys(&mut self, ctx: &egui::Context) {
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
                (Key::I, ToolKind::Inflate),
                (Key::T, ToolKind::Twister),
                (Key::C, ToolKind::Pins),
                (Key::V, ToolKind::Wires),
                (Key::B, ToolKind::Smooth),
                (Key::M, ToolKind::Mask),
            ] {
                if i.key_pressed(key) {
                    self.settings.brush.kind = kind;
                }
            }
            for (axis, key) in [Key::X, Key::Y, Key::Z].into_iter().enumerate() {
                if i.key_pressed(key) {
                    self.settings.brush.mirror[axis] = !self.settings.brush.mirror[axis];
                }
            }
            if i.key_pressed(Key::W) {
                self.settings.wireframe = !self.settings.wireframe;
            }
            if i.key_pressed(Key::O) {
                self.camera.ortho = !self.camera.ortho;
            }
            for (key, k) in [(Key::OpenBracket, 1.0 / 1.15), (Key::CloseBracket, 1.15)] {
                if i.key_pressed(key) {
                    match &mut self.settings.screen_radius {
                        Some(px) => *px *= k,
                        None => self.settings.brush.radius *= k,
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
        if f_pressed && self.input.f_key.is_none() {
            self.input.f_key = Some((pos, shift, false));
        }
        if let Some((start, strength, moved)) = &mut self.input.f_key {
            if f_down && dx != 0.0 {
                *moved = true;
                let k = exp(f64::from(dx) * 0.01);
                if *strength {
                    self.settings.brush.strength = (self.settings.brush.strength * k).clamp(0.05, 8.0);
                } else if let Some(px) = &mut self.settings.screen_radius {
                    *px = (*px * k).clamp(2.0, 2000.0);
                } else {
                    self.settings.brush.radius *= k;
                }
            }
            let _ = start;
            if !f_down {
                if !*moved {
                    self.frame_all();
                }
                self.input.f_key = None;
            }
        }
    }

    /// The viewport: camera moves, picking, and the tool's gestures; then [`Self::draw`].
    pub(super) fn viewport(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame) {
        let size = ui.available_size().max(Vec2::splat(16.0));
        let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
        self.view.rect = rect;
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
            for e in &i.events {
                if let egui::Event::Touch { phase, force, .. } = e {
                    self.input.pressure = match phase {
                        egui::TouchPhase::Start | egui::TouchPhase::Move => force.filter(|f| f.is_finite()),
                        egui::TouchPhase::End | egui::TouchPhase::Cancel => None,
                    };
                }
            }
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
        self.input.hover = match (self.input.drag, hover_pos) {
            // During a drag the tool is where the session has it: no pick.
            (Drag::None, Some(p)) => pick(self.doc.session.mesh(), &self.camera.ray(local(p), vsize)),
            _ => None,
        };
        if let (Some(px), Some(h), false) = (self.settings.screen_radius, self.input.hover, self.doc.session.dragging())
        {
            self.settings.brush.radius = px * self.camera.world_per_pixel(h.point, vsize.y);
        }
        if response.drag_started() {
            let press = pointer.press_origin().unwrap_or(rect.center());
            let primary = pointer.button_down(egui::PointerButton::Primary);
            let middle = pointer.button_down(egui::PointerButton::Middle);
            let hit = pick(self.doc.session.mesh(), &self.camera.ray(local(press), vsize));
            let kind = self.settings.brush.kind;
            self.input.drag = if middle || (!primary && modifiers.shift) {
                Drag::Pan
            } else if let (true, ToolKind::Wires, true, Some(h)) = (primary, kind, modifiers.shift, hit) {
                self.settings.brush.wire.clear();
                self.settings.brush.wire.extend(h.point, 0.0);
                Drag::Draw
            } else if let (true, true, Some(h)) = (primary, kind.paints(), hit) {
                if let Some(px) = self.settings.screen_radius {
                    self.settings.brush.radius = px * self.camera.world_per_pixel(h.point, vsize.y);
                }
                let brush = self.pressed_brush();
                let erase = modifiers.shift;
                let started = self.doc.session.begin_paint(&brush, erase);
                match started.and_then(|()| self.doc.session.paint(&brush, h.point, erase)) {
                    Ok(_) => Drag::Paint { last: h.point, erase },
                    Err(e) => {
                        self.status.error = Some(e.to_string());
                        Drag::None
                    }
                }
            } else if primary && kind == ToolKind::Wires && self.settings.brush.wire.points().len() < 2 && hit.is_some()
            {
                self.status.error = Some("wires: Shift-drag on the surface draws a wire first".into());
                Drag::None
            } else if primary {
                if let (Some(px), Some(h)) = (self.settings.screen_radius, hit) {
                    self.settings.brush.radius = px * self.camera.world_per_pixel(h.point, vsize.y);
                }
                // The pins tool drags the pin under the cursor, or one pinned there first.
                if let (ToolKind::Pins, Some(h)) = (self.settings.brush.kind, hit) {
                    let pins = &mut self.settings.brush.pins;
                    pins.moving = pins.at(h.point).or_else(|| pins.add(h.point, self.settings.brush.radius));
                }
                let center = hit.map(|h| match (self.settings.brush.kind, self.settings.brush.pins.moving) {
                    (ToolKind::Pins, Some(i)) => self.settings.brush.pins.iter().nth(i).map_or(h.point, |(p, _)| p),
                    _ => self.settings.brush.start_center(h.point, h.normal),
                });
                match (hit, center) {
                    (Some(h), Some(c)) if !modifiers.alt => match self.doc.session.begin(&self.pressed_brush(), c) {
                        Ok(()) => Drag::Tool { last: press, normal: h.normal },
                        Err(e) => {
                            self.status.error = Some(e.to_string());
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
            match self.input.drag {
                Drag::Orbit => self.camera.orbit(DVec2::new(f64::from(delta.x), f64::from(delta.y))),
                Drag::Pan => self.camera.pan(DVec2::new(f64::from(delta.x), f64::from(delta.y)), vsize.y),
                Drag::Tool { last, normal } => {
                    if let Some(now) = pointer.interact_pos() {
                        let d = now - last;
                        if d != Vec2::ZERO {
                            let motion = self.motion(d, normal, modifiers, vsize.y);
                            let (brush, before) = (self.pressed_brush(), self.doc.session.tool_center());
                            match self.doc.session.drag(&brush, motion) {
                                Ok(_) => {
                                    if let Some(c) = before {
                                        self.settings.brush.wire = brush.wire_after(c, motion);
                                    }
                                }
                                Err(e) => self.status.error = Some(e.to_string()),
                            }
                            self.input.drag = Drag::Tool { last: now, normal };
                        }
                    }
                }
                Drag::Draw => {
                    if let Some(now) = pointer.interact_pos() {
                        if let Some(h) = pick(self.doc.session.mesh(), &self.camera.ray(local(now), vsize)) {
                            let spacing = self.settings.brush.radius / 3.0;
                            if !self.settings.brush.wire.extend(h.point, spacing) {
                                self.status.message =
                                    format!("wires: a wire has at most {} points", crate::gesture::MAX_WIRE_POINTS);
                            }
                        }
                    }
                }
                Drag::Paint { last, erase } => {
                    if let Some(now) = pointer.interact_pos() {
                        if let Some(h) = pick(self.doc.session.mesh(), &self.camera.ray(local(now), vsize)) {
                            let brush = self.pressed_brush();
                            if (h.point - last).length() >= brush.radius * crate::gesture::DAB_SPACING {
                                if let Err(e) = self.doc.session.paint(&brush, h.point, erase) {
                                    self.status.error = Some(e.to_string());
                                }
                                self.input.drag = Drag::Paint { last: h.point, erase };
                            }
                        }
                    }
                }
                Drag::None => {}
            }
        }
        // With the pins tool, a click pins the point under the cursor, or removes the pin there.
        if response.clicked() && self.settings.brush.kind == ToolKind::Pins {
            if let Some(p) = pointer.interact_pos() {
                if let Some(h) = pick(self.doc.session.mesh(), &self.camera.ray(local(p), vsize)) {
                    let pins = &mut self.settings.brush.pins;
                    match pins.at(h.point) {
                        Some(i) => pins.remove(i),
                        None => {
                            if pins.add(h.point, self.settings.brush.radius).is_none() {
                                self.status.error =
                                    Some(format!("pins: at most {} pins; remove one first", crate::gesture::MAX_PINS));
                            }
                        }
                    }
                }
            }
        }
        // With the Twister, a Shift-click pins its anchor on the surface (or, on the anchor, unpins it).
        if response.clicked() && modifiers.shift && self.settings.brush.kind == ToolKind::Twister {
            if let Some(p) = pointer.interact_pos() {
                let hit = pick(self.doc.session.mesh(), &self.camera.ray(local(p), vsize));
                self.settings.brush.anchor = match (hit, self.settings.brush.anchor) {
                    (Some(h), Some(a)) if (h.point - a).length() <= self.settings.brush.radius * 0.5 => None,
                    (Some(h), _) => Some(h.point),
                    (None, a) => a,
                };
            }
        }
        if response.drag_stopped() {
            if let Drag::Paint { .. } = self.input.drag {
                self.doc.session.end();
                self.autosave();
            }
            if let Drag::Tool { .. } = self.input.drag {
                // The moved pin is where the drag left it.
                let pins = &mut self.settings.brush.pins;
                if let (Some(i), Some(c)) = (pins.moving.take(), self.doc.session.tool_center()) {
                    pins.set(i, c);
                }
                self.doc.session.end();
                self.autosave();
            }
            self.input.drag = Drag::None;
        }
        self.draw(ui, frame, rect, vsize);
    }

    /// The brush as the pen presses it: radius and/or strength scaled by the
    /// pressure (at least 5 %), as the settings ask, while the device reports one.
    pub(super) fn pressed_brush(&self) -> crate::gesture::Brush {
        let mut brush = self.settings.brush;
        if let Some(p) = self.input.pressure {
            let p = f64::from(p).clamp(0.05, 1.0);
            if self.settings.pressure.radius() {
                brush.radius *= p;
            }
            if self.settings.pressure.strength() {
                brush.strength *= p;
            }
        }
        brush
    }

    /// The frame's motion of the tool for a mouse motion `d` (points).
    pub(super) fn motion(&self, d: Vec2, normal: DVec3, modifiers: Modifiers, height: f64) -> FrameMotion {
        let center = self.doc.session.tool_center().unwrap_or(self.camera.target);
        let s = self.camera.world_per_pixel(center, height);
        let (right, up) = self.camera.right_up();
        let (dx, dy) = (f64::from(d.x), f64::from(d.y));
        match self.settings.brush.kind {
            ToolKind::Grab | ToolKind::Pull | ToolKind::Pins | ToolKind::Wires | ToolKind::Smooth | ToolKind::Mask => {
                if modifiers.ctrl && self.settings.brush.kind != ToolKind::Pull {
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
            // A drag of one tool radius up the screen adds the tool's volume; down (or with Ctrl) takes it.
            ToolKind::Inflate => {
                let v = -dy * s / self.settings.brush.radius;
                FrameMotion::Inflate(if modifiers.ctrl { -v.abs() } else { v })
            }
            ToolKind::Twister => {
                if modifiers.ctrl {
                    FrameMotion::Translate((right * dx - up * dy) * s)
                } else {
                    // Across the screen the frame turns about the surface's normal, up and down it tilts about the screen's horizontal.
                    let w = normal * -dx + right * dy;
                    match w.try_normalize() {
                        Some(axis) => FrameMotion::Rotate { axis, angle_deg: 0.5 * w.length() },
                        None => FrameMotion::Rotate { axis: normal, angle_deg: 0.0 },
                    }
                }
            }
        }
    }

    /// Opens a file dropped on the window.
    #[cfg(not(target_arch = "wasm32"))]
    pub(super) fn dropped(&mut self, f: std::sync::Arc<dyn egui::DroppedFile>) {
        let path = f.path().to_path_buf();
        if path.is_file() {
            self.open(&path);
            return;
        }
        match f.bytes() {
            Ok(bytes) => self.open_bytes(&path.to_string_lossy(), &bytes),
            Err(e) => self.status.error = Some(format!("{}: {e}", path.display())),
        }
    }

    /// Files dropped in the browser arrive asynchronously: they are read
    /// into the page's inbox, which the next frames open.
    #[cfg(target_arch = "wasm32")]
    pub(super) fn dropped(&mut self, f: std::sync::Arc<dyn egui::DroppedFile>) {
        self.status.message = format!("{}: reading…", f.path().display());
        crate::web::read_dropped(f);
    }

    /// Opens the files the page has read, and runs the commands its scripts sent.
    #[cfg(target_arch = "wasm32")]
    pub(super) fn web_inbox(&mut self) {
        use spacewarp_mesh::io::Format;
        for (name, bytes) in crate::web::take_inbox() {
            match bytes {
                Ok(bytes) => self.open_bytes(&name, &bytes),
                Err(e) => self.status.error = Some(e),
            }
        }
        for command in crate::web::take_commands() {
            let (verb, arg) = command.split_once(':').unwrap_or((command.as_str(), ""));
            match verb {
                "save" => self.ask_save(false),
                "restore" => self.answer_restore(true),
                "discard" => self.answer_restore(false),
                "undo" => self.undo(),
                "redo" => self.redo(),
                "frame" => self.frame_all(),
                "new" => {
                    if let Ok(level) = arg.parse::<u32>() {
                        self.settings.level = level.clamp(1, 7);
                    }
                    self.new_sphere();
                }
                "adaptive" => self.settings.adaptive = arg != "off",
                "recipe" => {
                    self.recipe.text = arg.to_string();
                    self.recipe.dir = PathBuf::from(".");
                    self.apply_recipe_text();
                }
                "export" => match Format::from_path(Path::new(&format!("m.{arg}"))) {
                    Some(format) => self.ask_export(format),
                    None => self.status.error = Some(format!("export:{arg}: unknown mesh format")),
                },
                _ => {
                    self.status.error =
                        Some(format!("unknown command {verb:?} (save, undo, redo, frame, restore, discard, adaptive:on|off, new[:LEVEL], recipe:TEXT, export:EXT)"));
                }
            }
        }
    }
}
