//! Recipe kinds of the point and parameter controls (survey §2.1): their
//! parameters as written in recipes, their conversion into the techniques of
//! this folder, and their handles.

use crate::error::{direction, finite, finite3, interval};
use crate::handle::{samples, Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::profile::Shape as ProfileShape;
use crate::math::real::{cos, sin};
use crate::placement::{placed, placed_handles, Axis, PlacementParams};
use crate::point::deflector::{
    discontinuous::DiscontinuousDeflector, rotate::RotateDeflector, scale::ScaleDeflector,
    translate::TranslateDeflector,
};
use crate::point::inflate::{Inflate, Tool};
use crate::point::twister::{Twister, WeightedTwist as TwisterTwist};
use crate::point::{bend::Bend, mold::Mold, pinch::Pinch, shear::Shear, taper::Taper, twist::Twist};
use crate::{Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which direction of a ray deflector to apply.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DeflectorMap {
    /// What the artist sees: the inverse of the survey's equation.
    #[default]
    Shape,
    /// The survey's equation as printed: the map applied to rays.
    Ray,
}

fn default_range() -> [f64; 2] {
    [0.0, 1.0]
}

/// Parameters of `kind = "twist"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TwistSpec {
    /// The axis of the twist (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1] along the axis: θ grows from 0 at z0 to `angle_deg` at z1, constant outside (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// θ(z1) − θ(z0) in degrees.
    pub angle_deg: f64,
    /// "linear" (default) or "smooth" (C¹ smoothstep) growth of θ.
    #[serde(default)]
    pub profile: ProfileShape,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "taper"` and `kind = "pinch"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaperSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1] along the axis (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// [r0, r1]: the scale below z0 and above z1, monotonic between (≥ 0, unitless).
    pub scale: [f64; 2],
    /// "linear" (default) or "smooth".
    #[serde(default)]
    pub profile: ProfileShape,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "bend"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BendSpec {
    /// The axis (default "z"); the bend turns it towards the first transverse axis.
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1]: the bent part; identity before z0, rigid beyond z1 (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// Total bend angle in degrees; the radius is ρ = (z1 − z0)/θ.
    pub angle_deg: f64,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "mold"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MoldSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// Number of lobes k ≥ 1 of the shape function.
    pub lobes: u32,
    /// Amplitude a, with |a| < 1 (unitless).
    pub amplitude: f64,
    /// Phase φ0 of the first lobe, in degrees (default 0).
    #[serde(default)]
    pub phase_deg: f64,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "shear"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShearSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1] along the axis (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// The translation of the first transverse axis above z1 (length).
    pub offset: f64,
    /// "linear" (default) or "smooth".
    #[serde(default)]
    pub profile: ProfileShape,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "inflate"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InflateSpec {
    /// The centre c of the tool (a point of the canonical frame).
    pub center: [f64; 3],
    /// The tool: `{ shape = "sphere", radius }`, `{ shape = "ellipsoid", radii }`,
    /// `{ shape = "box", half_extents }` or `{ shape = "superellipsoid", radii, exponents }`.
    pub tool: Tool,
    /// Apply eq. 5 (the inverse, deflating) instead of eq. 4 (default false).
    #[serde(default)]
    pub inverse: bool,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "translate_deflector"` and `kind = "discontinuous_deflector"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TranslateDeflectorSpec {
    /// Centre c of the ball.
    pub center: [f64; 3],
    /// Radius r of the ball (> 0).
    pub radius: f64,
    /// The translation t of eq. 7, |t| ≤ 3√3 r/8.
    pub translation: [f64; 3],
    /// "shape" (default: what the artist sees) or "ray" (the equation as printed).
    #[serde(default)]
    pub map: DeflectorMap,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// Parameters of `kind = "rotate_deflector"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RotateDeflectorSpec {
    /// Centre c of the ball.
    pub center: [f64; 3],
    /// Radius r of the ball (> 0).
    pub radius: f64,
    /// The rotation axis n through c (non-zero).
    #[serde(default = "default_z")]
    pub axis: [f64; 3],
    /// The rotation of the centre, θ, in degrees (any value).
    pub angle_deg: f64,
    /// "shape" (default) or "ray".
    #[serde(default)]
    pub map: DeflectorMap,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

fn default_z() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// Parameters of `kind = "scale_deflector"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScaleDeflectorSpec {
    /// Centre c of the ball.
    pub center: [f64; 3],
    /// Radius r of the ball (> 0).
    pub radius: f64,
    /// The factor s of eq. 9, −27/16 < s ≤ 1; s > 0 magnifies the middle by up to 1/(1 − s).
    pub scale: f64,
    /// "shape" (default) or "ray".
    #[serde(default)]
    pub map: DeflectorMap,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

/// One twist of `kind = "twister"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TwistSpecOfTwister {
    /// The frame's origin o: the centre of the ball of influence.
    pub origin: [f64; 3],
    /// Radius r of the ball of influence (eq. 12).
    pub radius: f64,
    /// Where o goes (default: o).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_origin: Option<[f64; 3]>,
    /// The frame's [u, v] (orthonormal; w = u × v). Default `[[1, 0, 0], [0, 1, 0]]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<[[f64; 3]; 2]>,
    /// The target frame's [u′, v′]; or give `rotation_axis` and `rotation_deg` instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_frame: Option<[[f64; 3]; 2]>,
    /// Axis of the rotation that takes the frame to the target frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_axis: Option<[f64; 3]>,
    /// Angle of that rotation in degrees (default 0).
    #[serde(default)]
    pub rotation_deg: f64,
}

/// Parameters of `kind = "twister"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TwisterSpec {
    /// The twists; their weighted displacements add.
    pub twists: Vec<TwistSpecOfTwister>,
    /// Mix the weights so that every origin reaches its target exactly (the
    /// two-point constraint; default false).
    #[serde(default)]
    pub constrained: bool,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

fn twister_twist(t: &TwistSpecOfTwister) -> Result<TwisterTwist, ParamError> {
    let o = finite3("origin", t.origin)?;
    let o2 = match t.target_origin {
        Some(v) => finite3("target_origin", v)?,
        None => o,
    };
    let vec2 = |field: &str, f: [[f64; 3]; 2]| -> Result<[DVec3; 2], ParamError> {
        Ok([finite3(&format!("{field}[0]"), f[0])?, finite3(&format!("{field}[1]"), f[1])?])
    };
    let from = match t.frame {
        Some(f) => vec2("frame", f)?,
        None => [DVec3::X, DVec3::Y],
    };
    let to = match (t.target_frame, t.rotation_axis) {
        (Some(_), Some(_)) => {
            return Err(ParamError::invalid("target_frame", "give either target_frame or rotation_axis, not both"))
        }
        (Some(f), None) => vec2("target_frame", f)?,
        (None, Some(axis)) => {
            let r = crate::math::rotation::about_axis(
                direction("rotation_axis", axis)?,
                finite("rotation_deg", t.rotation_deg)?.to_radians(),
            );
            [r * from[0], r * from[1]]
        }
        (None, None) => from,
    };
    let from_field = if t.frame.is_some() { "frame" } else { "origin" };
    TwisterTwist::from_frames(o, from, o2, to, t.radius).map_err(|e| match e.field() {
        "from" => ParamError::invalid(from_field, "u and v must be unit vectors, perpendicular to each other"),
        "to" => ParamError::invalid("target_frame", "u and v must be unit vectors, perpendicular to each other"),
        _ => e,
    })
}

/// Parameters of `kind = "pinch"`: those of a taper, applied to the first transverse axis only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(transparent)]
pub struct PinchSpec(pub TaperSpec);

/// Parameters of `kind = "discontinuous_deflector"`: those of the translate deflector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(transparent)]
pub struct DiscontinuousDeflectorSpec(pub TranslateDeflectorSpec);

/// The deformation's axis over `range`, carried by the deformation, placed.
fn axis_handles(axis: Axis, placement: Option<&PlacementParams>, range: [f64; 2]) -> Vec<Handle> {
    let pts = samples(64, |t| DVec3::new(0.0, 0.0, range[0] + (range[1] - range[0]) * t));
    placed_handles(axis, placement, vec![Handle::new(Role::Tool, Shape::Polyline(pts), "range")])
}

/// A ball of influence at `center` (the `center` and `radius` fields).
fn ball(center: [f64; 3], radius: f64) -> Handle {
    Handle::new(Role::Anchor, Shape::Ball { center: DVec3::from_array(center), radius }, "radius")
}

impl KindSpec for TwistSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let angle = finite("angle_deg", self.angle_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Twist::new(z0, z1, angle, self.profile)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), self.range)
    }
}

impl KindSpec for TaperSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let t = Taper::new(z0, z1, self.scale[0], self.scale[1], self.profile)?;
        placed(self.axis, self.placement.as_ref(), Box::new(t))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), self.range)
    }
}

impl KindSpec for PinchSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let s = &self.0;
        let (z0, z1) = interval("range", s.range)?;
        let t = Pinch::new(z0, z1, s.scale[0], s.scale[1], s.profile)?;
        placed(s.axis, s.placement.as_ref(), Box::new(t))
    }
    fn handles(&self) -> Vec<Handle> {
        self.0.handles()
    }
}

impl KindSpec for BendSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let angle = finite("angle_deg", self.angle_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Bend::new(z0, z1, angle)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), self.range)
    }
}

impl KindSpec for MoldSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let phase = finite("phase_deg", self.phase_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Mold::new(self.lobes, self.amplitude, phase)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), [-1.2, 1.2])
    }
}

impl KindSpec for ShearSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        placed(self.axis, self.placement.as_ref(), Box::new(Shear::new(z0, z1, self.offset, self.profile)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), self.range)
    }
}

impl KindSpec for InflateSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = Inflate::new(finite3("center", self.center)?, self.tool)?;
        let f: Box<dyn Deformation> = if self.inverse {
            f.inverse().ok_or_else(|| ParamError::invalid("inverse", "no inverse"))?
        } else {
            Box::new(f)
        };
        placed(Axis::Z, self.placement.as_ref(), f)
    }
    fn handles(&self) -> Vec<Handle> {
        // The tool's surface, by its gauge along three great circles, and its centre.
        let c = DVec3::from_array(self.center);
        let loops = [(DVec3::X, DVec3::Y), (DVec3::Y, DVec3::Z), (DVec3::Z, DVec3::X)].map(|(a, b)| {
            let pts = samples(96, |t| {
                let t = std::f64::consts::TAU * t;
                let dir = cos(t) * a + sin(t) * b;
                let (g, _) = self.tool.gauge(dir);
                c + dir / g.max(1e-12)
            });
            Handle::new(Role::Anchor, Shape::Polyline(pts), "tool")
        });
        let mut h = loops.to_vec();
        h.push(Handle::new(Role::Anchor, Shape::Point(c), "center"));
        placed_handles(Axis::Z, self.placement.as_ref(), h)
    }
}

/// The ball and the arrow of a translating deflector.
fn translate_handles(s: &TranslateDeflectorSpec) -> Vec<Handle> {
    let c = DVec3::from_array(s.center);
    let arrow = Shape::Arrow { from: c, to: c + DVec3::from_array(s.translation) };
    let h = vec![ball(s.center, s.radius), Handle::new(Role::Anchor, arrow, "translation")];
    placed_handles(Axis::Z, s.placement.as_ref(), h)
}

impl KindSpec for TranslateDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = match self.map {
            DeflectorMap::Shape => TranslateDeflector::new(self.center, self.radius, self.translation)?,
            DeflectorMap::Ray => TranslateDeflector::ray_map(self.center, self.radius, self.translation)?,
        };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        translate_handles(self)
    }
}

impl KindSpec for DiscontinuousDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let s = &self.0;
        let f = match s.map {
            DeflectorMap::Shape => DiscontinuousDeflector::new(s.center, s.radius, s.translation)?,
            DeflectorMap::Ray => DiscontinuousDeflector::ray_map(s.center, s.radius, s.translation)?,
        };
        placed(Axis::Z, s.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        translate_handles(&self.0)
    }
}

impl KindSpec for RotateDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let theta = finite("angle_deg", self.angle_deg)?.to_radians();
        let f = match self.map {
            DeflectorMap::Shape => RotateDeflector::new(self.center, self.radius, self.axis, theta)?,
            DeflectorMap::Ray => RotateDeflector::ray_map(self.center, self.radius, self.axis, theta)?,
        };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        let c = DVec3::from_array(self.center);
        let n = DVec3::from_array(self.axis).normalize_or_zero() * self.radius;
        let axis = Handle::new(Role::Anchor, Shape::Polyline(vec![c - n, c + n]), "axis");
        placed_handles(Axis::Z, self.placement.as_ref(), vec![ball(self.center, self.radius), axis])
    }
}

impl KindSpec for ScaleDeflectorSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = match self.map {
            DeflectorMap::Shape => ScaleDeflector::new(self.center, self.radius, self.scale)?,
            DeflectorMap::Ray => ScaleDeflector::ray_map(self.center, self.radius, self.scale)?,
        };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        placed_handles(Axis::Z, self.placement.as_ref(), vec![ball(self.center, self.radius)])
    }
}

impl KindSpec for TwisterSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        if self.twists.is_empty() {
            return Err(ParamError::invalid("twists", "give at least one twist"));
        }
        let twists = self
            .twists
            .iter()
            .enumerate()
            .map(|(i, t)| twister_twist(t).map_err(|e| e.at(&format!("twists[{i}]"))))
            .collect::<Result<Vec<_>, _>>()?;
        let f = if self.constrained { Twister::constrained(twists)? } else { Twister::new(twists) };
        placed(Axis::Z, self.placement.as_ref(), Box::new(f))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h = Vec::new();
        for (i, t) in self.twists.iter().enumerate() {
            let o = DVec3::from_array(t.origin);
            let o2 = DVec3::from_array(t.target_origin.unwrap_or(t.origin));
            h.push(Handle::new(
                Role::Anchor,
                Shape::Ball { center: o, radius: t.radius },
                format!("twists[{i}].radius"),
            ));
            h.push(Handle::new(Role::Anchor, Shape::Arrow { from: o, to: o2 }, format!("twists[{i}].target_origin")));
        }
        placed_handles(Axis::Z, self.placement.as_ref(), h)
    }
}
