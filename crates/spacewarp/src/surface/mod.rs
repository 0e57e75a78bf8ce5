//! Surface controls (survey §2.3): deformations driven by a coarse surface;
//! and the smoothing of a surface within dabs (beyond the survey).

pub(crate) mod axial_surface;
pub(crate) mod smooth;
pub(crate) mod soffd;

pub use axial_surface::{SurfaceAxial, SurfaceAxialSpec};
pub use smooth::{Smooth, SmoothSpec, TAUBIN_LAMBDA, TAUBIN_MU};
pub use soffd::{ControlSurface, Registered, Soffd, SoffdSpec, MAX_PATCHES};
