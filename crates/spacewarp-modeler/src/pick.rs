//! Where a ray meets the surface: the tool's position under the cursor.

use crate::camera::Ray;
use glam::DVec3;
use rayon::prelude::*;
use spacewarp_mesh::Mesh;

/// A ray's first hit on the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The point.
    pub point: DVec3,
    /// The face's unit normal there (towards the ray's origin side for a
    /// closed, outward mesh seen from outside).
    pub normal: DVec3,
    /// The distance along the ray.
    pub t: f64,
    /// The face.
    pub face: usize,
}

/// Möller–Trumbore: the distance along the ray to the triangle, if it hits.
fn hit_triangle(ray: &Ray, [a, b, c]: [DVec3; 3]) -> Option<f64> {
    let e1 = b - a;
    let e2 = c - a;
    let p = ray.dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-18 {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = ray.dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some(t)
}

/// The first face of `mesh` the ray hits.
#[must_use]
pub fn pick(mesh: &Mesh, ray: &Ray) -> Option<Hit> {
    let positions = mesh.positions();
    let best = mesh
        .faces()
        .par_iter()
        .enumerate()
        .filter_map(|(i, f)| {
            let tri = f.map(|v| positions[v as usize]);
            hit_triangle(ray, tri).map(|t| (t, i))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    best.map(|(t, face)| {
        let [a, b, c] = mesh.faces()[face].map(|v| positions[v as usize]);
        Hit { point: ray.origin + ray.dir * t, normal: (b - a).cross(c - a).normalize_or_zero(), t, face }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_at_the_sphere_hits_its_near_side() {
        let sphere = spacewarp_mesh::primitives::icosphere(1.0, 3);
        let ray = Ray { origin: DVec3::new(0.0, 0.0, 5.0), dir: -DVec3::Z };
        let hit = pick(&sphere, &ray).unwrap();
        assert!((hit.point.z - 1.0).abs() < 0.02 && hit.point.z <= 1.0 + 1e-12, "{}", hit.point);
        assert!(hit.normal.z > 0.99);
        let miss = Ray { origin: DVec3::new(2.0, 0.0, 5.0), dir: -DVec3::Z };
        assert!(pick(&sphere, &miss).is_none());
    }
}
