//! Gesture tools as recipe entries: each frame of a drag becomes one library
//! deformation, foldover-free by construction (survey §3.1).
//!
//! - *grab*: a sweeper translating its tool (§2.5.6, eq. 46–58);
//! - *rotate*: a sweeper rotating its tool about an axis through its centre;
//! - *scale*: a sweeper scaling its tool about its centre;
//! - *pull*: a swirling-sweeper, which preserves volume exactly (§2.5.7, eq. 65–71).
//!
//! Mirror planes X, Y and Z (through the origin) multiply the tool: the
//! images of the tool and of its motion move together as simultaneous
//! sweepers (eq. 59–62), so the surface stays symmetric.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use spacewarp::blend::Blending;
use spacewarp::recipe::{
    Factor, MotionSpec, RotateMotion, ScaleMotion, Spec, SweeperSpec, SweepersSpec, SwirlingSweeperSpec,
    ToolMotionSpec, ToolSpec,
};

/// Which tool a drag uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ToolKind {
    /// Sweeper translation along the drag (along the normal with Ctrl).
    #[default]
    Grab,
    /// Sweeper rotation about the view axis through the tool.
    Rotate,
    /// Sweeper scaling about the tool's centre (shrink with Ctrl).
    Scale,
    /// Swirling-sweeper: a volume-preserving pull.
    Pull,
}

impl ToolKind {
    /// Every tool, in the toolbar's order.
    pub const ALL: [ToolKind; 4] = [ToolKind::Grab, ToolKind::Rotate, ToolKind::Scale, ToolKind::Pull];

    /// The tool's name, as the toolbar and the session's labels write it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ToolKind::Grab => "grab",
            ToolKind::Rotate => "rotate",
            ToolKind::Scale => "scale",
            ToolKind::Pull => "pull",
        }
    }
}

/// The tool's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Brush {
    /// The tool.
    pub kind: ToolKind,
    /// An ellipsoid (radii `radius · (1, 1, flatten)`) instead of a ball.
    pub ellipsoid: bool,
    /// The ellipsoid's third semi-axis relative to the others.
    pub flatten: f64,
    /// The tool's radius, in world units.
    pub radius: f64,
    /// λ of eq. 46 relative to the radius: how far beyond the tool its effect
    /// fades (the pull's swirls reach 3·radius whatever it is).
    pub strength: f64,
    /// Mirror planes x = 0, y = 0, z = 0.
    pub mirror: [bool; 3],
}

impl Default for Brush {
    fn default() -> Self {
        Self { kind: ToolKind::Grab, ellipsoid: false, flatten: 0.5, radius: 0.25, strength: 1.0, mirror: [false; 3] }
    }
}

/// One frame's motion of the tool, in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameMotion {
    /// Translate by the vector (grab, pull).
    Translate(DVec3),
    /// Rotate about `axis` through the tool's centre by `angle_deg`.
    Rotate {
        /// The axis (unit).
        axis: DVec3,
        /// Degrees, right-handed about the axis.
        angle_deg: f64,
    },
    /// Scale about the tool's centre by the factor (> 0).
    Scale(f64),
}

/// The reflections the mirror planes generate (the identity first).
fn reflections(mirror: [bool; 3]) -> Vec<DMat3> {
    let mut out = vec![DMat3::IDENTITY];
    for (axis, on) in mirror.iter().enumerate() {
        if *on {
            let mut d = DVec3::ONE;
            d[axis] = -1.0;
            let r = DMat3::from_diagonal(d);
            let more: Vec<DMat3> = out.iter().map(|m| r * *m).collect();
            out.extend(more);
        }
    }
    out
}

impl Brush {
    fn tool(&self, center: DVec3) -> ToolSpec {
        if self.ellipsoid {
            ToolSpec::Ellipsoid {
                center: center.to_array(),
                radii: [self.radius, self.radius, self.radius * self.flatten],
            }
        } else {
            ToolSpec::Ball { center: center.to_array(), radius: self.radius }
        }
    }

    fn lambda(&self) -> f64 {
        self.strength * self.radius
    }

    /// The recipe entries of one frame: the tool at `center` moved by
    /// `motion`, with its mirror images. Empty when the motion is nil.
    #[must_use]
    pub fn frame(&self, center: DVec3, motion: FrameMotion) -> Vec<Spec> {
        let nil = match motion {
            FrameMotion::Translate(t) => t == DVec3::ZERO,
            FrameMotion::Rotate { angle_deg, .. } => angle_deg == 0.0,
            FrameMotion::Scale(f) => f == 1.0,
        };
        if nil {
            return Vec::new();
        }
        let images = reflections(self.mirror);
        if self.kind == ToolKind::Pull {
            let FrameMotion::Translate(t) = motion else { return Vec::new() };
            return images
                .iter()
                .map(|r| {
                    Spec::SwirlingSweeper(SwirlingSweeperSpec {
                        from: (*r * center).to_array(),
                        translate: (*r * t).to_array(),
                        radius: self.radius,
                        swirls: 8,
                        method: Default::default(),
                        steps: None,
                    })
                })
                .collect();
        }
        let motion_of = |r: &DMat3| match motion {
            FrameMotion::Translate(t) => MotionSpec::Translate((*r * t).to_array()),
            // An axis is a pseudo-vector: a reflection also flips it.
            FrameMotion::Rotate { axis, angle_deg } => MotionSpec::Rotate(RotateMotion {
                center: (*r * center).to_array(),
                axis: (r.determinant() * (*r * axis)).to_array(),
                angle_deg,
            }),
            FrameMotion::Scale(f) => {
                MotionSpec::Scale(ScaleMotion { center: (*r * center).to_array(), factor: Factor::Uniform(f) })
            }
        };
        if images.len() == 1 {
            return vec![Spec::Sweeper(SweeperSpec {
                tool: self.tool(center),
                lambda: self.lambda(),
                motion: motion_of(&images[0]),
                steps: None,
                allow_foldover: false,
            })];
        }
        vec![Spec::Sweepers(SweepersSpec {
            tools: images
                .iter()
                .map(|r| ToolMotionSpec { tool: self.tool(*r * center), lambda: self.lambda(), motion: motion_of(r) })
                .collect(),
            mirror: None,
            blending: Blending::default(),
            steps: None,
            allow_foldover: false,
        })]
    }

    /// Where the tool's centre is after a frame's motion (a translating tool
    /// follows the mouse; rotation and scaling keep it in place).
    #[must_use]
    pub fn moved_center(&self, center: DVec3, motion: FrameMotion) -> DVec3 {
        match motion {
            FrameMotion::Translate(t) => center + t,
            _ => center,
        }
    }

    /// The tool's mirror images' centres (the tool's own first).
    #[must_use]
    pub fn images(&self, center: DVec3) -> Vec<DVec3> {
        reflections(self.mirror).iter().map(|r| *r * center).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_images_reflect_the_tool_and_its_motion() {
        let brush = Brush { mirror: [true, false, false], ..Brush::default() };
        let c = DVec3::new(0.5, 0.2, 0.1);
        let specs = brush.frame(c, FrameMotion::Translate(DVec3::new(0.1, 0.0, 0.05)));
        let [Spec::Sweepers(s)] = specs.as_slice() else { panic!("one sweepers entry: {specs:?}") };
        assert_eq!(s.tools.len(), 2);
        assert_eq!(s.tools[1].tool, ToolSpec::Ball { center: [-0.5, 0.2, 0.1], radius: brush.radius });
        assert_eq!(s.tools[1].motion, MotionSpec::Translate([-0.1, 0.0, 0.05]));
        // A rotation's axis is a pseudo-vector: mirrored by x = 0, an axis along x stays, one along y flips.
        let specs = brush.frame(c, FrameMotion::Rotate { axis: DVec3::Y, angle_deg: 10.0 });
        let [Spec::Sweepers(s)] = specs.as_slice() else { panic!() };
        let MotionSpec::Rotate(m) = &s.tools[1].motion else { panic!() };
        assert_eq!(m.axis, [0.0, -1.0, 0.0]);
        assert_eq!(reflections([true, true, true]).len(), 8);
    }

    #[test]
    fn a_nil_motion_makes_no_entry() {
        let brush = Brush::default();
        assert!(brush.frame(DVec3::ZERO, FrameMotion::Translate(DVec3::ZERO)).is_empty());
        assert!(brush.frame(DVec3::ZERO, FrameMotion::Scale(1.0)).is_empty());
    }
}
