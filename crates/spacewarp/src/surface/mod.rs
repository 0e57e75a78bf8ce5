//! Surface controls (survey §2.3): deformations driven by a coarse surface.

pub mod axial_surface;
pub mod soffd;
pub mod spec;
