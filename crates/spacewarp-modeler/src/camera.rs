//! The turntable camera: orbit about a target, pan, zoom, frame all;
//! perspective or orthographic. Z is up, as in the survey's figures.

use glam::{DMat4, DVec2, DVec3, DVec4};
use spacewarp::math::real::{sin, sin_cos, tan};
use spacewarp::Aabb;

/// A turntable camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The point orbited.
    pub target: DVec3,
    /// Rotation about the up axis (radians).
    pub yaw: f64,
    /// Elevation above the horizon (radians, within ±89°).
    pub pitch: f64,
    /// Distance from the target.
    pub distance: f64,
    /// Vertical field of view (radians), perspective only.
    pub fov_y: f64,
    /// Orthographic projection (the view's height is `distance · tan(fov_y/2) · 2`).
    pub ortho: bool,
}

impl Default for Camera {
    fn default() -> Self {
        Self { target: DVec3::ZERO, yaw: 0.6, pitch: 0.35, distance: 4.0, fov_y: 40f64.to_radians(), ortho: false }
    }
}

/// A ray: origin and unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where it starts.
    pub origin: DVec3,
    /// Its unit direction.
    pub dir: DVec3,
}

impl Camera {
    /// The eye's position.
    #[must_use]
    pub fn eye(&self) -> DVec3 {
        self.target - self.forward() * self.distance
    }

    /// The unit view direction.
    #[must_use]
    pub fn forward(&self) -> DVec3 {
        let (sy, cy) = sin_cos(self.yaw);
        let (sp, cp) = sin_cos(self.pitch);
        -DVec3::new(cp * cy, cp * sy, sp)
    }

    /// The unit right and up vectors of the view plane.
    #[must_use]
    pub fn right_up(&self) -> (DVec3, DVec3) {
        let f = self.forward();
        let right = f.cross(DVec3::Z).normalize();
        (right, right.cross(f))
    }

    /// World to clip coordinates for a viewport of `aspect` = width / height.
    #[must_use]
    pub fn view_proj(&self, aspect: f64) -> DMat4 {
        let view = DMat4::look_at_rh(self.eye(), self.target, DVec3::Z);
        let near = (self.distance * 0.01).max(1e-4);
        let far = self.distance * 100.0;
        let proj = if self.ortho {
            let h = self.half_height();
            DMat4::orthographic_rh(-h * aspect, h * aspect, -h, h, -far, far)
        } else {
            DMat4::perspective_rh(self.fov_y, aspect, near, far)
        };
        proj * view
    }

    fn half_height(&self) -> f64 {
        self.distance * tan(self.fov_y * 0.5)
    }

    /// The ray through a point of the viewport, given in pixels from its
    /// top-left corner, for a viewport of `size` pixels.
    #[must_use]
    pub fn ray(&self, px: DVec2, size: DVec2) -> Ray {
        let ndc = DVec2::new(2.0 * px.x / size.x - 1.0, 1.0 - 2.0 * px.y / size.y);
        let aspect = size.x / size.y;
        let (right, up) = self.right_up();
        let h = self.half_height();
        if self.ortho {
            let origin =
                self.eye() - self.forward() * self.distance * 50.0 + right * (ndc.x * h * aspect) + up * (ndc.y * h);
            Ray { origin, dir: self.forward() }
        } else {
            let d = self.forward()
                + right * (ndc.x * aspect * tan(self.fov_y * 0.5))
                + up * (ndc.y * tan(self.fov_y * 0.5));
            Ray { origin: self.eye(), dir: d.normalize() }
        }
    }

    /// Where a world point appears in the viewport (pixels from its top-left),
    /// `None` behind the eye.
    #[must_use]
    pub fn project(&self, p: DVec3, size: DVec2) -> Option<DVec2> {
        let c = self.view_proj(size.x / size.y) * DVec4::new(p.x, p.y, p.z, 1.0);
        if c.w <= 1e-9 {
            return None;
        }
        let ndc = DVec2::new(c.x / c.w, c.y / c.w);
        Some(DVec2::new((ndc.x + 1.0) * 0.5 * size.x, (1.0 - ndc.y) * 0.5 * size.y))
    }

    /// World units per pixel at a point (in the view plane through it).
    #[must_use]
    pub fn world_per_pixel(&self, at: DVec3, height_px: f64) -> f64 {
        let depth = if self.ortho { self.distance } else { (at - self.eye()).dot(self.forward()).max(1e-6) };
        2.0 * depth * tan(self.fov_y * 0.5) / height_px.max(1.0)
    }

    /// Orbits by a mouse motion in pixels.
    pub fn orbit(&mut self, delta: DVec2) {
        self.yaw -= delta.x * 0.008;
        self.pitch = (self.pitch + delta.y * 0.008).clamp(-89f64.to_radians(), 89f64.to_radians());
    }

    /// Pans by a mouse motion in pixels, for a viewport `height_px` high.
    pub fn pan(&mut self, delta: DVec2, height_px: f64) {
        let (right, up) = self.right_up();
        let s = self.world_per_pixel(self.target, height_px);
        self.target += (-right * delta.x + up * delta.y) * s;
    }

    /// Zooms by a factor (> 1 moves closer).
    pub fn zoom(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance / factor).clamp(1e-3, 1e6);
        }
    }

    /// Frames a box: the target at its centre, the distance to see it whole.
    pub fn frame(&mut self, b: &Aabb) {
        self.target = b.center();
        let r = (b.size().length() * 0.5).max(1e-3);
        self.distance = r / sin(self.fov_y * 0.5) * 1.1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ray_through_a_projected_point_passes_through_it() {
        for ortho in [false, true] {
            let cam = Camera { ortho, ..Camera::default() };
            let size = DVec2::new(800.0, 600.0);
            let p = DVec3::new(0.3, -0.2, 0.4);
            let px = cam.project(p, size).unwrap();
            let ray = cam.ray(px, size);
            let to = p - ray.origin;
            let off = (to - ray.dir * to.dot(ray.dir)).length();
            assert!(off < 1e-9, "ortho {ortho}: {off}");
        }
    }

    #[test]
    fn world_per_pixel_matches_projection() {
        let cam = Camera::default();
        let size = DVec2::new(800.0, 600.0);
        let (right, _) = cam.right_up();
        let s = cam.world_per_pixel(cam.target, size.y);
        let a = cam.project(cam.target, size).unwrap();
        let b = cam.project(cam.target + right * s * 10.0, size).unwrap();
        assert!(((b - a).length() - 10.0).abs() < 1e-6, "{}", (b - a).length());
    }
}
