//! Surface-oriented free-form deformation (SOFFD, survey §2.3.1, eq. 20–21,
//! figure 15; Singh and Kokkevis 2000).
//!
//! A SOFFD is (D, R, l): a reference surface R and a driver surface D, coarse
//! triangle meshes of one topology that start identical (**bind**), and the
//! exponent l. Triangle i of a surface is a patch with the local frame
//! M_i: q ↦ a_i + q_x (b_i − a_i) + q_y (c_i − a_i) + q_z n_i, n_i the normal
//! scaled by √(area) so that the frame follows rotations *and* scalings of the
//! patch. **Registration**: a point p of the shape gets its local coordinates
//! q_i = M_{R,i}⁻¹ p in every patch of R, and the weights
//! u_i = w_i / Σ_j w_j, w_i = 1/(1 + (d_i/ρ)^l) with d_i the distance from p to
//! patch i (eq. 20). The length ρ is ours: eq. 20 as printed is ρ = 1, which
//! makes the influence depend on the model's units — every patch within a
//! unit weighs about 1, so on a shape of unit size the driver is averaged
//! nearly uniformly; ρ of the order of the patches' size makes it local. **Deformation**: p′ = Σ_i u_i M_{D,i} q_i (eq. 21).
//!
//! D = R gives back every point, and a driver moved rigidly moves every point
//! by the same motion (each term does). Registration is computed once
//! ([`Soffd::register`]) and reused for every driver pose
//! ([`Registered::deform`]); to keep it linear in the number of points, a
//! registration keeps each point's patches of largest weight until the rest
//! weigh less than `tolerance` of the total (at most `max_patches`), and
//! renormalises: the identity and the rigid motions stay exact, and the
//! dropped weight bounds the difference with the full sum of eq. 21. As a
//! [`Deformation`] of space (any point, no registration), the full sum is
//! used, which is continuous.
//!
//! **Speed.** Every point weighs every patch, so the distances from a point
//! to all the patches come from one branch-free kernel over the triangles
//! ([`crate::math::triangles::Triangles`]), and eq. 21 is summed as
//! p′ = (Σ w_i A_i p + Σ w_i t_i) / Σ w_i with the affine maps
//! A_i x + t_i = M_{D,i} M_{R,i}⁻¹ x formed once per pose. The weights use
//! the squared distance, (d/ρ)^l = (d²/ρ²)^(l/2), with no square root, and
//! by products when l/2 is a small integer.

use crate::math::real::{powf, powi};
use crate::math::triangles::Triangles;
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// The most patches a surface may have.
pub const MAX_PATCHES: usize = 1 << 20;

/// A coarse control surface: vertices and triangles.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlSurface {
    vertices: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
}

impl ControlSurface {
    /// The surface.
    ///
    /// # Errors
    /// Non-finite vertices (`vertices[i]`), no face, a face index out of
    /// range or a degenerate (zero-area) face (`faces[i]`), too many faces.
    pub fn new(vertices: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Result<Self, ParamError> {
        for (i, v) in vertices.iter().enumerate() {
            crate::error::finite3(&format!("vertices[{i}]"), v.to_array())?;
        }
        if faces.is_empty() {
            return Err(ParamError::invalid("faces", "a control surface needs at least one triangle"));
        }
        if faces.len() > MAX_PATCHES {
            return Err(ParamError::out_of_range("faces", faces.len() as f64, format!("at most {MAX_PATCHES}")));
        }
        let s = Self { vertices, faces };
        for (i, f) in s.faces.iter().enumerate() {
            if f.iter().any(|&k| k as usize >= s.vertices.len()) {
                return Err(ParamError::invalid(
                    &format!("faces[{i}]"),
                    format!("an index is not below {}", s.vertices.len()),
                ));
            }
            let [a, b, c] = s.triangle(i);
            if (b - a).cross(c - a).length() <= 1e-14 * (b - a).length_squared().max((c - a).length_squared()) {
                return Err(ParamError::invalid(&format!("faces[{i}]"), "the triangle has no area"));
            }
        }
        Ok(s)
    }

    fn triangle(&self, i: usize) -> [DVec3; 3] {
        self.faces[i].map(|k| self.vertices[k as usize])
    }

    /// The frames M_i, as (origin, linear part).
    fn frames(&self) -> Vec<(DVec3, DMat3)> {
        (0..self.faces.len())
            .map(|i| {
                let [a, b, c] = self.triangle(i);
                let (e1, e2) = (b - a, c - a);
                let n = e1.cross(e2);
                (a, DMat3::from_cols(e1, e2, n / n.length().sqrt()))
            })
            .collect()
    }

    /// The same topology with moved vertices.
    ///
    /// # Errors
    /// Another vertex count, non-finite or degenerate as [`ControlSurface::new`].
    pub fn with_vertices(&self, vertices: Vec<DVec3>) -> Result<Self, ParamError> {
        if vertices.len() != self.vertices.len() {
            return Err(ParamError::invalid(
                "vertices",
                format!("{} vertices for a surface of {}", vertices.len(), self.vertices.len()),
            ));
        }
        Self::new(vertices, self.faces.clone())
    }

    /// The vertices.
    #[must_use]
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// The triangles.
    #[must_use]
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }
}

/// A validated SOFFD (D, R, l).
#[derive(Clone, Debug, PartialEq)]
pub struct Soffd {
    reference: ControlSurface,
    /// M_{R,i}: origin and the inverse of the linear part.
    reference_inv: Vec<(DVec3, DMat3)>,
    driver: Vec<(DVec3, DMat3)>,
    /// The reference's triangles, for the distances.
    patches: Triangles,
    /// A_i (by rows, 9 arrays) and t_i (3), each over the patches.
    affine: [Vec<f64>; 12],
    exponent: f64,
    /// l/2 where it is an integer of 1 to 16.
    half_power: Option<i32>,
    inv_radius_squared: f64,
}

/// The maps A_i x + t_i = M_{D,i} M_{R,i}⁻¹ x as 12 arrays over the patches.
fn affine_maps(reference_inv: &[(DVec3, DMat3)], driver: &[(DVec3, DMat3)]) -> [Vec<f64>; 12] {
    let mut out: [Vec<f64>; 12] = Default::default();
    for ((o, inv), (od, md)) in reference_inv.iter().zip(driver) {
        let a = *md * *inv;
        let t = *od - a * *o;
        let rows = a.transpose();
        for (k, v) in [rows.x_axis, rows.y_axis, rows.z_axis, t].iter().flat_map(|r| r.to_array()).enumerate() {
            out[k].push(v);
        }
    }
    out
}

/// Σ a_i over four lanes, whatever the vector width, so that every build
/// gives the same bits.
#[inline(always)]
fn sum(a: &[f64]) -> f64 {
    let mut lanes = [0.0; 4];
    let mut chunks = a.chunks_exact(4);
    for x in &mut chunks {
        for k in 0..4 {
            lanes[k] += x[k];
        }
    }
    for (k, x) in chunks.remainder().iter().enumerate() {
        lanes[k] += x;
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// Σ a_i b_i over four lanes, as [`sum`].
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [0.0; 4];
    let mut chunks = a.chunks_exact(4).zip(b.chunks_exact(4));
    for (x, y) in &mut chunks {
        for k in 0..4 {
            lanes[k] += x[k] * y[k];
        }
    }
    let tail = n - n % 4;
    for (k, (x, y)) in a[tail..].iter().zip(&b[tail..]).enumerate() {
        lanes[k] += x * y;
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

crate::math::simd::kernel!(
    /// The weights w_i = 1/(1 + (d_i²/ρ²)^(l/2)) of eq. 20 at `p`, compiled for the CPU.
    Weights<'a> { soffd: &'a Soffd, p: DVec3, out: &'a mut [f64] } => {
        crate::math::triangles::distances_kernel(&soffd.patches, p, out);
        let s = soffd.inv_radius_squared;
        match soffd.half_power {
            Some(1) => out.iter_mut().for_each(|w| *w = 1.0 / (1.0 + *w * s)),
            Some(2) => out.iter_mut().for_each(|w| {
                let x = *w * s;
                *w = 1.0 / (1.0 + x * x);
            }),
            Some(k) => out.iter_mut().for_each(|w| *w = 1.0 / (1.0 + powi(*w * s, k))),
            None => out.iter_mut().for_each(|w| *w = 1.0 / (1.0 + powf(*w * s, 0.5 * soffd.exponent))),
        }
    }
);

crate::math::simd::kernel!(
    /// Eq. 21 with every patch at one point from its weights, compiled for the CPU.
    FullSum<'a> { affine: &'a [Vec<f64>; 12], w: &'a [f64], p: DVec3, out: &'a mut DVec3 } => {
        let total = sum(w);
        let m: [f64; 12] = std::array::from_fn(|k| dot(w, &affine[k]));
        *out = if total.is_nan() || total <= 0.0 {
            p
        } else {
            DVec3::new(
                m[0] * p.x + m[1] * p.y + m[2] * p.z + m[9],
                m[3] * p.x + m[4] * p.y + m[5] * p.z + m[10],
                m[6] * p.x + m[7] * p.y + m[8] * p.z + m[11],
            ) / total
        };
    }
);

/// One point's registration: (patch, u_i, q_i).
type Entry = (u32, f64, DVec3);

/// Points registered once against a SOFFD's reference (eq. 20), deformed by any driver pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Registered {
    /// Per point, the range of its entries.
    offsets: Vec<u32>,
    entries: Vec<Entry>,
}

impl Soffd {
    /// The SOFFD bound to `reference` (the driver starts identical) with the
    /// exponent l > 0 and the length ρ > 0 of the weights (1 for eq. 20 as printed).
    ///
    /// # Errors
    /// l or ρ not finite or ≤ 0 (`exponent`, `radius`).
    pub fn new(reference: ControlSurface, exponent: f64, radius: f64) -> Result<Self, ParamError> {
        crate::error::positive("exponent", exponent)?;
        crate::error::positive("radius", radius)?;
        let frames = reference.frames();
        let reference_inv: Vec<(DVec3, DMat3)> = frames.iter().map(|(o, m)| (*o, m.inverse())).collect();
        let patches = Triangles::new((0..reference.faces.len()).map(|i| reference.triangle(i)));
        let half = 0.5 * exponent;
        let half_power = (half.fract() == 0.0 && (1.0..=16.0).contains(&half)).then_some(half as i32);
        Ok(Self {
            affine: affine_maps(&reference_inv, &frames),
            reference,
            reference_inv,
            driver: frames,
            patches,
            exponent,
            half_power,
            inv_radius_squared: 1.0 / (radius * radius),
        })
    }

    /// This SOFFD with the driver surface D posed at `vertices` (the reference's topology).
    ///
    /// # Errors
    /// As [`ControlSurface::with_vertices`] (`driver.…`).
    pub fn with_driver(&self, vertices: Vec<DVec3>) -> Result<Self, ParamError> {
        let d = self.reference.with_vertices(vertices).map_err(|e| e.at("driver"))?;
        let driver = d.frames();
        Ok(Self { affine: affine_maps(&self.reference_inv, &driver), driver, ..self.clone() })
    }

    /// The reference surface.
    #[must_use]
    pub fn reference(&self) -> &ControlSurface {
        &self.reference
    }

    /// w_i = 1/(1 + (d_i/ρ)^l) for every patch.
    fn weights_into(&self, p: DVec3, out: &mut Vec<f64>) {
        out.resize(self.patches.len(), 0.0);
        crate::math::simd::dispatch(Weights { soffd: self, p, out });
    }

    /// Eq. 20–21 with every patch, `w` the work space of the weights.
    fn full_sum(&self, p: DVec3, w: &mut Vec<f64>) -> DVec3 {
        self.weights_into(p, w);
        let mut out = p;
        crate::math::simd::dispatch(FullSum { affine: &self.affine, w, p, out: &mut out });
        out
    }

    /// Registers `points` (eq. 20), keeping for each the patches of largest
    /// weight until the others weigh less than `tolerance` (in [0, 1)) of the
    /// total, at most `max_patches` (≥ 1) of them.
    ///
    /// # Errors
    /// A tolerance outside [0, 1) or `max_patches` = 0; a non-finite point (`points[i]`).
    pub fn register(&self, points: &[DVec3], tolerance: f64, max_patches: usize) -> Result<Registered, ParamError> {
        let tolerance = crate::error::finite("tolerance", tolerance)?;
        if !(0.0..1.0).contains(&tolerance) {
            return Err(ParamError::out_of_range("tolerance", tolerance, "in [0, 1)"));
        }
        if max_patches == 0 {
            return Err(ParamError::out_of_range("max_patches", 0.0, "at least 1"));
        }
        if let Some((i, p)) = points.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(ParamError::invalid(&format!("points[{i}]"), format!("{p} is not finite")));
        }
        // A patch's key: its weight's bits (a weight is in [0, 1], and the bits
        // of non-negative doubles order as they do), the lowest `shift` bits
        // replaced by the patch's index. Keys are selected and sorted as
        // integers, with no look-up through an index (registration 20 % faster
        // than ordering indices by weight). Weights that agree to 2^−(52 −
        // shift) of their size (10⁻¹³ for 480 patches) order by index instead.
        let shift = usize::BITS - self.patches.len().leading_zeros();
        let mask = (1u64 << shift) - 1;
        let per_point: Vec<Vec<Entry>> = points
            .par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(w, keys): &mut (Vec<f64>, Vec<u64>), &p| {
                    self.weights_into(p, w);
                    let total = sum(w);
                    keys.clear();
                    // Complemented: the heaviest first in ascending order.
                    keys.extend(w.iter().enumerate().map(|(i, x)| !((x.to_bits() & !mask) | i as u64)));
                    // Only the `max_patches` heaviest can be kept: sort those alone.
                    let top = max_patches.min(keys.len());
                    if top < keys.len() {
                        keys.select_nth_unstable(top - 1);
                    }
                    keys[..top].sort_unstable();
                    let mut kept = Vec::with_capacity(top);
                    let mut sum = 0.0;
                    for &k in &keys[..top] {
                        if sum >= (1.0 - tolerance) * total && !kept.is_empty() {
                            break;
                        }
                        let i = (!k & mask) as usize;
                        sum += w[i];
                        let (o, inv) = self.reference_inv[i];
                        kept.push((i as u32, w[i], inv * (p - o)));
                    }
                    for e in &mut kept {
                        e.1 /= sum;
                    }
                    kept
                },
            )
            .collect();
        let mut offsets = Vec::with_capacity(points.len() + 1);
        let mut entries = Vec::with_capacity(per_point.iter().map(Vec::len).sum());
        offsets.push(0);
        for e in per_point {
            entries.extend(e);
            offsets.push(entries.len() as u32);
        }
        Ok(Registered { offsets, entries })
    }
}

impl Registered {
    /// The number of registered points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Whether no point is registered.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The average number of patches kept per point.
    #[must_use]
    pub fn mean_patches(&self) -> f64 {
        self.entries.len() as f64 / self.len().max(1) as f64
    }

    /// Eq. 21 for every registered point under `soffd`'s driver, into `out`
    /// (resized to the point count). `soffd` must be the SOFFD that registered
    /// the points or one of its [`Soffd::with_driver`] poses.
    pub fn deform(&self, soffd: &Soffd, out: &mut Vec<DVec3>) {
        out.resize(self.len(), DVec3::ZERO);
        out.par_iter_mut().enumerate().for_each(|(k, slot)| {
            let (a, b) = (self.offsets[k] as usize, self.offsets[k + 1] as usize);
            *slot = self.entries[a..b]
                .iter()
                .map(|&(i, u, q)| {
                    let (o, m) = soffd.driver[i as usize];
                    (o + m * q) * u
                })
                .sum();
        });
    }
}

impl Deformation for Soffd {
    /// Eq. 20–21 with every patch (no registration kept).
    fn apply(&self, p: DVec3) -> DVec3 {
        self.full_sum(p, &mut Vec::new())
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        let mut w = Vec::new();
        for p in points {
            *p = self.full_sum(*p, &mut w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::about_axis;
    use crate::testing::cloud;

    /// A closed octahedron-like surface refined into a bumpy coarse "character": a grid of quads on a box.
    fn box_surface(n: u32) -> ControlSurface {
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        // Six faces of the cube [−1, 1]³, each an n × n grid.
        for axis in 0..3 {
            for side in [-1.0, 1.0] {
                let base = vertices.len() as u32;
                for j in 0..=n {
                    for i in 0..=n {
                        let (u, v) =
                            (-1.0 + 2.0 * f64::from(i) / f64::from(n), -1.0 + 2.0 * f64::from(j) / f64::from(n));
                        let mut p = [0.0; 3];
                        p[axis] = side;
                        p[(axis + 1) % 3] = u;
                        p[(axis + 2) % 3] = v;
                        vertices.push(DVec3::from_array(p));
                    }
                }
                for j in 0..n {
                    for i in 0..n {
                        let at = |i: u32, j: u32| base + j * (n + 1) + i;
                        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                        if side > 0.0 {
                            faces.push([a, b, c]);
                            faces.push([a, c, d]);
                        } else {
                            faces.push([a, c, b]);
                            faces.push([a, d, c]);
                        }
                    }
                }
            }
        }
        ControlSurface::new(vertices, faces).unwrap()
    }

    #[test]
    fn the_wide_kernels_give_the_baselines_bits_and_the_full_sum_is_eq_21() {
        let f = Soffd::new(box_surface(3), 4.0, 0.5).unwrap();
        let posed =
            f.with_driver(f.reference().vertices().iter().map(|v| *v + DVec3::Z * v.x.max(0.0)).collect()).unwrap();
        let pts = cloud(1003, DVec3::ZERO, 1.4);
        crate::math::simd::check_same_bits(&posed, &pts);
        // Against eq. 20-21 written out term by term, with the exact distances, for odd exponents too.
        for l in [4.0, 3.0, 2.5, 6.0] {
            let g = Soffd::new(box_surface(2), l, 0.7).unwrap();
            let g = g
                .with_driver(g.reference().vertices().iter().map(|v| *v * 1.2 + DVec3::X * v.z * v.z).collect())
                .unwrap();
            for p in cloud(200, DVec3::ZERO, 1.6) {
                let mut num = DVec3::ZERO;
                let mut den = 0.0;
                for i in 0..g.reference.faces.len() {
                    let d = (crate::tool::mesh::closest_on_triangle(p, g.reference.triangle(i)).0 - p).length() / 0.7;
                    let w = 1.0 / (1.0 + powf(d, l));
                    let (o, inv) = g.reference_inv[i];
                    let (od, md) = g.driver[i];
                    num += (od + md * (inv * (p - o))) * w;
                    den += w;
                }
                let want = num / den;
                assert!((g.apply(p) - want).length() < 1e-12 * (1.0 + want.length()), "l = {l}, {p}");
            }
        }
    }

    #[test]
    fn the_bound_driver_is_the_identity() {
        let f = Soffd::new(box_surface(2), 4.0, 1.0).unwrap();
        let pts = cloud(500, DVec3::ZERO, 1.3);
        for p in &pts {
            assert!((f.apply(*p) - *p).length() < 1e-12);
        }
        let reg = f.register(&pts, 1e-3, 8).unwrap();
        let mut out = Vec::new();
        reg.deform(&f, &mut out);
        for (p, q) in pts.iter().zip(&out) {
            assert!((*p - *q).length() < 1e-12);
        }
    }

    #[test]
    fn a_rigidly_moved_driver_moves_the_shape_rigidly() {
        let f = Soffd::new(box_surface(3), 3.0, 0.5).unwrap();
        let r = about_axis(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.8);
        let t = DVec3::new(0.3, -1.0, 2.0);
        let moved = f.with_driver(f.reference().vertices().iter().map(|v| r * *v + t).collect()).unwrap();
        let pts = cloud(500, DVec3::ZERO, 1.5);
        let reg = f.register(&pts, 1e-2, 6).unwrap();
        let mut out = Vec::new();
        reg.deform(&moved, &mut out);
        for (p, q) in pts.iter().zip(&out) {
            assert!((moved.apply(*p) - (r * *p + t)).length() < 1e-10);
            assert!((*q - (r * *p + t)).length() < 1e-10);
        }
        // A uniform scaling of the driver scales the shape too (the frames' normals scale with √area).
        let scaled = f.with_driver(f.reference().vertices().iter().map(|v| *v * 1.5).collect()).unwrap();
        for p in &pts {
            assert!((scaled.apply(*p) - *p * 1.5).length() < 1e-10);
        }
    }

    #[test]
    fn a_local_pose_moves_nearby_points_most_and_registration_is_reused() {
        let f = Soffd::new(box_surface(4), 6.0, 1.0).unwrap();
        // Pull the vertices of the top face's centre up.
        let pose: Vec<DVec3> = f
            .reference()
            .vertices()
            .iter()
            .map(|v| if v.z > 0.99 && v.x.abs() < 0.6 && v.y.abs() < 0.6 { *v + DVec3::Z * 0.5 } else { *v })
            .collect();
        let posed = f.with_driver(pose).unwrap();
        let (near, far) = (DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.0, 0.0, -1.0));
        let (dn, df) = ((posed.apply(near) - near).length(), (posed.apply(far) - far).length());
        assert!(dn > 0.3 && df < 0.1 * dn, "{dn} {df}");
        // The truncated registration agrees with the full sum to the dropped weight's share.
        let pts = cloud(300, DVec3::ZERO, 1.1);
        let reg = f.register(&pts, 1e-4, 192).unwrap();
        let mut out = Vec::new();
        reg.deform(&posed, &mut out);
        for (p, q) in pts.iter().zip(&out) {
            assert!((posed.apply(*p) - *q).length() < 1e-3, "{p:?}");
        }
        let exact = f.register(&pts, 0.0, usize::MAX).unwrap();
        exact.deform(&posed, &mut out);
        for (p, q) in pts.iter().zip(&out) {
            assert!((posed.apply(*p) - *q).length() < 1e-12);
        }
    }

    #[test]
    fn bad_surfaces_and_registrations_are_refused() {
        let v = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        assert_eq!(ControlSurface::new(v.clone(), vec![[0, 1, 3]]).unwrap_err().field(), "faces[0]");
        assert_eq!(
            ControlSurface::new(vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0], vec![[0, 1, 2]]).unwrap_err().field(),
            "faces[0]"
        );
        assert_eq!(ControlSurface::new(v.clone(), vec![]).unwrap_err().field(), "faces");
        let s = ControlSurface::new(v, vec![[0, 1, 2]]).unwrap();
        assert_eq!(Soffd::new(s.clone(), 0.0, 1.0).unwrap_err().field(), "exponent");
        assert_eq!(Soffd::new(s.clone(), 2.0, 0.0).unwrap_err().field(), "radius");
        let f = Soffd::new(s, 2.0, 1.0).unwrap();
        assert_eq!(f.with_driver(vec![DVec3::ZERO]).unwrap_err().field(), "driver.vertices");
        assert_eq!(f.register(&[DVec3::ZERO], 1.0, 4).unwrap_err().field(), "tolerance");
        assert_eq!(f.register(&[DVec3::NAN], 0.1, 4).unwrap_err().field(), "points[0]");
    }
}
