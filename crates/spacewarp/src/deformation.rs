//! The [`Deformation`] trait: a map of space onto space (survey §1.1).
//!
//! A deformation is a function f: R³ → R³. Applied to a shape, it moves every
//! point p of the shape to f(p), and every normal n to the co-matrix of the
//! Jacobian times n, renormalised (eq. 2). Everything else in the crate is built
//! on the four methods of this trait:
//!
//! * [`Deformation::apply`], the map itself;
//! * [`Deformation::jacobian`], analytic where the technique allows, central
//!   differences by default;
//! * [`Deformation::support`], a box outside which f is the identity, so that a
//!   mesh touches only the vertices inside;
//! * [`Deformation::inverse`], where f⁻¹ exists in closed form or by a
//!   guaranteed iteration.
//!
//! Two more capabilities cover the rest of the survey without bending the trait:
//! [`Stepped`] exposes the small steps f_0 … f_{s−1} of a composition (eq. 1, 48,
//! 61, 67), so that an adaptive surface can refine between them (§3.2); and
//! [`SurfaceDeformation`] is the interface of techniques that need the surface
//! and not only space (SFD's vertex neighbourhoods, §2.4.5).

use crate::Aabb;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// Number of points a parallel task deforms at once.
pub const CHUNK: usize = 4096;

/// A map of space onto space.
///
/// Implementors provide [`apply`](Self::apply) and, where they can, the analytic
/// [`jacobian`](Self::jacobian), [`support`](Self::support) and
/// [`inverse`](Self::inverse). Batch evaluation over slices runs in parallel
/// (rayon) and allocates nothing per point; a technique with a faster kernel for
/// many points overrides [`apply_chunk`](Self::apply_chunk).
pub trait Deformation: Send + Sync + std::fmt::Debug {
    /// f(p): where the point p of space goes.
    fn apply(&self, p: DVec3) -> DVec3;

    /// J(f, p), whose columns are ∂f/∂x, ∂f/∂y, ∂f/∂z. The default is a central
    /// difference (relative error about 1e-10 on smooth maps).
    fn jacobian(&self, p: DVec3) -> DMat3 {
        central_difference(&|q| self.apply(q), p)
    }

    /// A box outside which f is the identity; `None` when f moves all of space.
    fn support(&self) -> Option<Aabb> {
        None
    }

    /// f⁻¹, where it exists in closed form or by a guaranteed iteration.
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        None
    }

    /// The steps of a stepped deformation (eq. 1), `None` for a single step.
    fn as_stepped(&self) -> Option<&dyn Stepped> {
        None
    }

    /// The deformation as linear in its parameters, for its exact design
    /// sensitivities ([`crate::sensitivity`]); `None` for kinds that are not.
    fn as_linear(&self) -> Option<&dyn Linear> {
        None
    }

    /// f split into s equal substeps g (gˢ = f in exact arithmetic), with s
    /// the fewest such that along one substep no point of `region` travels
    /// farther than `length`: (s, g). The survey's adaptive surface (§3.2)
    /// "requires the deformation to be capable of being split into substeps",
    /// and updates the mesh after each, so that no step greatly distorts the
    /// triangulation. `None` (the default) where f has no such split; then a
    /// surface takes f as one step. s saturates at `usize::MAX`.
    fn substeps(&self, _region: &Aabb, _length: f64) -> Option<(usize, Box<dyn Deformation>)> {
        None
    }

    /// Whether f holds p still on purpose (a mask painted over it,
    /// [`crate::mask`]): then f(p) = p, and a surface refined between the
    /// steps keeps a vertex at p where it is (the adaptive surface neither
    /// collapses it towards a neighbour nor relaxes it). False by default.
    fn keeps(&self, _p: DVec3) -> bool {
        false
    }

    /// f(p) and the deformed unit normal at p: normalize(J^C n), eq. 2.
    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        (self.apply(p), deform_normal(self.jacobian(p), n))
    }

    /// Deforms a chunk of points in place, on the calling thread.
    fn apply_chunk(&self, points: &mut [DVec3]) {
        for p in points {
            *p = self.apply(*p);
        }
    }

    /// Deforms a chunk of points and their unit normals in place, on the calling
    /// thread; the slices have the same length.
    fn apply_chunk_with_normals(&self, points: &mut [DVec3], normals: &mut [DVec3]) {
        for (p, n) in points.iter_mut().zip(normals.iter_mut()) {
            (*p, *n) = self.apply_with_normal(*p, *n);
        }
    }

    /// Deforms points in place, in parallel.
    fn apply_slice(&self, points: &mut [DVec3]) {
        points.par_chunks_mut(CHUNK).for_each(|c| self.apply_chunk(c));
    }

    /// Deforms points and their unit normals in place, in parallel (eq. 2).
    ///
    /// # Errors
    /// [`LengthMismatch`] when the slices differ in length; nothing is changed then.
    fn apply_slice_with_normals(&self, points: &mut [DVec3], normals: &mut [DVec3]) -> Result<(), LengthMismatch> {
        if points.len() != normals.len() {
            return Err(LengthMismatch { points: points.len(), normals: normals.len() });
        }
        points
            .par_chunks_mut(CHUNK)
            .zip(normals.par_chunks_mut(CHUNK))
            .for_each(|(ps, ns)| self.apply_chunk_with_normals(ps, ns));
        Ok(())
    }
}

/// A deformation linear in a vector of 3-vector parameters (see [`crate::sensitivity`]):
/// f(x) = f₀(x) + Σ_q w_q(x) θ_q, the same weight for each coordinate.
pub trait Linear: Deformation {
    /// The number of 3-vector parameters.
    fn parameter_count(&self) -> usize;

    /// Appends to `out` the non-zero weights w_q(x) of point `x`, as
    /// (q, w_q), each q once.
    fn weights(&self, x: DVec3, out: &mut Vec<(u32, f64)>);
}

/// Points and normals given to a batch call differ in number.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{points} points but {normals} normals: give one normal per point")]
pub struct LengthMismatch {
    /// Number of points.
    pub points: usize,
    /// Number of normals.
    pub normals: usize,
}

/// A point that a deformation sent to a position that is not finite.
///
/// This is the one policy of every front end for such a result (a map
/// undefined there, or a point sent beyond the range of `f64`): the command
/// line, Python, Blender and the modeler refuse it with this error, naming
/// the point by its index and its coordinates as given, and write nothing.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("the deformation sent point {index} (counted from 0), at {input}, to {output}, which is not finite")]
pub struct NonFinite {
    /// The point's index among those given.
    pub index: usize,
    /// Its coordinates as given.
    pub input: DVec3,
    /// Where the deformation sent it.
    pub output: DVec3,
}

/// The index of the first point that is not finite (in parallel).
#[must_use]
pub fn first_non_finite(points: &[DVec3]) -> Option<usize> {
    let bad = points.par_chunks(CHUNK).position_first(|c| c.iter().any(|p| !p.is_finite()))?;
    let start = bad * CHUNK;
    points[start..].iter().position(|p| !p.is_finite()).map(|k| start + k)
}

/// f(points), in parallel, every result checked: the error names the first
/// point sent to a non-finite position ([`NonFinite`]).
///
/// # Errors
/// [`NonFinite`], for the first such point.
pub fn apply_checked(f: &(impl Deformation + ?Sized), points: &[DVec3]) -> Result<Vec<DVec3>, NonFinite> {
    let mut out = points.to_vec();
    f.apply_slice(&mut out);
    match first_non_finite(&out) {
        Some(index) => Err(NonFinite { index, input: points[index], output: out[index] }),
        None => Ok(out),
    }
}

/// A deformation made of small steps f_0 … f_{s−1}, applied in order (eq. 1).
///
/// Sweepers (eq. 48), simultaneous sweepers (eq. 61), swirling-sweepers
/// (eq. 67), Gain–Dodgson repair and SFD are all of this form: exposing the
/// steps lets an adaptive surface split and collapse edges between them (§3.2),
/// and a viewer animate them.
pub trait Stepped: Send + Sync {
    /// Number of steps s.
    fn step_count(&self) -> usize;
    /// Step k, for k < s.
    fn step(&self, k: usize) -> Option<&dyn Deformation>;
}

/// A read-only view of a surface: what surface-aware techniques need.
pub trait SurfaceView {
    /// Number of vertices.
    fn vertex_count(&self) -> usize;
    /// Position of vertex `i`.
    fn position(&self, i: usize) -> DVec3;
    /// Calls `f` with every vertex that shares an edge with vertex `i`.
    fn for_each_neighbour(&self, i: usize, f: &mut dyn FnMut(usize));
}

/// A deformation that needs the surface, not only space (SFD, §2.4.5).
pub trait SurfaceDeformation: Send + Sync + std::fmt::Debug {
    /// Writes the deformed position of every vertex of `surface` into `out`.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `out` does not have one slot per vertex.
    fn deform_vertices(&self, surface: &dyn SurfaceView, out: &mut [DVec3]) -> Result<(), LengthMismatch>;
}

/// The co-matrix of J, eq. 2: columns (j_y × j_z, j_z × j_x, j_x × j_y).
///
/// It equals det(J)·J⁻ᵀ where J is invertible, and stays defined where not.
#[inline]
#[must_use]
pub fn comatrix(j: DMat3) -> DMat3 {
    DMat3::from_cols(j.y_axis.cross(j.z_axis), j.z_axis.cross(j.x_axis), j.x_axis.cross(j.y_axis))
}

/// The deformed unit normal normalize(J^C n) of eq. 2; `n` itself where J^C n
/// vanishes (a singular Jacobian whose kernel is the normal's plane).
#[inline]
#[must_use]
pub fn deform_normal(j: DMat3, n: DVec3) -> DVec3 {
    (comatrix(j) * n).try_normalize().unwrap_or(n)
}

/// The Jacobian of `f` at `p` by central differences, with a step relative to |p|.
#[must_use]
pub fn central_difference(f: &dyn Fn(DVec3) -> DVec3, p: DVec3) -> DMat3 {
    let h = 1e-6 * (1.0 + p.abs().max_element());
    let col = |e: DVec3| (f(p + h * e) - f(p - h * e)) / (2.0 * h);
    DMat3::from_cols(col(DVec3::X), col(DVec3::Y), col(DVec3::Z))
}

/// The identity map.
#[derive(Clone, Copy, Debug, Default)]
pub struct Identity;

impl Deformation for Identity {
    fn apply(&self, p: DVec3) -> DVec3 {
        p
    }
    fn jacobian(&self, _p: DVec3) -> DMat3 {
        DMat3::IDENTITY
    }
    fn support(&self) -> Option<Aabb> {
        Some(Aabb::new(DVec3::ZERO, DVec3::ZERO))
    }
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Identity))
    }
    fn apply_chunk(&self, _points: &mut [DVec3]) {}
}

impl<D: Deformation + ?Sized> Deformation for Box<D> {
    fn apply(&self, p: DVec3) -> DVec3 {
        (**self).apply(p)
    }
    fn jacobian(&self, p: DVec3) -> DMat3 {
        (**self).jacobian(p)
    }
    fn support(&self) -> Option<Aabb> {
        (**self).support()
    }
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        (**self).inverse()
    }
    fn as_stepped(&self) -> Option<&dyn Stepped> {
        (**self).as_stepped()
    }
    fn as_linear(&self) -> Option<&dyn Linear> {
        (**self).as_linear()
    }
    fn substeps(&self, region: &Aabb, length: f64) -> Option<(usize, Box<dyn Deformation>)> {
        (**self).substeps(region, length)
    }
    fn keeps(&self, p: DVec3) -> bool {
        (**self).keeps(p)
    }
    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        (**self).apply_with_normal(p, n)
    }
    fn apply_chunk(&self, points: &mut [DVec3]) {
        (**self).apply_chunk(points);
    }
    fn apply_chunk_with_normals(&self, points: &mut [DVec3], normals: &mut [DVec3]) {
        (**self).apply_chunk_with_normals(points, normals);
    }
    fn apply_slice(&self, points: &mut [DVec3]) {
        (**self).apply_slice(points);
    }
}

/// Whether `p` lies in the support of `d` (always true without a support).
#[inline]
#[must_use]
pub fn in_support(support: Option<&Aabb>, p: DVec3) -> bool {
    support.is_none_or(|b| b.contains(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sends x > 1 to infinity.
    #[derive(Debug)]
    struct Overflow;
    impl Deformation for Overflow {
        fn apply(&self, p: DVec3) -> DVec3 {
            if p.x > 1.0 {
                p * f64::MAX * 2.0
            } else {
                p * 2.0
            }
        }
    }

    #[test]
    fn apply_checked_names_the_first_point_astray_across_chunks() {
        let mut points = vec![DVec3::new(0.5, 0.0, 0.0); 3 * CHUNK + 7];
        for i in [2 * CHUNK + 5, CHUNK + 3, 3 * CHUNK + 6] {
            points[i] = DVec3::new(2.0, 1.0, 0.0);
        }
        let e = apply_checked(&Overflow, &points).unwrap_err();
        assert_eq!((e.index, e.input), (CHUNK + 3, DVec3::new(2.0, 1.0, 0.0)));
        assert!(e.output.x.is_infinite());
        assert_eq!(first_non_finite(&[DVec3::ZERO, DVec3::NAN]), Some(1));
        assert_eq!(first_non_finite(&[]), None);
        let fine = apply_checked(&Overflow, &points[..CHUNK]).unwrap();
        assert!(fine.iter().all(|p| *p == DVec3::new(1.0, 0.0, 0.0)));
        assert_eq!(
            e.to_string(),
            format!(
                "the deformation sent point {} (counted from 0), at [2, 1, 0], to [inf, inf, 0], which is not finite",
                CHUNK + 3
            )
        );
    }
}
