//! The view: the viewport drawn on wgpu (sending the GPU what a frame
//! changed), the grid and axes, the tool's overlays, and the orbit benchmark.

use super::*;
use crate::viewport::{grid_and_axes, Scene};
use eframe::egui::{Color32, Pos2, Rect, Stroke, Vec2};
use glam::{DVec2, DVec3};

/// The viewport as last drawn, and what draws it.
pub struct View {
    /// The viewport's rectangle in the window (points), as last drawn.
    pub rect: Rect,
    /// The graphics adapter that draws the viewport: its backend and name.
    pub renderer: String,
    pub(super) gpu: Option<Gpu>,
    pub(super) frame_ms: f64,
    pub(super) title: String,
    /// The orbit benchmark: frames to run, frames run, when the timing began.
    pub(super) orbit: Option<(u32, u32, Option<web_time::Instant>)>,
}

impl View {
    pub(super) fn new(orbit_frames: Option<u32>) -> Self {
        Self {
            rect: Rect::NOTHING,
            renderer: "none".into(),
            gpu: None,
            frame_ms: 0.0,
            title: String::new(),
            orbit: orbit_frames.map(|n| (n, 0, None)),
        }
    }
}

impl App {
    /// Draws the viewport: the surface on the GPU (sending it what changed),
    /// the grid and axes, then the overlays.
    pub(super) fn draw(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame, rect: Rect, vsize: DVec2) {
        let painter = ui.painter_at(rect);
        match (&mut self.view.gpu, frame.wgpu_render_state()) {
            (Some(gpu), Some(rs)) => {
                gpu.sync(rs, self.doc.session.display_mut(), self.settings.wireframe);
                let ppp = ui.ctx().pixels_per_point();
                let px = [(rect.width() * ppp).round() as u32, (rect.height() * ppp).round() as u32];
                let bounds = self.doc.session.display().bounds();
                let half = bounds.map_or(2.0, |b| (b.size().max_element() * 1.5).max(0.5));
                let z = bounds.map_or(0.0, |b| b.min().z);
                let lines = grid_and_axes(half, 12, z, self.settings.grid, self.settings.grid);
                let scene = Scene {
                    view_proj: self.camera.view_proj(vsize.x / vsize.y),
                    eye: if self.camera.ortho { -self.camera.forward() } else { self.camera.eye() },
                    ortho: self.camera.ortho,
                    wireframe: self.settings.wireframe,
                    lines: &lines,
                    shading: self.settings.shading,
                    right_up: self.camera.right_up(),
                    // A sphere of the view's size tints by a tenth; a crease ten times as curved, fully.
                    scale: half / 12.0,
                    mask: self.doc.session.mask(),
                };
                let id = gpu.render(rs, px, &scene);
                painter.image(id, rect, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
            }
            (gpu, _) => {
                // Nothing draws it: what changed need not be kept for a GPU
                // (one that comes back gets everything).
                let _ = self.doc.session.display_mut().take_dirty();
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

    pub(super) fn overlays(&self, painter: &egui::Painter, rect: Rect, vsize: DVec2) {
        let to_screen = |p: DVec3| {
            self.camera.project(p, vsize).map(|q| Pos2::new(rect.min.x + q.x as f32, rect.min.y + q.y as f32))
        };
        // The tool where the cursor meets the surface (or where the drag has it), and its mirror images.
        let center = self.doc.session.tool_center().or(self.input.hover.map(|h| h.point));
        if let Some(c) = center {
            let (right, _) = self.camera.right_up();
            let color = Color32::from_rgb(255, 220, 90);
            for (i, img) in self.settings.brush.images(c).into_iter().enumerate() {
                if let (Some(a), Some(b)) = (to_screen(img), to_screen(img + right * self.settings.brush.radius)) {
                    let r = (b - a).length();
                    let stroke = Stroke::new(if i == 0 { 2.0 } else { 1.0 }, color);
                    painter.circle_stroke(a, r, stroke);
                    painter.circle_stroke(
                        a,
                        r * (1.0 + self.settings.brush.strength as f32),
                        Stroke::new(1.0, color.gamma_multiply(0.4)),
                    );
                }
            }
        }
        // The Twister's anchor and its images: a pin that its gestures keep still.
        if let (crate::gesture::ToolKind::Twister, Some(a)) = (self.settings.brush.kind, self.settings.brush.anchor) {
            let color = Color32::from_rgb(120, 230, 160);
            for (i, img) in self.settings.brush.images(a).into_iter().enumerate() {
                if let Some(q) = to_screen(img) {
                    painter.circle_filled(q, if i == 0 { 5.0 } else { 3.5 }, color);
                    painter.line_segment([q, q + Vec2::new(0.0, -14.0)], Stroke::new(2.0, color));
                }
            }
        }
        // The pins and their images, with their radii of influence.
        if self.settings.brush.kind == crate::gesture::ToolKind::Pins {
            let color = Color32::from_rgb(255, 140, 200);
            let (right, _) = self.camera.right_up();
            for (p, r) in self.settings.brush.pins.iter() {
                for (i, img) in self.settings.brush.images(p).into_iter().enumerate() {
                    if let (Some(a), Some(b)) = (to_screen(img), to_screen(img + right * r)) {
                        painter.circle_filled(a, if i == 0 { 4.5 } else { 3.0 }, color);
                        painter.circle_stroke(a, (b - a).length(), Stroke::new(1.0, color.gamma_multiply(0.5)));
                    }
                }
            }
        }
        // The wire and its images.
        if self.settings.brush.kind == crate::gesture::ToolKind::Wires {
            let color = Color32::from_rgb(120, 200, 255);
            let wire = self.settings.brush.wire;
            for (i, r) in crate::gesture::reflections(self.settings.brush.mirror).iter().enumerate() {
                let pts: Vec<Pos2> = wire.points().iter().filter_map(|p| to_screen(*r * *p)).collect();
                painter.add(egui::Shape::line(pts, Stroke::new(if i == 0 { 2.5 } else { 1.5 }, color)));
            }
        }
        // The mirror planes.
        if let Some(b) = self.doc.session.display().bounds() {
            let (lo, hi) = (b.min() - b.size() * 0.1, b.max() + b.size() * 0.1);
            for axis in 0..3 {
                if !self.settings.brush.mirror[axis] {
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
        if self.settings.recipe_panel {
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

    /// The orbit benchmark: turn the camera every frame; after the frames,
    /// print the rate and close.
    pub(super) fn orbit_bench(&mut self, ctx: &egui::Context) {
        let Some((total, done, start)) = &mut self.view.orbit else { return };
        // The first frames open the window and upload the mesh: time from the third.
        if *done == 2 {
            *start = Some(web_time::Instant::now());
        }
        *done += 1;
        self.camera.orbit(DVec2::new(6.0, 0.0));
        if *done >= *total + 2 {
            let secs = start.map_or(0.0, |s| s.elapsed().as_secs_f64());
            let m = self.doc.session.mesh();
            println!(
                "{{\"frames\": {total}, \"seconds\": {secs:.3}, \"fps\": {:.1}, \"vertices\": {}, \"faces\": {}, \"gpu\": {}}}",
                f64::from(*total) / secs.max(1e-9),
                m.vertex_count(),
                m.faces().len(),
                self.view.gpu.is_some()
            );
            self.view.orbit = None;
            self.dialogs.quit_ok = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        } else {
            ctx.request_repaint();
        }
    }

    /// What the viewport sent the GPU of the mesh (`None` without a GPU renderer).
    #[must_use]
    pub fn uploads(&self) -> Option<crate::viewport::Uploads> {
        self.view.gpu.as_ref().map(Gpu::uploads)
    }
}
