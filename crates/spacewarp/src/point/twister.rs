//! Twister: a screw motion between two frames, weighted in space (survey §2.1.5,
//! eq. 11–12; I. Llamas, B. Kim, J. Gargus, J. Rossignac, C. Shaw, "Twister: a
//! space-warp operator for the two-handed editing of 3D shapes", SIGGRAPH 2003).
//!
//! The frame (o, u, v, w) goes to (o′, u′, v′, w′) by the screw motion of axis
//! direction d through the point a, angle α and slide d·(o′ − o) (eq. 11). A point
//! p gets the fraction t(p) of it, t(p) = cos²(π‖p − o‖/2r) inside the ball of
//! radius r about o and 0 outside (eq. 12): it is rotated by tα about the axis
//! and slid by t·slide along it. At o the weight is 1 with zero gradient, so o
//! goes to o′ and the Jacobian there is the rotation, which maps u, v, w to u′,
//! v′, w′.
//!
//! The axis and angle come from the rotation Q = [u′ v′ w′][u v w]ᵀ (by its
//! quaternion, which is eq. 11's d and α without its division by ‖g‖ when the
//! rotation vanishes; a test checks that the two agree). The point on the axis is
//! a = (o + o′ − (d·(o′ − o)) d)/2 + d × (o′ − o) / (2 tan(α/2)): the survey prints
//! d × (o − o′), which with α measured right-handed about d puts a on the wrong
//! side of the chord (rotating (1, 0, 0) by 90° about e_z through the origin gives
//! a = (1, 1, 0) with the printed sign); the test `maps_frame_to_frame_at_the_centre` fails with it.
//! For α = 0 the screw is the pure translation o′ − o. Simultaneous twists add their weighted
//! displacements (a [`crate::combine::Blend`] with unit weights).
//!
//! The two-point constraint: [`Twister::constrained`] makes each twist's weight
//! a combination Σ_j A_ij t_j(p) of the cos² fields, with A the inverse of the
//! matrix T_ij = t_j(o_i), so that twist i has weight 1 at its own centre and 0 at
//! the others': every centre then goes exactly to its target, however close the
//! centres are (the survey defers to the paper for this construction; ours meets
//! the same constraint, exactly).
//!
//! ```
//! use spacewarp::{Deformation, point::{Twister, WeightedTwist}};
//! use glam::DVec3;
//! let tw = WeightedTwist::from_frames(DVec3::ZERO, [DVec3::X, DVec3::Y], DVec3::new(0.0, 0.0, 0.5), [DVec3::Y, -DVec3::X], 1.0)?;
//! let f = Twister::new(vec![tw]);
//! assert!((f.apply(DVec3::ZERO) - DVec3::new(0.0, 0.0, 0.5)).length() < 1e-12);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::{direction, finite, finite3};
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::cos2_derivative;
use crate::math::outer;
use crate::math::real::tan;
use crate::math::rotation::{about_axis, from_sin_cos};
use crate::math::sincos::{sin_cos, sin_cos_block};
use crate::placement::{placed, placed_handles, Axis, PlacementParams};
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DQuat, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One weighted twist: the screw motion from a frame to another and its ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightedTwist {
    origin: DVec3,
    target: DVec3,
    radius: f64,
    axis: DVec3,
    point: DVec3,
    alpha: f64,
    slide: f64,
    translation: DVec3,
}

impl WeightedTwist {
    /// The twist that takes the frame (`o`, u, v, u×v) to (`o2`, u′, v′, u′×v′), in the
    /// ball of `radius` about `o`; the frames are given as [u, v] and must be orthonormal.
    ///
    /// # Errors
    /// Values that are not finite, frames that are not orthonormal (to 1e-9), or a
    /// radius that is not positive.
    pub fn from_frames(o: DVec3, from: [DVec3; 2], o2: DVec3, to: [DVec3; 2], radius: f64) -> Result<Self, ParamError> {
        if !o.is_finite() || !o2.is_finite() {
            return Err(ParamError::invalid("origin", "must be finite"));
        }
        crate::error::positive("radius", radius)?;
        let frame = |name: &str, [u, v]: [DVec3; 2]| -> Result<DMat3, ParamError> {
            let ok = u.is_finite()
                && v.is_finite()
                && (u.length() - 1.0).abs() < 1e-9
                && (v.length() - 1.0).abs() < 1e-9
                && u.dot(v).abs() < 1e-9;
            if ok {
                Ok(DMat3::from_cols(u, v, u.cross(v)))
            } else {
                Err(ParamError::invalid(name, "u and v must be unit vectors, perpendicular to each other"))
            }
        };
        let q = frame("to", to)? * frame("from", from)?.transpose();
        let (mut axis, mut alpha) = DQuat::from_mat3(&q).normalize().to_axis_angle();
        if alpha > std::f64::consts::PI {
            alpha = std::f64::consts::TAU - alpha;
            axis = -axis;
        }
        let delta = o2 - o;
        if alpha < 1e-12 || !axis.is_finite() {
            // A pure translation.
            let axis = delta.try_normalize().unwrap_or(DVec3::Z);
            return Ok(Self {
                origin: o,
                target: o2,
                radius,
                axis,
                point: o,
                alpha: 0.0,
                slide: delta.length(),
                translation: delta,
            });
        }
        let slide = axis.dot(delta);
        // Eq. 11's a, with the sign of its cross product corrected (see the module doc).
        let point = 0.5 * (o + o2 - slide * axis) + axis.cross(o2 - o) / (2.0 * tan(0.5 * alpha));
        Ok(Self { origin: o, target: o2, radius, axis, point, alpha, slide, translation: slide * axis })
    }

    /// x = ‖p − o‖/r, the argument of eq. 12's cos²(πx/2).
    #[inline(always)]
    fn reach(&self, p: DVec3) -> f64 {
        (p - self.origin).length_squared().sqrt() / self.radius
    }

    /// Eq. 12's weight and its gradient.
    #[inline]
    fn weight(&self, p: DVec3) -> (f64, DVec3) {
        let u = p - self.origin;
        let d = u.length();
        let x = d / self.radius;
        let g = if d > 0.0 { u * (cos2_derivative(x) / (self.radius * d)) } else { DVec3::ZERO };
        (cos2(x), g)
    }

    /// The rotation angle α of eq. 11 (radians, in [0, π]).
    #[must_use]
    pub fn angle(&self) -> f64 {
        self.alpha
    }

    /// The unit axis direction d of eq. 11.
    #[must_use]
    pub fn axis(&self) -> DVec3 {
        self.axis
    }
}

/// Simultaneous weighted twists whose displacements add (§2.1.5).
#[derive(Clone, Debug, PartialEq)]
pub struct Twister {
    twists: Vec<WeightedTwist>,
    /// Row i: the coefficients of twist i's weight in the cos² fields; identity
    /// unless constrained.
    mix: Option<Vec<Vec<f64>>>,
}

impl Twister {
    /// Twists weighted by their own cos² fields (eq. 12).
    #[must_use]
    pub fn new(twists: Vec<WeightedTwist>) -> Self {
        Self { twists, mix: None }
    }

    /// Twists whose weights are mixed so that every centre reaches its target exactly.
    ///
    /// # Errors
    /// When the matrix t_j(o_i) is singular (two twists share a centre), or for
    /// more than [`MAX_TWISTS`] twists.
    pub fn constrained(twists: Vec<WeightedTwist>) -> Result<Self, ParamError> {
        let n = twists.len();
        if n > MAX_TWISTS {
            return Err(ParamError::out_of_range(
                "twists",
                n as f64,
                format!("at most {MAX_TWISTS} constrained twists"),
            ));
        }
        // w_i(p) = Σ_j A_ij t_j(p) must be δ_ik at o_k: A M = I with M_jk = t_j(o_k).
        let t: Vec<Vec<f64>> = twists.iter().map(|a| twists.iter().map(|b| a.weight(b.origin).0).collect()).collect();
        let inv = invert(t).ok_or_else(|| {
            ParamError::invalid("twists", "two twists have the same centre: the constraint matrix is singular")
        })?;
        debug_assert_eq!(inv.len(), n);
        Ok(Self { twists, mix: Some(inv) })
    }

    /// Calls `visit` with every twist and its weight and weight gradient at p,
    /// without allocating.
    #[inline]
    fn for_each_weight(&self, p: DVec3, mut visit: impl FnMut(&WeightedTwist, f64, DVec3)) {
        match &self.mix {
            None => {
                for t in &self.twists {
                    let (w, g) = t.weight(p);
                    visit(t, w, g);
                }
            }
            Some(a) => {
                let mut raw = [(0.0, DVec3::ZERO); MAX_TWISTS];
                for (r, t) in raw.iter_mut().zip(&self.twists) {
                    *r = t.weight(p);
                }
                for (row, t) in a.iter().zip(&self.twists) {
                    let (w, g) = row
                        .iter()
                        .zip(&raw)
                        .fold((0.0, DVec3::ZERO), |(w, g), (aij, (wj, gj))| (w + aij * wj, g + *aij * *gj));
                    visit(t, w, g);
                }
            }
        }
    }
}

/// The most twists a constrained twister mixes (its weights live on the stack).
pub const MAX_TWISTS: usize = 64;

/// The inverse of a small square matrix by Gauss–Jordan elimination with partial pivoting.
fn invert(mut m: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    let mut inv: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect()).collect();
    for col in 0..n {
        let pivot = (col..n).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[pivot][col].abs() < 1e-12 {
            return None;
        }
        m.swap(col, pivot);
        inv.swap(col, pivot);
        let d = m[col][col];
        for j in 0..n {
            m[col][j] /= d;
            inv[col][j] /= d;
        }
        for row in 0..n {
            if row != col {
                let f = m[row][col];
                for j in 0..n {
                    m[row][j] -= f * m[col][j];
                    inv[row][j] -= f * inv[col][j];
                }
            }
        }
    }
    Some(inv)
}

/// cos²(πx/2) for |x| < 1, else 0, by the block sines' arithmetic
/// ([`crate::math::sincos`]): what the block kernel computes for each point.
#[inline(always)]
fn cos2(x: f64) -> f64 {
    if x.abs() >= 1.0 {
        0.0
    } else {
        let c = sin_cos(std::f64::consts::FRAC_PI_2 * x).1;
        c * c
    }
}

impl Deformation for Twister {
    fn apply(&self, p: DVec3) -> DVec3 {
        let mut one = [p];
        let (m, k) = (self.twists.len(), if self.mix.is_some() { self.twists.len() } else { 0 });
        // On the stack up to MAX_TWISTS (a constrained twister's bound; a loose one may have more).
        let (mut raw, mut mixed) = ([[0.0; 1]; MAX_TWISTS], [[0.0; 1]; MAX_TWISTS]);
        let mut many = Vec::new();
        let raw = if m <= MAX_TWISTS {
            &mut raw[..m]
        } else {
            many.resize(m, [0.0; 1]);
            &mut many[..]
        };
        twister_block::<1>(self, &mut one, raw, &mut mixed[..k]);
        one[0]
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(TwisterChunk { f: self, points });
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let mut j = DMat3::IDENTITY;
        self.for_each_weight(p, |t, w, g| {
            if w == 0.0 && g == DVec3::ZERO {
                return;
            }
            let r = about_axis(t.axis, w * t.alpha);
            // d/dt of the screw at p: α d × (R(p − a)) + slide d.
            let dt = t.alpha * t.axis.cross(r * (p - t.point)) + t.translation;
            j += r - DMat3::IDENTITY + outer(dt, g);
        });
        j
    }

    fn support(&self) -> Option<Aabb> {
        let mut it = self.twists.iter().map(|t| Aabb::cube(t.origin, t.radius));
        let first = it.next()?;
        Some(it.fold(first, |a, b| a.union(&b)))
    }
}

crate::math::simd::kernel!(
    /// [`twister_block`] on a chunk, compiled for the CPU.
    TwisterChunk<'a> { f: &'a Twister, points: &'a mut [DVec3] } => {
        const N: usize = crate::math::sincos::BLOCK;
        let m = f.twists.len();
        let (mut raw, mut mixed) = (vec![[0.0; N]; m], vec![[0.0; N]; if f.mix.is_some() { m } else { 0 }]);
        for block in points.chunks_mut(N) {
            twister_block::<N>(f, block, &mut raw, &mut mixed);
        }
    }
);

/// Eq. 12 on a block of at most `N` points: each twist's weights (the cos²
/// fields' cosines a block at a time, mixed by the constraint matrix where
/// there is one), then each screw's sines and cosines a block at a time, then
/// the sum of the screws' displacements. Each point gets the same arithmetic
/// whatever `N`, so `apply` (`N` = 1) and the chunk kernel agree bit for bit.
/// `raw` holds a row per twist, `mixed` one per twist where there is a
/// constraint matrix.
#[inline(always)]
fn twister_block<const N: usize>(f: &Twister, block: &mut [DVec3], raw: &mut [[f64; N]], mixed: &mut [[f64; N]]) {
    let n = block.len().min(N);
    let (mut x, mut s, mut c) = ([0.0; N], [0.0; N], [0.0; N]);
    for (t, w) in f.twists.iter().zip(raw.iter_mut()) {
        for (xk, p) in x.iter_mut().zip(block.iter()) {
            *xk = t.reach(*p);
        }
        let angles: [f64; N] = std::array::from_fn(|k| std::f64::consts::FRAC_PI_2 * x[k]);
        sin_cos_block(&angles[..n], &mut s[..n], &mut c[..n]);
        for ((wk, &xk), &ck) in w.iter_mut().zip(&x).zip(&c) {
            *wk = if xk.abs() >= 1.0 { 0.0 } else { ck * ck };
        }
    }
    let weights: &[[f64; N]] = match &f.mix {
        None => raw,
        Some(a) => {
            for (row, m) in a.iter().zip(mixed.iter_mut()) {
                for (k, mk) in m.iter_mut().enumerate().take(n) {
                    *mk = row.iter().zip(raw.iter()).fold(0.0, |w, (aij, rj)| w + aij * rj[k]);
                }
            }
            mixed
        }
    };
    // The screws on the block's coordinates in lanes (x, y, z apart): the
    // fraction w of the screw takes p to a + R(wα)(p − a) + w·slide·d (a pure
    // translation when α = 0), the same operations for every `N`.
    let mut p = [[0.0; N]; 3];
    for (k, b) in block.iter().enumerate() {
        (p[0][k], p[1][k], p[2][k]) = (b.x, b.y, b.z);
    }
    let mut q = p;
    for (t, w) in f.twists.iter().zip(weights.iter()) {
        let angles: [f64; N] = std::array::from_fn(|k| w[k] * t.alpha);
        sin_cos_block(&angles[..n], &mut s[..n], &mut c[..n]);
        let (d, a, slide) = (t.axis, t.point, t.translation);
        for k in 0..N {
            let (wk, px, py, pz) = (w[k], p[0][k], p[1][k], p[2][k]);
            let image = if t.alpha == 0.0 {
                [px + wk * slide.x, py + wk * slide.y, pz + wk * slide.z]
            } else {
                let r = from_sin_cos(d, s[k], c[k]) * DVec3::new(px - a.x, py - a.y, pz - a.z);
                [(a.x + r.x) + wk * slide.x, (a.y + r.y) + wk * slide.y, (a.z + r.z) + wk * slide.z]
            };
            // Where w = 0 the point is left as it is (a gathered form was slower: most points
            // of a twist's ball move).
            let moves = wk != 0.0;
            for axis in 0..3 {
                let shifted = q[axis][k] + (image[axis] - p[axis][k]);
                q[axis][k] = if moves { shifted } else { q[axis][k] };
            }
        }
    }
    for (k, b) in block.iter_mut().enumerate() {
        *b = DVec3::new(q[0][k], q[1][k], q[2][k]);
    }
}

/// One twist of `kind = "twister"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TwistSpecOfTwister {
    /// The frame's origin o: the centre of the ball of influence.
    pub origin: [f64; 3],
    /// Radius r of the ball of influence (eq. 12).
    pub radius: f64,
    /// Where o goes (default: o).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_origin: Option<[f64; 3]>,
    /// The frame's [u, v] (orthonormal; w = u × v). Default `[[1, 0, 0], [0, 1, 0]]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<[[f64; 3]; 2]>,
    /// The target frame's [u′, v′]; or give `rotation_axis` and `rotation_deg` instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_frame: Option<[[f64; 3]; 2]>,
    /// Axis of the rotation that takes the frame to the target frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_axis: Option<[f64; 3]>,
    /// Angle of that rotation in degrees (default 0).
    #[serde(default)]
    pub rotation_deg: f64,
}

/// Parameters of `kind = "twister"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TwisterSpec {
    /// The twists; their weighted displacements add.
    pub twists: Vec<TwistSpecOfTwister>,
    /// Mix the weights so that every origin reaches its target exactly (the
    /// two-point constraint; default false).
    #[serde(default)]
    pub constrained: bool,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

fn twister_twist(t: &TwistSpecOfTwister) -> Result<WeightedTwist, ParamError> {
    let o = finite3("origin", t.origin)?;
    let o2 = match t.target_origin {
        Some(v) => finite3("target_origin", v)?,
        None => o,
    };
    let vec2 = |field: &str, f: [[f64; 3]; 2]| -> Result<[DVec3; 2], ParamError> {
        Ok([finite3(&format!("{field}[0]"), f[0])?, finite3(&format!("{field}[1]"), f[1])?])
    };
    let from = match t.frame {
        Some(f) => vec2("frame", f)?,
        None => [DVec3::X, DVec3::Y],
    };
    let to = match (t.target_frame, t.rotation_axis) {
        (Some(_), Some(_)) => {
            return Err(ParamError::invalid("target_frame", "give either target_frame or rotation_axis, not both"))
        }
        (Some(f), None) => vec2("target_frame", f)?,
        (None, Some(axis)) => {
            let r = crate::math::rotation::about_axis(
                direction("rotation_axis", axis)?,
                finite("rotation_deg", t.rotation_deg)?.to_radians(),
            );
            [r * from[0], r * from[1]]
        }
        (None, None) => from,
    };
    let from_field = if t.frame.is_some() { "frame" } else { "origin" };
    WeightedTwist::from_frames(o, from, o2, to, t.radius).map_err(|e| match e.field() {
        "from" => ParamError::invalid(from_field, "u and v must be unit vectors, perpendicular to each other"),
        "to" => ParamError::invalid("target_frame", "u and v must be unit vectors, perpendicular to each other"),
        _ => e,
    })
}

impl KindSpec for TwisterSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        if self.twists.is_empty() {
            return Err(ParamError::invalid("twists", "give at least one twist"));
        }
        let twists = self
            .twists
            .iter()
            .enumerate()
            .map(|(i, t)| twister_twist(t).map_err(|e| e.at(&format!("twists[{i}]"))))
            .collect::<Result<Vec<_>, _>>()?;
        let f = if self.constrained { Twister::constrained(twists)? } else { Twister::new(twists) };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h = Vec::new();
        for (i, t) in self.twists.iter().enumerate() {
            let o = DVec3::from_array(t.origin);
            let o2 = DVec3::from_array(t.target_origin.unwrap_or(t.origin));
            h.push(Handle::new(
                Role::Anchor,
                Shape::Ball { center: o, radius: t.radius },
                format!("twists[{i}].radius"),
            ));
            h.push(Handle::new(Role::Anchor, Shape::Arrow { from: o, to: o2 }, format!("twists[{i}].target_origin")));
        }
        placed_handles(Axis::Z, self.placement.as_ref(), h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    fn frame(a: f64, b: f64) -> [DVec3; 2] {
        let q = DQuat::from_euler(glam::EulerRot::ZYX, a, b, 0.3 * a);
        [q * DVec3::X, q * DVec3::Y]
    }

    proptest! {
        #[test]
        fn maps_frame_to_frame_at_the_centre(a in -3.0f64..3.0, b in -1.5f64..1.5,
                                              ox in -1.0f64..1.0, oy in -1.0f64..1.0,
                                              x in -1.5f64..1.5, y in -1.5f64..1.5, z in -1.5f64..1.5) {
            let o = DVec3::new(0.1, 0.2, 0.3);
            let o2 = DVec3::new(ox, oy, 0.5);
            let [u, v] = frame(0.0, 0.0);
            let [u2, v2] = frame(a, b);
            let tw = WeightedTwist::from_frames(o, [u, v], o2, [u2, v2], 1.2).unwrap();
            let f = Twister::new(vec![tw]);
            prop_assert!((f.apply(o) - o2).length() < 1e-9);
            let j = f.jacobian(o);
            prop_assert!((j * u - u2).length() < 1e-9 && (j * v - v2).length() < 1e-9);
            let p = DVec3::new(x, y, z);
            check_jacobian(&f, p, 1e-5).map_err(TestCaseError::fail)?;
            check_identity_outside(&f, p).map_err(TestCaseError::fail)?;
            check_normal(&f, p, DVec3::new(0.3, 0.3, 0.9), 1e-3).map_err(TestCaseError::fail)?;
        }
    }

    #[test]
    fn eq_11_axis_formula_agrees_with_the_quaternion() {
        let [u, v] = frame(0.0, 0.0);
        let [u2, v2] = frame(1.1, 0.4);
        let (w, w2) = (u.cross(v), u2.cross(v2));
        let g = (u2 - u).cross(v2 - v) + (v2 - v).cross(w2 - w) + (w2 - w).cross(u2 - u);
        let d = g.normalize();
        let tw = WeightedTwist::from_frames(DVec3::ZERO, [u, v], DVec3::X, [u2, v2], 1.0).unwrap();
        assert!((tw.axis() - d).length() < 1e-9, "{:?} vs {d:?}", tw.axis());
        let alpha = 2.0 * ((u2 - u).length() / (2.0 * d.cross(u).length())).asin();
        assert!((tw.angle() - alpha).abs() < 1e-9);
    }

    /// Two twists whose balls overlap: o = 0 to (0, 0.3, 0) and (0.6, 0, 0) to
    /// (0.9, −0.2, 0.1), the second of radius `radius_b`.
    fn two_twists(radius_b: f64) -> (WeightedTwist, WeightedTwist) {
        let [u, v] = frame(0.0, 0.0);
        let a =
            WeightedTwist::from_frames(DVec3::ZERO, [u, v], DVec3::new(0.0, 0.3, 0.0), frame(0.5, 0.0), 1.0).unwrap();
        let b = WeightedTwist::from_frames(
            DVec3::new(0.6, 0.0, 0.0),
            [u, v],
            DVec3::new(0.9, -0.2, 0.1),
            frame(-0.4, 0.2),
            radius_b,
        )
        .unwrap();
        (a, b)
    }

    #[test]
    fn two_point_constraint_is_exact_even_with_overlapping_balls() {
        let (a, b) = two_twists(1.0);
        let loose = Twister::new(vec![a, b]);
        assert!((loose.apply(DVec3::ZERO) - DVec3::new(0.0, 0.3, 0.0)).length() > 1e-3);
        let tight = Twister::constrained(vec![a, b]).unwrap();
        assert!((tight.apply(DVec3::ZERO) - DVec3::new(0.0, 0.3, 0.0)).length() < 1e-12);
        assert!((tight.apply(DVec3::new(0.6, 0.0, 0.0)) - DVec3::new(0.9, -0.2, 0.1)).length() < 1e-12);
        check_jacobian(&tight, DVec3::new(0.3, 0.2, -0.1), 1e-5).unwrap();
        assert!(Twister::constrained(vec![a, a]).is_err());
    }

    #[test]
    fn invalid_frames_are_errors() {
        let [u, v] = frame(0.0, 0.0);
        assert!(WeightedTwist::from_frames(DVec3::ZERO, [u, u], DVec3::X, [u, v], 1.0).is_err());
        assert!(WeightedTwist::from_frames(DVec3::ZERO, [u, v], DVec3::X, [u, v], 0.0).is_err());
        assert!(WeightedTwist::from_frames(DVec3::NAN, [u, v], DVec3::X, [u, v], 1.0).is_err());
    }

    /// The constraint holds for twists of unequal radii, whose matrix t_j(o_k) is not symmetric.
    #[test]
    fn constrained_centres_reach_their_targets_with_unequal_radii() {
        let a = WeightedTwist::from_frames(
            DVec3::ZERO,
            [DVec3::X, DVec3::Y],
            DVec3::new(0.0, 0.3, 0.0),
            [DVec3::X, DVec3::Y],
            1.0,
        )
        .unwrap();
        let b = WeightedTwist::from_frames(
            DVec3::new(0.5, 0.0, 0.0),
            [DVec3::X, DVec3::Y],
            DVec3::new(0.9, 0.0, 0.0),
            [DVec3::X, DVec3::Y],
            0.9,
        )
        .unwrap();
        let f = Twister::constrained(vec![a, b]).unwrap();
        assert!((f.apply(DVec3::ZERO) - DVec3::new(0.0, 0.3, 0.0)).length() < 1e-12);
        assert!((f.apply(DVec3::new(0.5, 0.0, 0.0)) - DVec3::new(0.9, 0.0, 0.0)).length() < 1e-12);
    }

    /// The block kernel gives the bits of one point at a time, loose and
    /// constrained, with a pure slide among the twists, and the same bits on
    /// every SIMD path.
    #[test]
    fn the_block_kernel_gives_the_bits_of_apply() {
        let [u, v] = frame(0.0, 0.0);
        let (a, b) = two_twists(0.8);
        let slide =
            WeightedTwist::from_frames(DVec3::new(-0.5, 0.2, 0.0), [u, v], DVec3::new(-0.3, 0.2, 0.0), [u, v], 0.7)
                .unwrap();
        let mut points = cloud(4099, DVec3::ZERO, 1.5);
        points.extend([DVec3::ZERO, DVec3::new(0.6, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0)]);
        let twisters = [
            Twister::new(vec![a]),
            Twister::new(vec![a, b, slide]),
            Twister::constrained(vec![a, b]).unwrap(),
            // More loose twists than a constrained twister may mix.
            Twister::new(vec![b; MAX_TWISTS + 6]),
        ];
        for f in &twisters {
            crate::math::simd::check_chunk_is_apply(f, &points);
        }
    }
}
