//! A painted mask m: R³ → [0, 1], and deformations masked by it:
//! p + (1 − m(p))(f(p) − p).
//!
//! Beyond the survey, as every sculpting tool has it: the modeler's mask brush
//! paints where later gestures may not go. The masked map is generic blending
//! (eq. 3) with one child and the weight 1 − m, so it is a space deformation
//! like any other and applies to every shape; a masked stepped deformation
//! (a gesture's frames, a sweeper's steps, eq. 48) is masked step by step,
//! each step f_k taken to p + (1 − m(p))(f_k(p) − p), so the adaptive surface
//! still refines between the steps (§3.2). Where m = 1 a step returns p itself
//! (a masked vertex stays where it is, bit for bit); where m = 0 it returns
//! f_k(p) itself (the unmasked part moves as if there were no mask). A
//! masked step [`Deformation::keeps`] the points where m = 1, so the adaptive
//! surface keeps its vertices there too (no collapse moves them).
//!
//! The mask is made by an ordered list of operations, each folded into the
//! value so far, as a brush paints:
//!
//! | operation | m after | ∇m after |
//! |---|---|---|
//! | paint (strength s, dab φ) | 1 − (1 − m)(1 − sφ) | (1 − sφ)∇m + (1 − m)s∇φ |
//! | erase (strength s, dab φ) | m(1 − sφ) | (1 − sφ)∇m − m s∇φ |
//! | invert | 1 − m | −∇m |
//!
//! starting from m = 0. A dab is φ(x) = 1 for x ≤ h (its hardness), then
//! μ((x − h)/(1 − h)) of eq. 46 down to 0 at x = 1, x = ‖p − c‖/r: C² and
//! compactly supported, so where a dab of strength 1 has φ = 1 the products
//! above are exactly 1 or 0 and the mask is exactly 1 or 0 there.
//!
//! The Jacobian of a masked step is analytic:
//! I + (1 − m)(J_k − I) − (f_k(p) − p)∇mᵀ. A steep mask edge (a small radius
//! or a hard dab) over a large step can fold space where the unmasked step
//! did not; the modeler's steps are small (a frame), and its dabs soft.

use crate::combine::Steps;
use crate::error::{finite3, positive};
use crate::math::falloff::{mu, mu_derivative};
use crate::math::outer;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One operation of a mask, in the order it was painted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MaskOp {
    /// Raises the mask towards 1 inside the dab.
    Paint(Dab),
    /// Lowers the mask towards 0 inside the dab.
    Erase(Dab),
    /// Takes m to 1 − m everywhere.
    Invert,
}

/// A ball of the mask brush: φ(‖p − center‖ / radius), scaled by `strength`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dab {
    center: DVec3,
    radius: f64,
    strength: f64,
    hardness: f64,
}

impl Dab {
    /// A dab of `radius` (> 0) about `center`, of `strength` in [0, 1] and
    /// `hardness` in [0, 1): the part of the radius where φ = 1.
    ///
    /// # Errors
    /// A centre that is not finite, or a value out of its range.
    pub fn new(center: DVec3, radius: f64, strength: f64, hardness: f64) -> Result<Self, ParamError> {
        finite3("center", center.to_array())?;
        positive("radius", radius)?;
        if !(0.0..=1.0).contains(&strength) {
            return Err(ParamError::out_of_range("strength", strength, "a number in [0, 1]"));
        }
        if !(0.0..1.0).contains(&hardness) {
            return Err(ParamError::out_of_range("hardness", hardness, "a number in [0, 1)"));
        }
        Ok(Self { center, radius, strength, hardness })
    }

    /// The centre.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        self.center
    }

    /// The radius.
    #[must_use]
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The strength.
    #[must_use]
    pub fn strength(&self) -> f64 {
        self.strength
    }

    /// The hardness.
    #[must_use]
    pub fn hardness(&self) -> f64 {
        self.hardness
    }

    /// sφ(p) and s∇φ(p); `None` outside the ball, where both vanish.
    #[inline]
    pub(crate) fn weight(&self, p: DVec3) -> Option<(f64, DVec3)> {
        let u = p - self.center;
        let d2 = u.length_squared();
        if d2 >= self.radius * self.radius {
            return None;
        }
        let d = d2.sqrt();
        let x = d / self.radius;
        if x <= self.hardness {
            return Some((self.strength, DVec3::ZERO));
        }
        let w = 1.0 - self.hardness;
        let t = (x - self.hardness) / w;
        let slope = self.strength * mu_derivative(t) / (w * self.radius * d);
        Some((self.strength * mu(t), u * slope))
    }
}

/// A mask: its operations, folded in order (see the module doc).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mask {
    ops: Vec<MaskOp>,
}

impl Mask {
    /// The mask its operations paint (each [`Dab`] already validated).
    #[must_use]
    pub fn new(ops: Vec<MaskOp>) -> Self {
        Self { ops }
    }

    /// The operations, in order.
    #[must_use]
    pub fn ops(&self) -> &[MaskOp] {
        &self.ops
    }

    /// Whether the mask is 0 everywhere because nothing was painted.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// m(p).
    #[must_use]
    pub fn value(&self, p: DVec3) -> f64 {
        let mut m = 0.0;
        for op in &self.ops {
            match op {
                MaskOp::Paint(dab) => {
                    if let Some((w, _)) = dab.weight(p) {
                        m = 1.0 - (1.0 - m) * (1.0 - w);
                    }
                }
                MaskOp::Erase(dab) => {
                    if let Some((w, _)) = dab.weight(p) {
                        m *= 1.0 - w;
                    }
                }
                MaskOp::Invert => m = 1.0 - m,
            }
        }
        m
    }

    /// m(p) and ∇m(p), folded as the module doc's table says.
    #[must_use]
    pub fn value_gradient(&self, p: DVec3) -> (f64, DVec3) {
        let (mut m, mut g) = (0.0, DVec3::ZERO);
        for op in &self.ops {
            match op {
                MaskOp::Paint(dab) => {
                    if let Some((w, dw)) = dab.weight(p) {
                        g = (1.0 - w) * g + (1.0 - m) * dw;
                        m = 1.0 - (1.0 - m) * (1.0 - w);
                    }
                }
                MaskOp::Erase(dab) => {
                    if let Some((w, dw)) = dab.weight(p) {
                        g = (1.0 - w) * g - m * dw;
                        m *= 1.0 - w;
                    }
                }
                MaskOp::Invert => {
                    m = 1.0 - m;
                    g = -g;
                }
            }
        }
        (m, g)
    }

    /// The mask with its edge moved by `by` (a length; negative shrinks):
    /// every dab that adds to the final mask grows by `by`, every dab that
    /// takes from it shrinks by `by` (a paint before an odd number of inverts
    /// takes from it), and a dab left with no radius is dropped. For dabs
    /// without erases or inverts this is the dilation of their union by `by`.
    ///
    /// # Errors
    /// A `by` that is not finite.
    pub fn grown(&self, by: f64) -> Result<Self, ParamError> {
        crate::error::finite("by", by)?;
        let mut flips = self.ops.iter().filter(|op| matches!(op, MaskOp::Invert)).count();
        let mut ops = Vec::with_capacity(self.ops.len());
        for op in &self.ops {
            let adds = flips % 2 == 0;
            let moved = |dab: &Dab, sign: f64| {
                let radius = dab.radius + sign * by;
                (radius > 0.0 && radius.is_finite()).then_some(Dab { radius, ..*dab })
            };
            match op {
                MaskOp::Invert => {
                    flips -= 1;
                    ops.push(MaskOp::Invert);
                }
                MaskOp::Paint(dab) => {
                    ops.extend(moved(dab, if adds { 1.0 } else { -1.0 }).map(MaskOp::Paint));
                }
                MaskOp::Erase(dab) => {
                    ops.extend(moved(dab, if adds { -1.0 } else { 1.0 }).map(MaskOp::Erase));
                }
            }
        }
        Ok(Self { ops })
    }

    /// The mask with an invert at the end: 1 − m.
    #[must_use]
    pub fn inverted(&self) -> Self {
        let mut ops = self.ops.clone();
        // Two inverts in a row cancel: keep the list short.
        if ops.last() == Some(&MaskOp::Invert) {
            ops.pop();
        } else {
            ops.push(MaskOp::Invert);
        }
        Self { ops }
    }
}

/// A deformation masked step by step: p + (1 − m(p))(f_k(p) − p) for each of
/// its steps f_k (see the module doc).
pub type Masked = Steps<MaskedStep>;

/// `f` masked by `mask`: each of its steps (the leaves of its stepped
/// structure, in the order the adaptive surface takes them) masked.
#[must_use]
pub fn masked(f: Box<dyn Deformation>, mask: Mask) -> Masked {
    let root: Arc<dyn Deformation> = Arc::from(f);
    let mask = Arc::new(mask);
    let mut paths = Vec::new();
    leaves(&*root, &mut Vec::new(), &mut paths);
    let steps = paths.into_iter().map(|path| MaskedStep { root: Arc::clone(&root), path, mask: Arc::clone(&mask) });
    Steps::from_parts(steps.collect(), ())
}

/// The paths to the leaf steps of `d`, depth first.
fn leaves(d: &dyn Deformation, path: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    match d.as_stepped() {
        Some(s) => {
            for k in 0..s.step_count() {
                if let Some(step) = s.step(k) {
                    path.push(k);
                    leaves(step, path, out);
                    path.pop();
                }
            }
        }
        None => out.push(path.clone()),
    }
}

/// One step of a [`Masked`] deformation: a leaf step of the masked
/// deformation, found by its path, and the mask.
#[derive(Clone, Debug)]
pub struct MaskedStep {
    root: Arc<dyn Deformation>,
    path: Vec<usize>,
    mask: Arc<Mask>,
}

impl MaskedStep {
    /// The unmasked step. Its path was read off the same deformation, whose
    /// steps do not change, so every index exists.
    fn leaf(&self) -> &dyn Deformation {
        let mut d: &dyn Deformation = &*self.root;
        for &k in &self.path {
            match d.as_stepped().and_then(|s| s.step(k)) {
                Some(step) => d = step,
                None => break,
            }
        }
        d
    }

    /// The mask.
    #[must_use]
    pub fn mask(&self) -> &Mask {
        &self.mask
    }
}

impl Deformation for MaskedStep {
    fn apply(&self, p: DVec3) -> DVec3 {
        let m = self.mask.value(p);
        if m >= 1.0 {
            return p;
        }
        let q = self.leaf().apply(p);
        if m <= 0.0 {
            return q;
        }
        p + (1.0 - m) * (q - p)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let (m, g) = self.mask.value_gradient(p);
        let leaf = self.leaf();
        if g == DVec3::ZERO {
            if m >= 1.0 {
                return DMat3::IDENTITY;
            }
            if m <= 0.0 {
                return leaf.jacobian(p);
            }
        }
        let d = leaf.apply(p) - p;
        DMat3::IDENTITY + (leaf.jacobian(p) - DMat3::IDENTITY) * (1.0 - m) - outer(d, g)
    }

    fn support(&self) -> Option<Aabb> {
        self.leaf().support()
    }

    fn keeps(&self, p: DVec3) -> bool {
        self.mask.value(p) >= 1.0
    }

    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        let (m, g) = self.mask.value_gradient(p);
        let leaf = self.leaf();
        if g == DVec3::ZERO {
            if m >= 1.0 {
                return (p, n);
            }
            if m <= 0.0 {
                return leaf.apply_with_normal(p, n);
            }
        }
        // The mask and the step once each: the point as `apply` gives it,
        // the normal by the Jacobian of `jacobian`.
        let q = leaf.apply(p);
        let point = if m >= 1.0 {
            p
        } else if m <= 0.0 {
            q
        } else {
            p + (1.0 - m) * (q - p)
        };
        let j = DMat3::IDENTITY + (leaf.jacobian(p) - DMat3::IDENTITY) * (1.0 - m) - outer(q - p, g);
        (point, crate::deform_normal(j, n))
    }
}

/// One operation of a mask as a recipe writes it (`op = "paint"`, `"erase"`
/// or `"invert"`), in the order it was painted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum MaskOpSpec {
    /// Raises the mask towards 1 inside a ball.
    Paint(DabSpec),
    /// Lowers the mask towards 0 inside a ball.
    Erase(DabSpec),
    /// Takes m to 1 − m everywhere.
    Invert,
}

/// A dab of the mask brush.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DabSpec {
    /// Centre of the ball.
    pub center: [f64; 3],
    /// Radius of the ball (> 0).
    pub radius: f64,
    /// How far the dab takes the mask, in [0, 1] (default 1).
    #[serde(default = "one")]
    pub strength: f64,
    /// The part of the radius where the dab is at full strength, in [0, 1)
    /// (default 0.5); beyond it the dab falls smoothly (eq. 46) to 0.
    #[serde(default = "half")]
    pub hardness: f64,
}

fn one() -> f64 {
    1.0
}

fn half() -> f64 {
    0.5
}

impl MaskOpSpec {
    /// The spec of `op`.
    #[must_use]
    pub fn of(op: &MaskOp) -> Self {
        let spec = |d: &Dab| DabSpec {
            center: d.center.to_array(),
            radius: d.radius,
            strength: d.strength,
            hardness: d.hardness,
        };
        match op {
            MaskOp::Paint(d) => Self::Paint(spec(d)),
            MaskOp::Erase(d) => Self::Erase(spec(d)),
            MaskOp::Invert => Self::Invert,
        }
    }
}

/// The dab a recipe writes.
///
/// # Errors
/// A field out of range, named.
pub fn dab_of(d: &DabSpec) -> Result<Dab, ParamError> {
    Dab::new(finite3("center", d.center)?, d.radius, d.strength, d.hardness)
}

/// The balls of a mask's dabs, as reference handles (`mask[i]`).
#[must_use]
pub fn handles(specs: &[MaskOpSpec]) -> Vec<crate::handle::Handle> {
    use crate::handle::{Handle, Role, Shape};
    let ball = |i: usize, d: &DabSpec| {
        Handle::new(
            Role::Reference,
            Shape::Ball { center: DVec3::from_array(d.center), radius: d.radius },
            format!("mask[{i}]"),
        )
    };
    specs
        .iter()
        .enumerate()
        .filter_map(|(i, s)| match s {
            MaskOpSpec::Paint(d) | MaskOpSpec::Erase(d) => Some(ball(i, d)),
            MaskOpSpec::Invert => None,
        })
        .collect()
}

/// The mask a recipe's list of operations paints; errors name `mask[i]`.
///
/// # Errors
/// The first operation with a field out of range.
pub fn mask_of(specs: &[MaskOpSpec]) -> Result<Mask, ParamError> {
    let dab = dab_of;
    let ops = specs.iter().enumerate().map(|(i, s)| {
        match s {
            MaskOpSpec::Paint(d) => dab(d).map(MaskOp::Paint),
            MaskOpSpec::Erase(d) => dab(d).map(MaskOp::Erase),
            MaskOpSpec::Invert => Ok(MaskOp::Invert),
        }
        .map_err(|e| e.at(&format!("mask[{i}]")))
    });
    Ok(Mask::new(ops.collect::<Result<_, _>>()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::combine::Compose;
    use crate::math::profile::ProfileShape;
    use crate::point::twist::Twist;
    use crate::testing::check_jacobian;

    fn dab(c: [f64; 3], r: f64, s: f64) -> Dab {
        Dab::new(DVec3::from_array(c), r, s, 0.3).unwrap()
    }

    fn mask() -> Mask {
        Mask::new(vec![
            MaskOp::Paint(dab([0.0, 0.0, 0.6], 0.5, 1.0)),
            MaskOp::Paint(dab([0.3, 0.1, 0.2], 0.4, 0.7)),
            MaskOp::Erase(dab([0.1, 0.0, 0.5], 0.2, 0.8)),
        ])
    }

    fn twist() -> Box<dyn Deformation> {
        Box::new(Twist::new(0.0, 1.0, 2.0, ProfileShape::Smooth).unwrap())
    }

    /// The fold stays in [0, 1], its gradient is the derivative of its value,
    /// and it is exactly 1 in a full dab's core and 0 outside every dab.
    #[test]
    fn the_mask_is_a_weight_in_0_1_with_its_gradient() {
        let m = mask();
        for (i, p) in crate::testing::cloud(400, DVec3::new(0.2, 0.1, 0.4), 0.6).into_iter().enumerate() {
            let (v, g) = m.value_gradient(p);
            assert_eq!(v, m.value(p), "point {i}");
            assert!((0.0..=1.0).contains(&v), "{v} at {p}");
            let h = 1e-6;
            let fd = DVec3::new(
                m.value(p + DVec3::X * h) - m.value(p - DVec3::X * h),
                m.value(p + DVec3::Y * h) - m.value(p - DVec3::Y * h),
                m.value(p + DVec3::Z * h) - m.value(p - DVec3::Z * h),
            ) / (2.0 * h);
            assert!((fd - g).length() < 1e-6 * (1.0 + g.length()), "gradient {g} against {fd} at {p}");
        }
        assert_eq!(m.value(DVec3::new(0.0, 0.0, 0.72)), 1.0);
        assert_eq!(m.value(DVec3::new(2.0, 0.0, 0.0)), 0.0);
        let inv = m.inverted();
        for p in [DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.0, 0.0, 0.72), DVec3::new(0.4, 0.1, 0.3)] {
            assert_eq!(inv.value(p), 1.0 - m.value(p));
        }
        assert_eq!(inv.inverted(), m);
        assert!(Dab::new(DVec3::ZERO, 0.0, 1.0, 0.0).is_err());
        assert!(Dab::new(DVec3::ZERO, 1.0, 1.5, 0.0).unwrap_err().to_string().contains("strength"));
        assert!(Dab::new(DVec3::ZERO, 1.0, 1.0, 1.0).unwrap_err().to_string().contains("hardness"));
        assert!(Dab::new(DVec3::new(f64::NAN, 0.0, 0.0), 1.0, 1.0, 0.0).is_err());
    }

    /// A masked step leaves m = 1 where it is and takes m = 0 where the step
    /// does, bit for bit; in between it takes the share 1 − m of the move,
    /// and its Jacobian agrees with finite differences.
    #[test]
    fn masked_points_stay_and_unmasked_ones_move_as_before() {
        let m = mask();
        let parts: Vec<Box<dyn Deformation>> = vec![twist(), twist()];
        let f = masked(Box::new(Compose::new(parts)), m.clone());
        assert_eq!(crate::Stepped::step_count(&f), 2);
        let plain = Compose::new(vec![twist(), twist()]);
        let held = DVec3::new(0.01, -0.02, 0.7);
        assert_eq!(m.value(held), 1.0);
        assert_eq!(f.apply(held).to_array(), held.to_array());
        let n = DVec3::new(0.3, 0.4, 0.5);
        assert_eq!(f.apply_with_normal(held, n), (held, n));
        assert!(f.keeps(held) && !f.keeps(DVec3::new(0.3, 0.3, 0.3)));
        let free = DVec3::new(-0.9, 0.8, 0.5);
        assert_eq!(m.value(free), 0.0);
        assert_eq!(f.apply(free).to_array(), plain.apply(free).to_array());
        let step = &f.steps()[0];
        let part = DVec3::new(0.3, 0.3, 0.3);
        let w = m.value(part);
        assert!(w > 0.0 && w < 1.0, "{w}");
        let expect = part + (1.0 - w) * (twist().apply(part) - part);
        assert!((step.apply(part) - expect).length() < 1e-15);
        for p in [part, DVec3::new(0.2, -0.1, 0.4), DVec3::new(0.45, 0.2, 0.1), held, free] {
            check_jacobian(step, p, 1e-6).unwrap();
            check_jacobian(&f, p, 1e-6).unwrap();
            // With a normal: the point `apply` gives, the normal of eq. 2.
            let (q, m) = step.apply_with_normal(p, n.normalize());
            assert!((q - step.apply(p)).length() < 1e-14);
            assert!((m - crate::deform_normal(step.jacobian(p), n.normalize())).length() < 1e-12);
        }
        // An unstepped child is one masked step.
        assert_eq!(crate::Stepped::step_count(&masked(twist(), m)), 1);
    }

    /// Growing moves the mask's edge: a grown single dab is the dab of the
    /// larger radius; growing an inverted mask shrinks what it inverts.
    #[test]
    fn growing_moves_the_edge_outwards() {
        let one = Mask::new(vec![MaskOp::Paint(dab([0.0, 0.0, 0.0], 0.5, 1.0))]);
        let grown = one.grown(0.1).unwrap();
        assert_eq!(grown, Mask::new(vec![MaskOp::Paint(dab([0.0, 0.0, 0.0], 0.6, 1.0))]));
        let p = DVec3::new(0.55, 0.0, 0.0);
        assert_eq!(one.value(p), 0.0);
        assert!(grown.value(p) > 0.0);
        let inv = one.inverted();
        let inv_grown = inv.grown(0.1).unwrap();
        assert!(inv_grown.value(DVec3::new(0.45, 0.0, 0.0)) > inv.value(DVec3::new(0.45, 0.0, 0.0)));
        // Shrunk past its radius, the dab goes.
        assert!(one.grown(-0.6).unwrap().is_empty());
        assert!(one.grown(f64::NAN).is_err());
    }
}
