//! Shared mathematics: falloffs, profiles along an axis, rotations, closed-form
//! logs and exponentials of affine motions, scalar solvers.

pub(crate) mod curve;
pub(crate) mod delaunay;
pub(crate) mod explog;
pub mod falloff;
pub(crate) mod fem;
pub(crate) mod polytope;
pub mod profile;
pub mod real;
pub mod rotation;
pub mod screw;
pub mod simd;
pub(crate) mod sincos;
pub mod solve;
pub mod swirl;
pub(crate) mod triangles;

use glam::{DMat3, DVec3};

pub use triangles::{closest_on_triangle, Feature};

/// The matrix a bᵀ.
#[inline]
#[must_use]
pub fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}
