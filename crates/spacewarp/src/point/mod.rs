//! Point/parameter controls (survey §2.1): deformations whose handles are a few
//! parameters, often without a visual handle.

pub mod bend;
pub mod deflector;
pub(crate) mod fast;
pub mod inflate;
pub mod mold;
pub mod pinch;
pub mod shear;
pub mod spec;
pub mod taper;
pub mod twist;
pub mod twister;
