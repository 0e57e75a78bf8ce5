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
