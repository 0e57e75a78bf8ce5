//! Point/parameter controls (survey §2.1): deformations whose handles are a few
//! parameters, often without a visual handle.

pub(crate) mod bend;
pub(crate) mod deflector;
pub(crate) mod inflate;
pub(crate) mod mold;
pub(crate) mod pinch;
pub(crate) mod shear;
pub(crate) mod taper;
pub(crate) mod twist;
pub(crate) mod twister;

pub use bend::Bend;
pub use deflector::{
    max_translation, Ball, DiscontinuousDeflector, RotateDeflector, ScaleDeflector, TranslateDeflector, MIN_SCALE,
};
pub use inflate::{Inflate, Tool};
pub use mold::Mold;
pub use pinch::Pinch;
pub use shear::Shear;
pub use taper::Taper;
pub use twist::Twist;
pub use twister::{Twister, WeightedTwist, MAX_TWISTS};
