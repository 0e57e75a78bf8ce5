//! Shared mathematics: curves, falloffs, profiles along an axis, rotations,
//! closed-form logs and exponentials of affine motions, scalar solvers, the
//! swirl, triangle queries.
//!
//! Public, because users need them: [`real`] (the functions that give the same
//! bits on every target, for code that must agree with the library's),
//! [`simd`] (which SIMD path runs, and the streaming copy benchmarks compare
//! with), [`screw`] (the affine logs motions and sweepers are written in),
//! [`profile`] and [`falloff`] (the growth and falloff shapes the techniques'
//! constructors take), [`rotation`] (frames for placements and tools), and
//! [`closest_on_triangle`] with [`outer`]. The rest is the techniques' own
//! machinery and private.

pub(crate) mod curve;
pub(crate) mod delaunay;
pub(crate) mod explog;
pub mod falloff;
pub(crate) mod fem;
pub(crate) mod lu;
pub(crate) mod natural;
pub(crate) mod polytope;
pub mod profile;
pub mod real;
pub mod rotation;
pub mod screw;
pub mod simd;
pub(crate) mod sincos;
pub(crate) mod solve;
pub(crate) mod swirl;
pub(crate) mod triangles;
pub(crate) mod wide;

use glam::{DMat3, DVec3};

pub use triangles::{closest_on_triangle, Feature};

/// The matrix a bᵀ.
#[inline]
#[must_use]
pub fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}
