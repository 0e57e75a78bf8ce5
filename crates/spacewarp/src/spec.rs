//! What several kinds' recipe parameters share, below the families: default
//! values, the handles of an axis, a ball, a tool and its motion, a mesh; the
//! names of curve kinds and curve sampling; a sweeper's field of influence.
//! Each kind's own parameters (`XSpec` and its [`KindSpec`](crate::kind::KindSpec))
//! sit beside its technique, in the technique's file.

use crate::error::positive;
use crate::handle::{samples, Handle, Role, Shape};
use crate::math::curve::{Curve, CurveKind};
use crate::motion::MotionSpec;
use crate::placement::{placed_handles, Axis, PlacementParams};
use crate::tool::{Field, Profile, Tool as SweepTool, ToolSpec};
use crate::ParamError;
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// [0, 1]: the default range along an axis.
pub(crate) fn default_range() -> [f64; 2] {
    [0.0, 1.0]
}

/// The deformation's axis over `range`, carried by the deformation, placed.
pub(crate) fn axis_handles(axis: Axis, placement: Option<&PlacementParams>, range: [f64; 2]) -> Vec<Handle> {
    let pts = samples(64, |t| DVec3::new(0.0, 0.0, range[0] + (range[1] - range[0]) * t));
    placed_handles(axis, placement, vec![Handle::new(Role::Tool, Shape::Polyline(pts), "range")])
}

/// A ball of influence at `center` (the `center` and `radius` fields).
pub(crate) fn ball(center: [f64; 3], radius: f64) -> Handle {
    Handle::new(Role::Anchor, Shape::Ball { center: DVec3::from_array(center), radius }, "radius")
}

/// How a control curve passes through its points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CurveName {
    /// A uniform Catmull–Rom spline (default, C¹).
    #[default]
    CatmullRom,
    /// Straight segments.
    Polyline,
    /// A uniform cubic B-spline (C², through the end points only).
    Bspline,
    /// A Bézier curve with the points as control polygon.
    Bezier,
}

impl CurveName {
    /// The curve kind.
    #[must_use]
    pub fn kind(self) -> CurveKind {
        match self {
            Self::CatmullRom => CurveKind::CatmullRom,
            Self::Polyline => CurveKind::Polyline,
            Self::Bspline => CurveKind::BSpline,
            Self::Bezier => CurveKind::Bezier,
        }
    }
}

/// `n + 1` samples of the curve of `kind` through `points`, if it is a valid curve.
#[must_use]
pub(crate) fn sampled(points: &[[f64; 3]], kind: CurveKind, n: u32) -> Option<Vec<DVec3>> {
    let c = Curve::new(points.iter().map(|p| DVec3::from_array(*p)).collect(), kind).ok()?;
    Some(samples(n, |t| c.eval(c.end() * t).0))
}

/// A surface given by recipe rows, as a handle's mesh.
pub(crate) fn mesh(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Shape {
    Shape::Mesh { vertices: vertices.iter().map(|v| DVec3::from_array(*v)).collect(), faces: faces.to_vec() }
}

/// 1: the default of a unit weight, scale or exponent.
pub(crate) fn default_one() -> f64 {
    1.0
}

/// 0.5: the default thickness λ of a tool's influence (eq. 46).
pub(crate) fn default_lambda() -> f64 {
    0.5
}

/// Whether a field holds its default (to leave it out when written).
pub(crate) fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

/// The field of influence of a sweeper's tool (eq. 46), with its falloff.
pub(crate) fn field(tool: &ToolSpec, lambda: f64, falloff: Profile) -> Result<Field, ParamError> {
    Ok(Field::new(SweepTool::try_from(tool).map_err(|e| e.at("tool"))?, positive("lambda", lambda)?)?
        .with_profile(falloff))
}

/// The path of a point under a motion, sampled.
pub(crate) fn motion_path(center: DVec3, motion: &MotionSpec) -> Option<Vec<DVec3>> {
    let log = motion.log().ok()?;
    Some(samples(48, |t| (log * t).exp_apply(center)))
}

/// A tool and the path its centre takes; `at` is the field path of the tool.
pub(crate) fn tool_handles(tool: &ToolSpec, motion: &MotionSpec, at: &str) -> Vec<Handle> {
    let mut h = Vec::new();
    if let Some(path) = motion_path(tool.center(), motion) {
        h.push(Handle::new(Role::Anchor, Shape::Polyline(path), format!("{at}motion")));
    }
    h.push(Handle::new(Role::Tool, tool.shape(), format!("{at}tool")));
    h
}
