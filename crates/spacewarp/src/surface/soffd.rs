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
//! by products when l/2 is a small integer. Registration selects a point's
//! heaviest patches as integer keys, among the few weights that a vectorised
//! bisection over quarter binades leaves ([`heaviest_keys`]), and fills one
//! block of points per task with no per-point allocation.

use crate::error::finite3;
use crate::handle::{Handle, Role};
use crate::kind::KindSpec;
use crate::math::real::{powf, powi};
use crate::math::triangles::Triangles;
use crate::spec::{default_one, mesh};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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

/// Points per block of a registration.
const REGISTER_BLOCK: usize = 1024;

/// The registration of up to [`REGISTER_BLOCK`] consecutive points.
#[derive(Clone, Debug, PartialEq)]
struct Block {
    /// Per point, the end of its entries (the start is the point before's end).
    ends: Vec<u32>,
    entries: Vec<Entry>,
}

impl Block {
    /// The entries of the block's point `k`.
    fn point(&self, k: usize) -> &[Entry] {
        let start = if k == 0 { 0 } else { self.ends[k - 1] as usize };
        &self.entries[start..self.ends[k] as usize]
    }
}

/// Points registered once against a SOFFD's reference (eq. 20), deformed by any driver pose.
///
/// Kept in blocks of consecutive points, each filled by one thread with no
/// per-point allocation and no copy after (a registration of 10⁵ points keeps
/// some 10⁸ bytes).
#[derive(Clone, Debug, PartialEq)]
pub struct Registered {
    blocks: Vec<Block>,
    len: usize,
}

crate::math::simd::kernel!(
    /// [`heaviest_keys`] and the sum of the weights, compiled for the CPU.
    Heaviest<'a> { w: &'a [f64], top: usize, shift: u32, keys: &'a mut Vec<u64>, total: &'a mut f64 } => {
        heaviest_keys(w, top, shift, keys);
        *total = sum(w);
    }
);

/// The complemented keys of the `top` heaviest weights of `w`, sorted: the
/// heaviest first.
///
/// A key is the weight's bits (weights are in [0, 1], and the bits of
/// non-negative doubles order as they do) with the lowest `shift` bits
/// replaced by the patch's index, complemented. Keys are selected and sorted
/// as integers, with no look-up through an index. Weights that agree to
/// 2^−(52 − shift) of their size (10⁻¹³ for 480 patches) order by index.
///
/// Only the weights that can be among the `top` get a key: a bisection,
/// each step a count that vectorises, finds the fewest quarter binades below
/// the heaviest weight that hold `top` weights, and only those (some 10 %
/// of the weights for 32 of 480 patches) are selected. The result is the
/// selection of all the keys, bit for bit.
#[inline(always)]
fn heaviest_keys(w: &[f64], top: usize, shift: u32, keys: &mut Vec<u64>) {
    /// Bits of a quarter binade.
    const QUARTER: u32 = 50;
    /// The quarter binades searched below the heaviest weight (16 binades).
    const STEPS: u64 = 64;
    let mask = (1u64 << shift) - 1;
    let key = |i: usize, x: f64| !((x.to_bits() & !mask) | i as u64);
    keys.clear();
    let top = top.min(w.len());
    if top == 0 {
        return;
    }
    // The keys' weight bits above `floor(b)` lie within b + 1 quarter binades
    // of the heaviest (all of them past the search). Compared as the keys
    // are, with the index's bits cleared: ties on those bits fall on one
    // side. (As signed integers: non-negative doubles' bits are below 2⁶³,
    // and the signed compare vectorises on every width.)
    let bits = |x: f64| (x.to_bits() & !mask) as i64;
    // (The integers' maximum vectorises; the floats' would not, for NaN's sake.)
    let heaviest = w.iter().map(|x| x.to_bits()).max().unwrap_or(0);
    let floor = |b: u64| match ((b + 1) << QUARTER, b + 1 < STEPS) {
        (drop, true) if drop <= heaviest => (heaviest - drop) as i64,
        _ => -1,
    };
    let above = |b: u64| {
        let f = floor(b);
        w.iter().map(|&x| u32::from(bits(x) > f)).sum::<u32>() as usize
    };
    let (mut lo, mut hi) = (0, STEPS - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if above(mid) >= top {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    let f = floor(lo);
    // Eight weights at a time: most groups hold none above the floor.
    for (g, group) in w.chunks(8).enumerate() {
        if group.iter().fold(false, |any, &x| any | (bits(x) > f)) {
            for (j, &x) in group.iter().enumerate() {
                if bits(x) > f {
                    keys.push(key(8 * g + j, x));
                }
            }
        }
    }
    if top < keys.len() {
        keys.select_nth_unstable(top - 1);
        keys.truncate(top);
    }
    keys.sort_unstable();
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
        let shift = usize::BITS - self.patches.len().leading_zeros();
        let mask = (1u64 << shift) - 1;
        let top = max_patches.min(self.patches.len());
        let blocks = points
            .par_chunks(REGISTER_BLOCK)
            .map_init(
                || (Vec::new(), Vec::new()),
                |(w, keys): &mut (Vec<f64>, Vec<u64>), block| {
                    let mut ends = Vec::with_capacity(block.len());
                    // The most a block keeps with up to 64 patches a point (pages it does
                    // not fill are never touched); more grow it, so that a large
                    // `max_patches` on a large surface reserves no more than it keeps.
                    let mut entries: Vec<Entry> = Vec::with_capacity(block.len() * top.min(64));
                    for &p in block {
                        self.weights_into(p, w);
                        let mut total = 0.0;
                        crate::math::simd::dispatch(Heaviest { w, top, shift, keys, total: &mut total });
                        let first = entries.len();
                        let mut sum = 0.0;
                        for &k in keys.iter() {
                            if sum >= (1.0 - tolerance) * total && entries.len() > first {
                                break;
                            }
                            let i = (!k & mask) as usize;
                            sum += w[i];
                            let (o, inv) = self.reference_inv[i];
                            entries.push((i as u32, w[i], inv * (p - o)));
                        }
                        for e in &mut entries[first..] {
                            e.1 /= sum;
                        }
                        ends.push(entries.len() as u32);
                    }
                    Block { ends, entries }
                },
            )
            .collect();
        Ok(Registered { blocks, len: points.len() })
    }
}

impl Registered {
    /// The number of registered points.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no point is registered.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The average number of patches kept per point.
    #[must_use]
    pub fn mean_patches(&self) -> f64 {
        self.blocks.iter().map(|b| b.entries.len()).sum::<usize>() as f64 / self.len.max(1) as f64
    }

    /// Eq. 21 for every registered point under `soffd`'s driver, into `out`
    /// (resized to the point count). `soffd` must be the SOFFD that registered
    /// the points or one of its [`Soffd::with_driver`] poses.
    pub fn deform(&self, soffd: &Soffd, out: &mut Vec<DVec3>) {
        out.resize(self.len, DVec3::ZERO);
        out.par_chunks_mut(REGISTER_BLOCK).zip(&self.blocks).for_each(|(slots, block)| {
            for (k, slot) in slots.iter_mut().enumerate() {
                *slot = block
                    .point(k)
                    .iter()
                    .map(|&(i, u, q)| {
                        let (o, m) = soffd.driver[i as usize];
                        (o + m * q) * u
                    })
                    .sum();
            }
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

fn default_exponent() -> f64 {
    4.0
}

/// Parameters of `kind = "soffd"` (survey §2.3.1, eq. 20–21; Singh and Kokkevis).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SoffdSpec {
    /// The reference surface's vertices: a coarse version of the shape.
    pub vertices: Vec<[f64; 3]>,
    /// Its triangles, as vertex indices.
    pub faces: Vec<[u32; 3]>,
    /// The driver surface's vertices (the same topology), posed.
    pub driver: Vec<[f64; 3]>,
    /// The exponent l of the weights 1/(1 + (d/radius)^l) (> 0, default 4).
    #[serde(default = "default_exponent")]
    pub exponent: f64,
    /// The length the distances are measured in (> 0; default 1, eq. 20 as printed): about a patch's size for local control.
    #[serde(default = "default_one")]
    pub radius: f64,
}

impl SoffdSpec {
    /// The SOFFD posed at the driver.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::surface::soffd::Soffd, ParamError> {
        use crate::surface::soffd::{ControlSurface, Soffd};
        let v = self.vertices.iter().map(|p| DVec3::from_array(*p)).collect();
        let reference = ControlSurface::new(v, self.faces.clone())?;
        let driver = self
            .driver
            .iter()
            .enumerate()
            .map(|(i, p)| finite3(&format!("driver[{i}]"), *p))
            .collect::<Result<Vec<_>, _>>()?;
        Soffd::new(reference, self.exponent, self.radius)?.with_driver(driver)
    }
}

impl KindSpec for SoffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        vec![
            Handle::new(Role::Reference, mesh(&self.vertices, &self.faces), "vertices"),
            Handle::new(Role::Deformed, mesh(&self.driver, &self.faces), "driver"),
        ]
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
                    let d = (crate::math::closest_on_triangle(p, g.reference.triangle(i)).0 - p).length() / 0.7;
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

    /// The complemented keys of the `top` heaviest weights by sorting all of them.
    fn all_keys_sorted(w: &[f64], top: usize, shift: u32) -> Vec<u64> {
        let mask = (1u64 << shift) - 1;
        let mut k: Vec<u64> = w.iter().enumerate().map(|(i, x)| !((x.to_bits() & !mask) | i as u64)).collect();
        k.sort_unstable();
        k.truncate(top);
        k
    }

    #[test]
    fn the_heaviest_keys_are_those_of_a_full_sort() {
        let mut state = 7u64;
        let mut next = move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in [483_usize, 480, 9, 5, 1] {
            let shift = usize::BITS - n.leading_zeros();
            let sets: Vec<(&str, Vec<f64>)> = vec![
                ("uniform", (0..n).map(|_| next()).collect()),
                ("soffd weights", (0..n).map(|_| 1.0 / (1.0 + (2.0 * next() / 0.2).powi(4))).collect()),
                ("mostly tiny", (0..n).map(|_| next().powi(16)).collect()),
                ("over 40 decades", (0..n).map(|_| 10f64.powf(-40.0 * next())).collect()),
                ("all equal", vec![0.5; n]),
                // Exactly on the quarter binades that the bisection compares with.
                (
                    "on the floors",
                    (0..n).map(|i| f64::from_bits(1f64.to_bits() - ((((i * 7) % 23) as u64) << 50))).collect(),
                ),
                // A few ulps above them: equal to them once the index's bits are cleared.
                (
                    "just above the floors",
                    (0..n)
                        .map(|i| f64::from_bits(1f64.to_bits() - ((((i * 7) % 23) as u64) << 50) + (i % 3) as u64))
                        .collect(),
                ),
                ("zeros and a few", (0..n).map(|i| if i % 37 == 3 { next() } else { 0.0 }).collect()),
                ("one and the subnormal", (0..n).map(|i| if i == n / 2 { 1.0 } else { 1e-310 }).collect()),
            ];
            for (name, w) in &sets {
                for top in [1, 2, 8, 31, 32, 100, n.saturating_sub(1).max(1), n, n + 5] {
                    let mut keys = Vec::new();
                    heaviest_keys(w, top, shift, &mut keys);
                    assert_eq!(keys, all_keys_sorted(w, top, shift), "{name}, {n} weights, top {top}");
                    let (mut wide, mut total) = (Vec::new(), 0.0);
                    crate::math::simd::dispatch(Heaviest { w, top, shift, keys: &mut wide, total: &mut total });
                    assert_eq!(wide, keys, "{name}: wide");
                    assert_eq!(total.to_bits(), sum(w).to_bits(), "{name}: wide sum");
                }
            }
        }
    }

    #[test]
    fn a_registration_in_several_blocks_keeps_each_points_heaviest_patches() {
        let f = Soffd::new(box_surface(4), 4.0, 0.5).unwrap();
        let pts = cloud(2 * REGISTER_BLOCK + 37, DVec3::ZERO, 1.3);
        let (tolerance, most) = (1e-3, 8);
        let reg = f.register(&pts, tolerance, most).unwrap();
        assert_eq!(reg.len(), pts.len());
        assert_eq!(reg.blocks.len(), 3);
        let patches = f.patches.len();
        let shift = usize::BITS - patches.leading_zeros();
        let mut w = Vec::new();
        for (k, &p) in pts.iter().enumerate() {
            // The rule of `register` from every weight, sorted in full.
            f.weights_into(p, &mut w);
            let total = sum(&w);
            let mut expected = Vec::new();
            let mut kept = 0.0;
            for key in all_keys_sorted(&w, most, shift) {
                if kept >= (1.0 - tolerance) * total && !expected.is_empty() {
                    break;
                }
                let i = (!key & ((1u64 << shift) - 1)) as usize;
                kept += w[i];
                let (o, inv) = f.reference_inv[i];
                expected.push((i as u32, w[i], inv * (p - o)));
            }
            for e in &mut expected {
                e.1 /= kept;
            }
            assert_eq!(reg.blocks[k / REGISTER_BLOCK].point(k % REGISTER_BLOCK), &expected[..], "point {k}");
        }
        // Every patch kept: the full sum of eq. 21 in every block.
        let pose: Vec<DVec3> =
            f.reference().vertices().iter().map(|v| *v + DVec3::new(0.1 * v.z, 0.0, 0.2 * v.x * v.y)).collect();
        let posed = f.with_driver(pose).unwrap();
        let mut out = Vec::new();
        f.register(&pts, 0.0, usize::MAX).unwrap().deform(&posed, &mut out);
        assert_eq!(out.len(), pts.len());
        for (p, q) in pts.iter().zip(&out) {
            assert!((posed.apply(*p) - *q).length() < 1e-12, "{p:?}");
        }
        assert!(f.register(&[], tolerance, most).unwrap().is_empty());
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
