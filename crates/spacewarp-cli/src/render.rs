//! A small software renderer: perspective camera with automatic framing,
//! z-buffer, smooth shading from vertex normals (Blinn–Phong, two-sided),
//! optional wireframe, line overlays for control structures, and 2× supersampling.
//!
//! Written here because the crates that rasterise triangles on the CPU (`euc`,
//! `tiny-skia`) either lack a depth buffer or are 2D only; this is ~300 lines.

use glam::{DVec3, Vec3};
use image::{Rgb, RgbImage};
use spacewarp::math::real::{cos, powi, sin, tan};
use spacewarp::Aabb;
use spacewarp_mesh::Mesh;

/// Viewing direction: azimuth about +z from +x, elevation above the xy plane, in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Azimuth in degrees.
    pub azimuth_deg: f64,
    /// Elevation in degrees.
    pub elevation_deg: f64,
}

impl Default for View {
    fn default() -> Self {
        Self { azimuth_deg: -60.0, elevation_deg: 20.0 }
    }
}

/// A pinhole camera looking at a point.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    eye: DVec3,
    right: DVec3,
    up: DVec3,
    forward: DVec3,
    /// Focal length in pixels.
    pub focal: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// The vertical field of view of the automatic framing, in degrees.
pub const FOV_DEG: f64 = 30.0;

impl Camera {
    /// A camera on the view direction that fits the sphere around `bbox` in the image.
    #[must_use]
    pub fn framing(bbox: Aabb, view: View, width: u32, height: u32) -> Self {
        let c = bbox.center();
        let r = (0.5 * bbox.size().length()).max(1e-9);
        let (az, el) = (view.azimuth_deg.to_radians(), view.elevation_deg.to_radians().clamp(-1.5, 1.5));
        let dir = DVec3::new(cos(el) * cos(az), cos(el) * sin(az), sin(el));
        let half = tan(FOV_DEG.to_radians() / 2.0);
        let focal = 0.5 * f64::from(width.min(height)) / half;
        let dist = 1.08 * r / sin(FOV_DEG.to_radians() / 2.0);
        let eye = c + dir * dist;
        let forward = -dir;
        let right = forward.cross(DVec3::Z).try_normalize().unwrap_or(DVec3::X);
        let up = right.cross(forward);
        Self { eye, right, up, forward, focal, width, height }
    }

    /// Screen position (pixels) and depth along the view of `p`; `None` behind the eye.
    #[must_use]
    pub fn project(&self, p: DVec3) -> Option<(f64, f64, f64)> {
        let d = p - self.eye;
        let z = d.dot(self.forward);
        if z <= 1e-9 {
            return None;
        }
        let x = f64::from(self.width) / 2.0 + self.focal * d.dot(self.right) / z;
        let y = f64::from(self.height) / 2.0 - self.focal * d.dot(self.up) / z;
        Some((x, y, z))
    }

    /// The eye position.
    #[cfg(test)]
    #[must_use]
    pub fn eye(&self) -> DVec3 {
        self.eye
    }

    fn scaled(&self, k: u32) -> Self {
        Self { focal: self.focal * f64::from(k), width: self.width * k, height: self.height * k, ..*self }
    }
}

/// A mesh to draw.
#[derive(Clone, Debug)]
pub struct Layer<'a> {
    /// The mesh (a point set is drawn as dots).
    pub mesh: &'a Mesh,
    /// Base colour, linear RGB in [0, 1].
    pub color: [f32; 3],
    /// A colour for each vertex instead (linear RGB), interpolated over
    /// the faces: a field drawn on the mesh.
    pub colors: Option<&'a [[f32; 3]]>,
    /// Draw the edges too.
    pub wireframe: bool,
    /// The edges to draw instead of every triangle's (a quadrilateral
    /// mesh's grid lines), when `wireframe` is set.
    pub edges: Option<&'a [(u32, u32)]>,
}

/// Line segments drawn over the meshes (control structures): solid where
/// visible, faint where hidden.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// The segments.
    pub segments: Vec<(DVec3, DVec3)>,
    /// Colour, sRGB.
    pub color: [u8; 3],
}

/// The lighting: a direction in camera space (x right, y up, z towards the viewer).
#[derive(Clone, Copy, Debug)]
pub struct Light {
    /// Unit direction towards the light.
    pub direction: Vec3,
}

impl Default for Light {
    fn default() -> Self {
        Self { direction: Vec3::new(-0.4, 0.6, 0.7).normalize() }
    }
}

const SUPERSAMPLE: u32 = 2;

struct Target {
    w: usize,
    h: usize,
    color: Vec<Vec3>,
    depth: Vec<f32>,
}

impl Target {
    fn new(w: u32, h: u32) -> Self {
        let (w, h) = (w as usize, h as usize);
        let mut color = Vec::with_capacity(w * h);
        for y in 0..h {
            let t = y as f32 / h as f32;
            let top = Vec3::new(0.96, 0.97, 0.99);
            let bottom = Vec3::new(0.80, 0.83, 0.88);
            color.extend(std::iter::repeat_n(top.lerp(bottom, t), w));
        }
        Self { w, h, color, depth: vec![f32::INFINITY; w * h] }
    }
}

/// Renders the layers and overlays seen by `camera`.
#[must_use]
pub fn render(layers: &[Layer], overlays: &[Overlay], camera: &Camera, light: Light) -> RgbImage {
    let cam = camera.scaled(SUPERSAMPLE);
    let mut t = Target::new(cam.width, cam.height);
    for layer in layers {
        if layer.mesh.is_point_set() {
            draw_points(&mut t, &cam, layer);
        } else {
            draw_mesh(&mut t, &cam, layer, light);
        }
    }
    for layer in layers.iter().filter(|l| l.wireframe && !l.mesh.is_point_set()) {
        let p = layer.mesh.positions();
        let edges: Vec<(u32, u32)> =
            layer.edges.map_or_else(|| layer.mesh.topology().edges().collect(), <[(u32, u32)]>::to_vec);
        for (a, b) in edges {
            let (Some(&a), Some(&b)) = (p.get(a as usize), p.get(b as usize)) else { continue };
            draw_line(&mut t, &cam, a, b, Vec3::new(0.15, 0.17, 0.22), 0.55, 1.0);
        }
    }
    for o in overlays {
        let c = Vec3::new(f32::from(o.color[0]), f32::from(o.color[1]), f32::from(o.color[2])) / 255.0;
        let c = c.powf(2.2);
        for (a, b) in &o.segments {
            draw_line(&mut t, &cam, *a, *b, c, 1.0, 2.5);
        }
    }
    downsample(&t, camera.width, camera.height)
}

fn shade(n: Vec3, base: Vec3, light: Light) -> Vec3 {
    let l = light.direction;
    let diffuse = n.dot(l).max(0.0);
    let h = (l + Vec3::Z).normalize();
    let spec = n.dot(h).max(0.0).powi(40);
    let fill = n.dot(Vec3::new(0.5, -0.3, 0.4).normalize()).max(0.0) * 0.15;
    base * (0.18 + 0.72 * diffuse + fill) + Vec3::splat(0.25 * spec)
}

fn draw_mesh(t: &mut Target, cam: &Camera, layer: &Layer, light: Light) {
    let mesh = layer.mesh;
    let owned;
    let normals = match mesh.normals() {
        Some(n) => n,
        None => {
            let mut m = mesh.clone();
            m.recompute_normals();
            owned = m;
            owned.normals().unwrap_or(&[])
        }
    };
    let base = Vec3::from_array(layer.color);
    let vertex_color = |i: u32| layer.colors.and_then(|c| c.get(i as usize)).map_or(base, |c| Vec3::from_array(*c));
    // Normals in camera space.
    let to_cam = |n: DVec3| Vec3::new(n.dot(cam.right) as f32, n.dot(cam.up) as f32, -n.dot(cam.forward) as f32);
    let projected: Vec<Option<(f64, f64, f64)>> = mesh.positions().iter().map(|p| cam.project(*p)).collect();
    for f in mesh.faces() {
        let (Some(a), Some(b), Some(c)) =
            (projected[f[0] as usize], projected[f[1] as usize], projected[f[2] as usize])
        else {
            continue;
        };
        let n = f.map(|i| normals.get(i as usize).map_or(Vec3::Z, |n| to_cam(*n)));
        let colors = f.map(vertex_color);
        let area = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area.abs() < 1e-12 {
            continue;
        }
        let (x0, x1) =
            (a.0.min(b.0).min(c.0).floor().max(0.0) as usize, a.0.max(b.0).max(c.0).ceil().min(t.w as f64 - 1.0));
        let (y0, y1) =
            (a.1.min(b.1).min(c.1).floor().max(0.0) as usize, a.1.max(b.1).max(c.1).ceil().min(t.h as f64 - 1.0));
        if x1 < 0.0 || y1 < 0.0 {
            continue;
        }
        let (iza, izb, izc) = (1.0 / a.2, 1.0 / b.2, 1.0 / c.2);
        for y in y0..=y1 as usize {
            let py = y as f64 + 0.5;
            for x in x0..=x1 as usize {
                let px = x as f64 + 0.5;
                let wa = ((b.0 - px) * (c.1 - py) - (b.1 - py) * (c.0 - px)) / area;
                let wb = ((c.0 - px) * (a.1 - py) - (c.1 - py) * (a.0 - px)) / area;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let iz = wa * iza + wb * izb + wc * izc;
                let z = (1.0 / iz) as f32;
                let k = y * t.w + x;
                if z >= t.depth[k] {
                    continue;
                }
                t.depth[k] = z;
                // Perspective-correct interpolation of the normal.
                let (ka, kb, kc) = ((wa * iza / iz) as f32, (wb * izb / iz) as f32, (wc * izc / iz) as f32);
                let mut nn = (n[0] * ka + n[1] * kb + n[2] * kc).normalize_or_zero();
                // Two-sided: the side that faces the viewer.
                let view_ray = Vec3::new(
                    ((px - cam.width as f64 / 2.0) / cam.focal) as f32,
                    (-(py - cam.height as f64 / 2.0) / cam.focal) as f32,
                    -1.0,
                );
                let back = nn.dot(view_ray) > 0.0;
                if back {
                    nn = -nn;
                }
                let base = colors[0] * ka + colors[1] * kb + colors[2] * kc;
                let tint = if back { base * Vec3::new(0.85, 0.8, 0.75) } else { base };
                t.color[k] = shade(nn, tint, light);
            }
        }
    }
}

fn draw_points(t: &mut Target, cam: &Camera, layer: &Layer) {
    let c = Vec3::from_array(layer.color);
    for p in layer.mesh.positions() {
        let Some((x, y, z)) = cam.project(*p) else {
            continue;
        };
        let r = 2i64;
        for dy in -r..=r {
            for dx in -r..=r {
                let (px, py) = (x as i64 + dx, y as i64 + dy);
                if px < 0 || py < 0 || px >= t.w as i64 || py >= t.h as i64 || dx * dx + dy * dy > r * r {
                    continue;
                }
                let k = py as usize * t.w + px as usize;
                if (z as f32) < t.depth[k] {
                    t.depth[k] = z as f32;
                    t.color[k] = c * (0.6 + 0.4 * (1.0 - (dx * dx + dy * dy) as f32 / 8.0));
                }
            }
        }
    }
}

/// A depth-tested line: `alpha` where visible, a fifth of it where hidden.
fn draw_line(t: &mut Target, cam: &Camera, a: DVec3, b: DVec3, color: Vec3, alpha: f32, width: f64) {
    let (Some(pa), Some(pb)) = (cam.project(a), cam.project(b)) else {
        return;
    };
    let len = (powi(pb.0 - pa.0, 2) + powi(pb.1 - pa.1, 2)).sqrt();
    let steps = (len.ceil() as usize).clamp(1, 100_000);
    let half = width * f64::from(SUPERSAMPLE) / 2.0;
    let r = half.ceil() as i64;
    for s in 0..=steps {
        let u = s as f64 / steps as f64;
        let (x, y) = (pa.0 + (pb.0 - pa.0) * u, pa.1 + (pb.1 - pa.1) * u);
        let z = 1.0 / ((1.0 - u) / pa.2 + u / pb.2);
        for dy in -r..=r {
            for dx in -r..=r {
                if ((dx * dx + dy * dy) as f64) > half * half + 0.25 {
                    continue;
                }
                let (px, py) = (x as i64 + dx, y as i64 + dy);
                if px < 0 || py < 0 || px >= t.w as i64 || py >= t.h as i64 {
                    continue;
                }
                let k = py as usize * t.w + px as usize;
                let visible = (z as f32) <= t.depth[k] * 1.002;
                let a = if visible { alpha } else { alpha * 0.2 };
                t.color[k] = t.color[k].lerp(color, a);
            }
        }
    }
}

fn downsample(t: &Target, w: u32, h: u32) -> RgbImage {
    let k = SUPERSAMPLE as usize;
    let mut img = RgbImage::new(w, h);
    for (x, y, px) in img.enumerate_pixels_mut() {
        let mut acc = Vec3::ZERO;
        for dy in 0..k {
            for dx in 0..k {
                acc += t.color[(y as usize * k + dy) * t.w + x as usize * k + dx];
            }
        }
        let c = (acc / (k * k) as f32).clamp(Vec3::ZERO, Vec3::ONE).powf(1.0 / 2.2) * 255.0;
        *px = Rgb([c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]);
    }
    img
}

/// Puts images side by side.
#[must_use]
pub fn side_by_side(images: &[RgbImage]) -> RgbImage {
    let w = images.iter().map(RgbImage::width).sum();
    let h = images.iter().map(RgbImage::height).max().unwrap_or(0);
    let mut out = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let mut x0 = 0;
    for im in images {
        image::imageops::replace(&mut out, im, i64::from(x0), 0);
        x0 += im.width();
    }
    out
}

/// Encodes an image as PNG.
///
/// # Errors
/// An encoder failure, in words.
pub fn png_bytes(img: &RgbImage) -> Result<Vec<u8>, String> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use spacewarp_mesh::primitives;

    fn sphere_picture(light: Light) -> (RgbImage, Camera) {
        let s = primitives::icosphere(1.0, 4);
        let cam = Camera::framing(s.bounding_box().unwrap_or(Aabb::cube(DVec3::ZERO, 1.0)), View::default(), 200, 200);
        (
            render(
                &[Layer { mesh: &s, color: [0.8, 0.3, 0.2], colors: None, wireframe: false, edges: None }],
                &[],
                &cam,
                light,
            ),
            cam,
        )
    }

    #[test]
    fn sphere_silhouette_is_a_disc_of_the_expected_radius() {
        let (img, cam) = sphere_picture(Light::default());
        let empty = render(&[], &[], &cam, Light::default());
        let is_background = |x: u32, y: u32| {
            let (a, b) = (img.get_pixel(x, y).0, empty.get_pixel(x, y).0);
            (0..3).all(|k| a[k].abs_diff(b[k]) <= 2)
        };
        let (cx, cy) = (100.0, 100.0);
        let d = (cam.eye() - DVec3::ZERO).length();
        let expected = cam.focal / (d * d - 1.0).sqrt();
        let mut radii = Vec::new();
        for k in 0..16 {
            let a = std::f64::consts::TAU * f64::from(k) / 16.0;
            let mut r = 0.0;
            while r < 100.0 {
                let (x, y) = (cx + r * a.cos(), cy + r * a.sin());
                if is_background(x as u32, y as u32) {
                    break;
                }
                r += 0.25;
            }
            radii.push(r);
        }
        for r in &radii {
            assert!((r - expected).abs() < 2.0, "radius {r} vs expected {expected}: {radii:?}");
        }
    }

    #[test]
    fn shading_varies_with_the_light() {
        let lum = |p: &Rgb<u8>| u32::from(p.0[0]) + u32::from(p.0[1]) + u32::from(p.0[2]);
        let (left_lit, _) = sphere_picture(Light { direction: Vec3::new(-1.0, 0.0, 0.3).normalize() });
        let (right_lit, _) = sphere_picture(Light { direction: Vec3::new(1.0, 0.0, 0.3).normalize() });
        let (l, r) = (left_lit.get_pixel(75, 100), left_lit.get_pixel(125, 100));
        assert!(lum(l) > lum(r) + 60, "{l:?} vs {r:?}");
        let (l, r) = (right_lit.get_pixel(75, 100), right_lit.get_pixel(125, 100));
        assert!(lum(r) > lum(l) + 60, "{l:?} vs {r:?}");
    }
}
