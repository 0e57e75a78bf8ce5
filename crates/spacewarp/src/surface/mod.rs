//! Surface controls (survey §2.3): deformations driven by a coarse surface.

pub(crate) mod axial_surface;
pub(crate) mod soffd;
pub(crate) mod spec;

pub use axial_surface::SurfaceAxial;
pub use soffd::{ControlSurface, Registered, Soffd, MAX_PATCHES};
