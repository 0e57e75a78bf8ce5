//! The algebra of deformations: composition (eq. 1) and generic blending (eq. 3).

use crate::math::falloff::Falloff;
use crate::math::outer;
use crate::{Aabb, Deformation, Stepped};
use glam::{DMat3, DVec3};

/// f_{n−1} ∘ … ∘ f_0: the parts applied in order (eq. 1).
///
/// Its Jacobian is the chain product J_{n−1}(p_{n−1}) ⋯ J_0(p_0), its support the
/// union of the parts' supports, its inverse the reversed composition of the
/// inverses, and its steps are the parts.
#[derive(Debug, Default)]
pub struct Compose {
    parts: Vec<Box<dyn Deformation>>,
}

impl Compose {
    /// The composition of `parts`, first to last.
    #[must_use]
    pub fn new(parts: Vec<Box<dyn Deformation>>) -> Self {
        Self { parts }
    }

    /// The parts, in the order they are applied.
    #[must_use]
    pub fn parts(&self) -> &[Box<dyn Deformation>] {
        &self.parts
    }
}

impl Deformation for Compose {
    fn apply(&self, p: DVec3) -> DVec3 {
        self.parts.iter().fold(p, |q, f| f.apply(q))
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let mut q = p;
        let mut j = DMat3::IDENTITY;
        for f in &self.parts {
            j = f.jacobian(q) * j;
            q = f.apply(q);
        }
        j
    }

    fn support(&self) -> Option<Aabb> {
        let mut it = self.parts.iter().map(|f| f.support());
        let first = it.next()??;
        it.try_fold(first, |acc, s| s.map(|b| acc.union(&b)))
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        let parts = self.parts.iter().rev().map(|f| f.inverse()).collect::<Option<Vec<_>>>()?;
        Some(Box::new(Self { parts }))
    }

    fn as_stepped(&self) -> Option<&dyn Stepped> {
        Some(self)
    }

    /// A composition of one part is that part.
    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        match &self.parts[..] {
            [one] => one.as_linear(),
            _ => None,
        }
    }

    fn keeps(&self, p: DVec3) -> bool {
        !self.parts.is_empty() && self.parts.iter().all(|f| f.keeps(p))
    }

    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        self.parts.iter().fold((p, n), |(q, m), f| f.apply_with_normal(q, m))
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        for f in &self.parts {
            f.apply_chunk(points);
        }
    }

    fn apply_chunk_with_normals(&self, points: &mut [DVec3], normals: &mut [DVec3]) {
        for f in &self.parts {
            f.apply_chunk_with_normals(points, normals);
        }
    }
}

impl Stepped for Compose {
    fn step_count(&self) -> usize {
        self.parts.len()
    }
    fn step(&self, k: usize) -> Option<&dyn Deformation> {
        self.parts.get(k).map(|b| &**b as &dyn Deformation)
    }
}

/// A scalar field w: R³ → R, a weight of a blend.
pub trait WeightField: Send + Sync + std::fmt::Debug {
    /// w(p).
    fn value(&self, p: DVec3) -> f64;
    /// w at each point into `out` (as long as `points`): a block for the
    /// blend's chunk kernel, the same bits as [`WeightField::value`].
    fn values(&self, points: &[DVec3], out: &mut [f64]) {
        for (o, p) in out.iter_mut().zip(points) {
            *o = self.value(*p);
        }
    }
    /// ∇w(p); central differences by default.
    fn gradient(&self, p: DVec3) -> DVec3 {
        let h = 1e-6 * (1.0 + p.abs().max_element());
        let d = |e: DVec3| (self.value(p + h * e) - self.value(p - h * e)) / (2.0 * h);
        DVec3::new(d(DVec3::X), d(DVec3::Y), d(DVec3::Z))
    }
}

/// A constant weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstantWeight(pub f64);

impl WeightField for ConstantWeight {
    fn value(&self, _p: DVec3) -> f64 {
        self.0
    }
    fn gradient(&self, _p: DVec3) -> DVec3 {
        DVec3::ZERO
    }
}

/// A radial weight falloff(‖p − c‖ / r).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadialWeight {
    center: DVec3,
    radius: f64,
    falloff: Falloff,
}

impl RadialWeight {
    /// falloff(‖p − center‖ / radius).
    ///
    /// # Errors
    /// A centre that is not finite, a radius that is not positive, or an
    /// invalid falloff exponent.
    pub fn new(center: DVec3, radius: f64, falloff: Falloff) -> Result<Self, crate::ParamError> {
        crate::error::finite3("center", center.to_array())?;
        crate::error::positive("radius", radius)?;
        falloff.validate()?;
        Ok(Self { center, radius, falloff })
    }
}

impl WeightField for RadialWeight {
    fn value(&self, p: DVec3) -> f64 {
        self.falloff.value((p - self.center).length() / self.radius)
    }
    fn values(&self, points: &[DVec3], out: &mut [f64]) {
        crate::math::simd::dispatch(RadialValues { w: self, points, out });
    }
    fn gradient(&self, p: DVec3) -> DVec3 {
        let u = p - self.center;
        let d = u.length();
        if d == 0.0 {
            return DVec3::ZERO;
        }
        u * (self.falloff.derivative(d / self.radius) / (self.radius * d))
    }
}

crate::math::simd::kernel!(
    /// [`radial_values`], compiled for the CPU.
    RadialValues<'a> { w: &'a RadialWeight, points: &'a [DVec3], out: &'a mut [f64] } => radial_values(w, points, out)
);

/// A radial weight at each point, the falloff a block at a time
/// ([`Falloff::values`], whose loops vectorise): `value`'s bits.
#[inline(always)]
fn radial_values(w: &RadialWeight, points: &[DVec3], out: &mut [f64]) {
    for (o, p) in out.iter_mut().zip(points) {
        *o = (*p - w.center).length_squared().sqrt() / w.radius;
    }
    w.falloff.values(out);
}

/// A blend's children and weights.
type Children = [(Box<dyn Deformation>, Box<dyn WeightField>)];

crate::math::simd::kernel!(
    /// [`blend_chunk`], compiled for the CPU.
    BlendChunk<'a> { children: &'a Children, normalize: bool, points: &'a mut [DVec3] } => blend_chunk(children, normalize, points)
);

/// Eq. 3 on a chunk, a block at a time (see [`Blend::apply_chunk`]).
#[inline(always)]
fn blend_chunk(children: &Children, normalize: bool, points: &mut [DVec3]) {
    const BLOCK: usize = 256;
    let mut moved = [DVec3::ZERO; BLOCK];
    let mut sum = [DVec3::ZERO; BLOCK];
    let mut total = [0.0; BLOCK];
    let mut w = [0.0; BLOCK];
    for block in points.chunks_mut(BLOCK) {
        let n = block.len();
        sum[..n].fill(DVec3::ZERO);
        total[..n].fill(0.0);
        for (f, field) in children {
            field.values(block, &mut w[..n]);
            let mut any = false;
            for (ti, &wi) in total.iter_mut().zip(&w[..n]) {
                *ti += wi;
                any |= wi != 0.0;
            }
            if !any {
                continue;
            }
            moved[..n].copy_from_slice(block);
            f.apply_chunk(&mut moved[..n]);
            for (((s, &wi), q), p) in sum.iter_mut().zip(&w).zip(&moved[..n]).zip(block.iter()) {
                if wi != 0.0 {
                    *s += wi * (*q - *p);
                }
            }
        }
        for ((p, s), &t) in block.iter_mut().zip(&sum).zip(&total) {
            *p = if !normalize {
                *p + *s
            } else if t == 0.0 {
                *p
            } else {
                *p + *s / t
            };
        }
    }
}

/// p + Σ w_i(p)(f_i(p) − p): deformations applied simultaneously (eq. 3).
///
/// With `normalize`, the weights are divided by their sum at every point (the
/// identity where the sum vanishes), making them a partition of unity as eq. 3
/// asks; without, they are taken as given, which is how Twister adds the
/// weighted displacements of simultaneous twists (§2.1.5). The Jacobian is
/// analytic from the children's Jacobians and the weights' gradients:
/// I + Σ [w_i (J_i − I) + d_i ∇w_iᵀ] / W − (Σ w_i d_i) ∇Wᵀ / W², d_i = f_i(p) − p.
#[derive(Debug)]
pub struct Blend {
    children: Vec<(Box<dyn Deformation>, Box<dyn WeightField>)>,
    normalize: bool,
}

impl Blend {
    /// A blend of `children` with their weights.
    #[must_use]
    pub fn new(children: Vec<(Box<dyn Deformation>, Box<dyn WeightField>)>, normalize: bool) -> Self {
        Self { children, normalize }
    }
}

impl Deformation for Blend {
    fn apply(&self, p: DVec3) -> DVec3 {
        let mut sum = DVec3::ZERO;
        let mut total = 0.0;
        for (f, w) in &self.children {
            let wi = w.value(p);
            total += wi;
            if wi != 0.0 {
                sum += wi * (f.apply(p) - p);
            }
        }
        if self.normalize {
            if total == 0.0 {
                return p;
            }
            sum /= total;
        }
        p + sum
    }

    /// Eq. 3 a block of points at a time: each child's weights for the
    /// block first, then the child's own chunk kernel on the block (twist's
    /// and bend's vectorised sines, the FFD's batch), skipped where every
    /// weight is 0. Each point gets `apply`'s operations in its order, so the
    /// bits are `apply`'s (tested).
    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(BlendChunk { children: &self.children, normalize: self.normalize, points });
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let mut sum_d = DVec3::ZERO;
        let mut sum_j = DMat3::ZERO;
        let mut total = 0.0;
        let mut grad_total = DVec3::ZERO;
        for (f, w) in &self.children {
            let wi = w.value(p);
            let gi = w.gradient(p);
            let di = f.apply(p) - p;
            total += wi;
            grad_total += gi;
            sum_d += wi * di;
            sum_j += (f.jacobian(p) - DMat3::IDENTITY) * wi + outer(di, gi);
        }
        if !self.normalize {
            return DMat3::IDENTITY + sum_j;
        }
        if total == 0.0 {
            return DMat3::IDENTITY;
        }
        DMat3::IDENTITY + sum_j * (1.0 / total) - outer(sum_d, grad_total) * (1.0 / (total * total))
    }

    fn support(&self) -> Option<Aabb> {
        let mut it = self.children.iter().map(|(f, _)| f.support());
        let first = it.next()??;
        it.try_fold(first, |acc, s| s.map(|b| acc.union(&b)))
    }
}

/// Applies steps in order: shared by every stepped technique.
pub(crate) fn apply_steps<D: Deformation>(steps: &[D], p: DVec3) -> DVec3 {
    steps.iter().fold(p, |q, f| f.apply(q))
}

/// The chain rule over steps.
pub(crate) fn jacobian_steps<D: Deformation>(steps: &[D], p: DVec3) -> DMat3 {
    let mut q = p;
    let mut j = DMat3::IDENTITY;
    for f in steps {
        j = f.jacobian(q) * j;
        q = f.apply(q);
    }
    j
}

/// The union of the steps' supports.
pub(crate) fn support_steps<D: Deformation>(steps: &[D]) -> Option<Aabb> {
    let mut it = steps.iter().map(Deformation::support);
    let first = it.next()??;
    it.try_fold(first, |a, b| b.map(|b| a.union(&b)))
}

/// Small steps applied in order, as one deformation (eq. 1 with many small
/// f_k, eq. 48): the one home of every stepped technique. A sweeper, a
/// sweeper of several tools, a swirling-sweeper and a DMFFD repair are each a
/// `Steps` of their own step type ([`crate::blend::Sweeper`] is
/// `Steps<SweeperStep, f64>`), with `meta` what the technique keeps beside
/// its steps (a sweeper's bound of eq. 49).
///
/// A generic struct rather than a blanket impl over a "has steps" trait: that
/// impl would overlap `impl Deformation for Box<D>` (`Box` is
/// `#[fundamental]`, so another crate could give its boxes the trait).
#[derive(Clone, Debug, PartialEq)]
pub struct Steps<D, M = ()> {
    steps: Vec<D>,
    meta: M,
}

impl<D, M> Steps<D, M> {
    /// The steps, in order, and what the technique keeps beside them.
    pub(crate) fn from_parts(steps: Vec<D>, meta: M) -> Self {
        Self { steps, meta }
    }

    /// The steps, in order.
    #[must_use]
    pub fn steps(&self) -> &[D] {
        &self.steps
    }

    /// What the technique keeps beside its steps.
    pub(crate) fn meta(&self) -> &M {
        &self.meta
    }
}

impl<D: Deformation, M: Send + Sync + std::fmt::Debug> Deformation for Steps<D, M> {
    fn apply(&self, p: DVec3) -> DVec3 {
        apply_steps(&self.steps, p)
    }
    fn jacobian(&self, p: DVec3) -> DMat3 {
        jacobian_steps(&self.steps, p)
    }
    fn support(&self) -> Option<Aabb> {
        support_steps(&self.steps)
    }
    fn as_stepped(&self) -> Option<&dyn Stepped> {
        Some(self)
    }
    fn keeps(&self, p: DVec3) -> bool {
        !self.steps.is_empty() && self.steps.iter().all(|f| f.keeps(p))
    }
    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        self.steps.iter().fold((p, n), |(q, m), f| f.apply_with_normal(q, m))
    }
    fn apply_chunk(&self, points: &mut [DVec3]) {
        for f in &self.steps {
            f.apply_chunk(points);
        }
    }
    fn apply_chunk_with_normals(&self, points: &mut [DVec3], normals: &mut [DVec3]) {
        for f in &self.steps {
            f.apply_chunk_with_normals(points, normals);
        }
    }
}

impl<D: Deformation, M: Send + Sync> Stepped for Steps<D, M> {
    fn step_count(&self) -> usize {
        self.steps.len()
    }
    fn step(&self, k: usize) -> Option<&dyn Deformation> {
        self.steps.get(k).map(|s| s as &dyn Deformation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::profile::ProfileShape;
    use crate::point::{taper::Taper, twist::Twist};
    use crate::testing::{check_inverse, check_jacobian};

    fn parts() -> Vec<Box<dyn Deformation>> {
        vec![
            Box::new(Twist::new(0.0, 1.0, 1.2, ProfileShape::Linear).unwrap()),
            Box::new(Taper::new(-0.5, 1.5, 1.0, 0.5, ProfileShape::Smooth).unwrap()),
        ]
    }

    #[test]
    fn a_blend_of_chunks_gives_the_bits_of_one_point_at_a_time() {
        // The example (twist and bend under radial weights), normalised and
        // not, and with an FFD among the children: chunks of every size.
        let ffd = "{ kind = \"ffd\", origin = [-1.0, -1.0, -1.0], lengths = [2.0, 2.0, 2.0], control_points = [4, 4, 4], moved = [[1.0, 2.0, 1.0, -0.1, 0.5, -0.2]] }";
        for normalize in ["false", "true"] {
            let text = format!(
                "[[deform]]\nkind = \"blend\"\nnormalize = {normalize}\nchildren = [\n  {{ kind = \"twist\", range = [-1.0, 1.0], angle_deg = 240.0 }},\n  {{ kind = \"bend\", range = [-1.0, 1.0], angle_deg = 90.0 }},\n  {ffd},\n]\nweights = [\n  {{ center = [0.0, 0.0, 1.0], radius = 2.0, falloff = \"smooth\" }},\n  {{ center = [0.0, 0.0, -1.0], radius = 1.0, falloff = \"smooth\" }},\n  {{ center = [0.5, 0.0, 0.0], radius = 0.7 }},\n]\n"
            );
            let f = crate::recipe::Recipe::from_toml(&text).unwrap().build().unwrap();
            let points = crate::testing::cloud(1500, DVec3::ZERO, 3.0);
            let one: Vec<DVec3> = points.iter().map(|p| f.apply(*p)).collect();
            for size in [1, 7, 256, 600] {
                let mut chunked = points.clone();
                chunked.chunks_mut(size).for_each(|c| f.apply_chunk(c));
                let bits = |v: &[DVec3]| v.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(&chunked), bits(&one), "normalize = {normalize}, chunks of {size}");
            }
            assert!(one.iter().zip(&points).any(|(a, b)| a != b) && one.iter().zip(&points).any(|(a, b)| a == b));
        }
    }

    #[test]
    fn composition_chains_maps_jacobians_and_inverses() {
        let c = Compose::new(parts());
        let p = DVec3::new(0.3, -0.2, 0.7);
        let [a, b] = <[Box<dyn Deformation>; 2]>::try_from(parts()).unwrap();
        assert!((c.apply(p) - b.apply(a.apply(p))).length() < 1e-15);
        check_jacobian(&c, p, 1e-6).unwrap();
        check_inverse(&c, p, 1e-12).unwrap();
        assert_eq!(c.as_stepped().map(|s| s.step_count()), Some(2));
    }

    #[test]
    fn blend_with_one_weight_is_the_child_and_jacobian_is_right() {
        let one: Vec<(Box<dyn Deformation>, Box<dyn WeightField>)> =
            vec![(Box::new(Twist::new(0.0, 1.0, 1.2, ProfileShape::Linear).unwrap()), Box::new(ConstantWeight(1.0)))];
        let b = Blend::new(one, true);
        let t = Twist::new(0.0, 1.0, 1.2, ProfileShape::Linear).unwrap();
        let p = DVec3::new(0.3, -0.2, 0.7);
        assert!((b.apply(p) - t.apply(p)).length() < 1e-15);

        let [f, g] = <[Box<dyn Deformation>; 2]>::try_from(parts()).unwrap();
        let w = RadialWeight::new(DVec3::ZERO, 2.0, Falloff::Smooth).unwrap();
        for normalize in [false, true] {
            let b = Blend::new(
                vec![(f.inverse().unwrap(), Box::new(w)), (g.inverse().unwrap(), Box::new(ConstantWeight(0.4)))],
                normalize,
            );
            for q in [p, DVec3::new(-0.4, 0.5, 0.2), DVec3::new(0.1, 0.9, 1.3)] {
                check_jacobian(&b, q, 1e-6).unwrap();
            }
        }
    }

    #[test]
    fn normalized_blend_of_two_weights_is_the_weighted_mean() {
        let [f, g] = <[Box<dyn Deformation>; 2]>::try_from(parts()).unwrap();
        let p = DVec3::new(0.3, -0.2, 0.7);
        let expect = p + 0.25 * (f.apply(p) - p) + 0.75 * (g.apply(p) - p);
        let b = Blend::new(vec![(f, Box::new(ConstantWeight(1.0))), (g, Box::new(ConstantWeight(3.0)))], true);
        assert!((b.apply(p) - expect).length() < 1e-15);
    }
}
