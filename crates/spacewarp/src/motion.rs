//! Motions as recipes write them: a translation, a rotation about an axis or a
//! scaling about a centre, and their logs (survey §2.5.6, eq. 47: a tool's
//! motion is applied in steps exp(log M / s)). Shared by the sweepers, SFD's
//! moving fields and IFFD.

use crate::error::{direction, finite, finite3, positive};
use crate::math::screw::AffineLog;
use crate::ParamError;
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A motion of a sweeper's tool: `{ translate = [x, y, z] }`,
/// `{ rotate = { center, axis, angle_deg } }` or `{ scale = { center, factor } }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionSpec {
    /// A translation by the vector.
    Translate([f64; 3]),
    /// A rotation about an axis.
    Rotate(RotateMotion),
    /// A scaling about a centre.
    Scale(ScaleMotion),
}

/// A rotation of a sweeper's tool.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RotateMotion {
    /// A point of the axis.
    pub center: [f64; 3],
    /// The axis direction (non-zero).
    pub axis: [f64; 3],
    /// The angle in degrees (right-handed about `axis`).
    pub angle_deg: f64,
}

/// A scaling of a sweeper's tool.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScaleMotion {
    /// The fixed point.
    pub center: [f64; 3],
    /// The factor (> 0): a number, or [x, y, z] along the world axes.
    pub factor: Factor,
}

/// A scale factor: uniform or per axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum Factor {
    /// The same factor along every axis.
    Uniform(f64),
    /// One factor per world axis.
    PerAxis([f64; 3]),
}

impl MotionSpec {
    /// log M.
    ///
    /// # Errors
    /// Values that are not finite, a zero axis, or a factor that is not positive.
    pub fn log(&self) -> Result<AffineLog, ParamError> {
        Ok(match self {
            Self::Translate(d) => AffineLog::translation(finite3("translate", *d)?),
            Self::Rotate(r) => AffineLog::rotation(
                finite3("rotate.center", r.center)?,
                direction("rotate.axis", r.axis)?,
                finite("rotate.angle_deg", r.angle_deg)?.to_radians(),
            ),
            Self::Scale(s) => {
                let f = match s.factor {
                    Factor::Uniform(f) => [f; 3],
                    Factor::PerAxis(f) => f,
                };
                for (i, x) in f.iter().enumerate() {
                    positive(&format!("scale.factor[{i}]"), *x)?;
                }
                AffineLog::scaling(finite3("scale.center", s.center)?, DVec3::from_array(f))
            }
        })
    }
}
