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

pub use bend::{Bend, BendSpec};
pub use deflector::{
    max_translation, Ball, DeflectorMap, DiscontinuousDeflector, DiscontinuousDeflectorSpec, RotateDeflector,
    RotateDeflectorSpec, ScaleDeflector, ScaleDeflectorSpec, TranslateDeflector, TranslateDeflectorSpec, MIN_SCALE,
};
pub use inflate::{Inflate, InflateSpec, InflateTool};
pub use mold::{Mold, MoldSpec};
pub use pinch::{Pinch, PinchSpec};
pub use shear::{Shear, ShearSpec};
pub use taper::{Taper, TaperSpec};
pub use twist::{Twist, TwistSpec};
pub use twister::{TwistSpecOfTwister, Twister, TwisterSpec, WeightedTwist, MAX_TWISTS};
