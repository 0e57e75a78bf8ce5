//! Gesture tools as recipe entries: each frame of a drag becomes one library
//! deformation, foldover-free by construction (survey §3.1).
//!
//! - *grab*: a sweeper translating its tool (§2.5.6, eq. 46–58);
//! - *rotate*: a sweeper rotating its tool about an axis through its centre;
//! - *scale*: a sweeper scaling its tool about its centre;
//! - *pull*: a swirling-sweeper, which preserves volume exactly (§2.5.7, eq. 65–71);
//! - *inflate*: Decaudin's inflation (§2.1.3, eq. 4–5) of the tool's shape,
//!   centred half a radius below the picked point. A frame blows up a tool of
//!   volume ΔV: the shape gains exactly ΔV (eq. 4's map has unit Jacobian
//!   determinant everywhere but at the centre), or loses it with eq. 5 (Ctrl,
//!   or a drag down). Inflations about one centre compose by adding the tools'
//!   volumes (∛(∛(ρ³ + a³)³ + b³) = ∛(ρ³ + a³ + b³)), so a drag of any number
//!   of frames is the inflation of one tool holding their sum;
//! - *twister*: Llamas et al.'s Twister (§2.1.5, eq. 11–12): the frame at the
//!   picked point turns (a drag) or slides (Ctrl) with the cos² weight of its
//!   ball. Shift-click pins an anchor; the twists of the tool, of the anchor
//!   and of their mirror images are then mixed by the two-point constraint,
//!   so the tool's centre reaches its target and the anchor stays exactly
//!   where it is;
//! - *pins*: scodef's point constraints (§2.5.2, eq. 39–42). A click pins a
//!   point of space (its radius of influence the tool's radius then), a
//!   click on a pin removes it, a drag moves a pin (one that starts away from
//!   the pins pins a point there first): every frame is one scodef entry in
//!   which the moved pin goes exactly by the frame's motion and every other
//!   pin, and every mirror image, exactly where it is;
//! - *wires*: Singh and Fiume's wires (§2.5.5). Shift-drag draws a wire on
//!   the surface; a drag near it pulls the wire's points (fully within the
//!   tool's radius, fading with eq. 46's μ over λ beyond) and the surface
//!   follows the wire: every frame is one `wires` entry from the wire as it
//!   was (its reference curve) to the wire moved.
//!
//! Mirror planes X, Y and Z (through the origin) multiply the tool: the
//! images of the tool and of its motion move together as simultaneous
//! sweepers (eq. 59–62), so the surface stays symmetric.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use spacewarp::blend::Blending;
use spacewarp::blend::{
    ScodefSpec, SweeperSpec, SweepersSpec, SwirlingSweeperSpec, ToolMotionSpec, WireSpec, WiresSpec,
};
use spacewarp::mask::DabSpec;
use spacewarp::math::falloff::mu;
use spacewarp::math::real::cbrt;
use spacewarp::motion::{Factor, MotionSpec, RotateMotion, ScaleMotion};
use spacewarp::point::{InflateSpec, InflateTool, TwistSpecOfTwister, TwisterSpec};
use spacewarp::recipe::Spec;
use spacewarp::tool::{Profile, ToolSpec};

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
    /// Decaudin inflation: drag up to blow the tool up, down (or Ctrl) to deflate.
    Inflate,
    /// The Twister: drag to turn the frame at the tool, Ctrl-drag to slide it;
    /// Shift-click pins (or unpins) an anchor that stays still.
    Twister,
    /// scodef's pins: click to pin, click a pin to remove it, drag a pin to move it.
    Pins,
    /// Wires: Shift-drag draws a wire on the surface, a drag pulls it.
    Wires,
    /// Smoothing: a drag flattens the surface under the brush (Laplacian
    /// steps; with Shift, Taubin's λ|μ steps that keep the volume); one
    /// `smooth` entry a stroke.
    Smooth,
    /// The mask: a drag paints where later gestures may not move the
    /// surface, Shift-drag erases; the panel inverts, grows, shrinks and clears it.
    Mask,
}

impl ToolKind {
    /// Every tool, in the toolbar's order.
    pub const ALL: [ToolKind; 10] = [
        ToolKind::Grab,
        ToolKind::Rotate,
        ToolKind::Scale,
        ToolKind::Pull,
        ToolKind::Inflate,
        ToolKind::Twister,
        ToolKind::Pins,
        ToolKind::Wires,
        ToolKind::Smooth,
        ToolKind::Mask,
    ];

    /// Whether a drag of the tool paints dabs where the cursor meets the
    /// surface (smooth, mask) rather than moving a tool through space.
    #[must_use]
    pub fn paints(self) -> bool {
        matches!(self, ToolKind::Smooth | ToolKind::Mask)
    }

    /// The sweeper tools (the scripted sessions' gestures use these).
    pub const SWEEPERS: [ToolKind; 4] = [ToolKind::Grab, ToolKind::Rotate, ToolKind::Scale, ToolKind::Pull];

    /// The tool's name, as the toolbar and the session's labels write it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ToolKind::Grab => "grab",
            ToolKind::Rotate => "rotate",
            ToolKind::Scale => "scale",
            ToolKind::Pull => "pull",
            ToolKind::Inflate => "inflate",
            ToolKind::Twister => "twister",
            ToolKind::Pins => "pins",
            ToolKind::Wires => "wires",
            ToolKind::Smooth => "smooth",
            ToolKind::Mask => "mask",
        }
    }

    /// The toolbar's label (with the tool's key).
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            ToolKind::Grab => "Grab (G)",
            ToolKind::Rotate => "Rotate (R)",
            ToolKind::Scale => "Scale (S)",
            ToolKind::Pull => "Pull (P)",
            ToolKind::Inflate => "Inflate (I)",
            ToolKind::Twister => "Twister (T)",
            ToolKind::Pins => "Pins (C)",
            ToolKind::Wires => "Wires (V)",
            ToolKind::Smooth => "Smooth (B)",
            ToolKind::Mask => "Mask (M)",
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
    /// How the sweepers' effect falls across λ (the survey's smooth profiles,
    /// after the tool's constant inside).
    #[serde(default)]
    pub falloff: Profile,
    /// The Twister's anchor: a point that its gestures keep still (not saved
    /// with the settings).
    #[serde(skip)]
    pub anchor: Option<DVec3>,
    /// The pins tool's pins (not saved with the settings).
    #[serde(skip)]
    pub pins: Pins,
    /// The wires tool's wire (not saved with the settings).
    #[serde(skip)]
    pub wire: WireCurve,
}

/// The most points a drawn wire has.
pub const MAX_WIRE_POINTS: usize = 48;

/// The wires tool's wire: points on the surface as drawn, then as pulled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WireCurve {
    points: [DVec3; MAX_WIRE_POINTS],
    len: usize,
}

impl Default for WireCurve {
    fn default() -> Self {
        Self { points: [DVec3::ZERO; MAX_WIRE_POINTS], len: 0 }
    }
}

impl WireCurve {
    /// The points, first to last.
    #[must_use]
    pub fn points(&self) -> &[DVec3] {
        &self.points[..self.len]
    }

    /// Removes every point.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Adds `p` at the end when it is at least `spacing` from the last
    /// point; false when the wire is full.
    pub fn extend(&mut self, p: DVec3, spacing: f64) -> bool {
        if self.len == MAX_WIRE_POINTS {
            return false;
        }
        if self.len == 0 || (p - self.points[self.len - 1]).length() >= spacing {
            self.points[self.len] = p;
            self.len += 1;
        }
        true
    }

    /// The distance from `p` to the nearest point.
    #[must_use]
    pub fn distance(&self, p: DVec3) -> f64 {
        self.points().iter().map(|q| (*q - p).length()).fold(f64::INFINITY, f64::min)
    }

    fn with(points: &[DVec3]) -> Self {
        let mut w = Self::default();
        let n = points.len().min(MAX_WIRE_POINTS);
        w.points[..n].copy_from_slice(&points[..n]);
        w.len = n;
        w
    }
}

/// The part of a painting tool's radius where its dabs are at full
/// strength: the smoothing tool's, and the mask tool's (a mask is meant to
/// hold what it covers).
pub const DAB_HARDNESS: [f64; 2] = [0.25, 0.5];

/// Dabs of a painting stroke are laid this fraction of the radius apart.
pub const DAB_SPACING: f64 = 0.25;

/// The most operations the mask tool's mask holds (the viewport shows the
/// mask from them, per pixel).
pub const MAX_MASK_OPS: usize = 128;

/// The λ|μ pairs each dab of the smoothing tool applies.
pub const SMOOTH_ITERATIONS: u32 = 8;

/// The most pins the pins tool holds.
pub const MAX_PINS: usize = 16;

/// The pins tool's pins: points of space with their radii of influence, and
/// the one a drag moves.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pins {
    points: [DVec3; MAX_PINS],
    radii: [f64; MAX_PINS],
    len: usize,
    /// The pin a drag moves.
    pub moving: Option<usize>,
}

impl Pins {
    /// The pins, with their radii.
    pub fn iter(&self) -> impl Iterator<Item = (DVec3, f64)> + '_ {
        self.points[..self.len].iter().copied().zip(self.radii[..self.len].iter().copied())
    }

    /// How many there are.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Pins `p` with a radius of influence `radius`; its index, or `None` when full.
    pub fn add(&mut self, p: DVec3, radius: f64) -> Option<usize> {
        if self.len == MAX_PINS {
            return None;
        }
        self.points[self.len] = p;
        self.radii[self.len] = radius;
        self.len += 1;
        Some(self.len - 1)
    }

    /// Removes pin `i` (the others keep their order).
    pub fn remove(&mut self, i: usize) {
        if i < self.len {
            self.points.copy_within(i + 1..self.len, i);
            self.radii.copy_within(i + 1..self.len, i);
            self.len -= 1;
            self.moving = None;
        }
    }

    /// Moves pin `i` to `p`.
    pub fn set(&mut self, i: usize, p: DVec3) {
        if i < self.len {
            self.points[i] = p;
        }
    }

    /// The pin nearest `p` within a third of its radius.
    #[must_use]
    pub fn at(&self, p: DVec3) -> Option<usize> {
        self.iter()
            .enumerate()
            .map(|(i, (q, r))| (i, (q - p).length() / r))
            .filter(|(_, d)| *d <= 1.0 / 3.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Removes every pin.
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

impl Default for Brush {
    fn default() -> Self {
        Self {
            kind: ToolKind::Grab,
            ellipsoid: false,
            flatten: 0.5,
            radius: 0.25,
            strength: 1.0,
            mirror: [false; 3],
            falloff: Profile::Smooth,
            anchor: None,
            pins: Pins::default(),
            wire: WireCurve::default(),
        }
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
    /// Inflate by this fraction of the tool's volume (negative: deflate).
    Inflate(f64),
}

/// The Twister's centres closer than this fraction of its radius make its
/// two-point constraint ill-conditioned (the mixed weights grow as
/// 1/(1 − t²) with t the cos² weight of one centre at the other).
const TWISTER_MIN_SEPARATION: f64 = 0.25;

/// The largest turn of one Twister entry: a frame that turns further is
/// cut into entries of at most this (each stays close to the identity, so
/// the weighted screw motions do not fold space).
const TWISTER_MAX_DEGREES: f64 = 5.0;

/// How many entries a frame's motion of size `amount` is cut into so that
/// none moves more than `most` (at least one).
fn steps(amount: f64, most: f64) -> usize {
    (amount / most).ceil().max(1.0) as usize
}

/// The reflections the mirror planes generate (the identity first).
#[must_use]
pub fn reflections(mirror: [bool; 3]) -> Vec<DMat3> {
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
    ///
    /// # Errors
    /// A Twister whose centres (the tool's, the anchor's and their images)
    /// are too close to mix (the message says so).
    pub fn frame(&self, center: DVec3, motion: FrameMotion) -> Result<Vec<Spec>, String> {
        let nil = match motion {
            FrameMotion::Translate(t) => t == DVec3::ZERO,
            FrameMotion::Rotate { angle_deg, .. } => angle_deg == 0.0,
            FrameMotion::Scale(f) => f == 1.0,
            FrameMotion::Inflate(v) => v == 0.0,
        };
        // Only the inflation inflates.
        if nil || (matches!(motion, FrameMotion::Inflate(_)) != (self.kind == ToolKind::Inflate)) {
            return Ok(Vec::new());
        }
        let images = reflections(self.mirror);
        match self.kind {
            ToolKind::Inflate => return Ok(self.inflate_frame(&images, center, motion)),
            ToolKind::Twister => return self.twister_frame(&images, center, motion),
            ToolKind::Pins => return Ok(self.pins_frame(&images, center, motion)),
            ToolKind::Wires => return Ok(self.wires_frame(&images, center, motion).0),
            // Painting tools lay dabs (Session::paint), not frames.
            ToolKind::Smooth | ToolKind::Mask => return Ok(Vec::new()),
            _ => {}
        }
        if self.kind == ToolKind::Pull {
            let FrameMotion::Translate(t) = motion else { return Ok(Vec::new()) };
            return Ok(images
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
                .collect());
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
            // Not reached: an inflation's frame is the inflate tool's (above).
            FrameMotion::Inflate(_) => MotionSpec::Translate([0.0; 3]),
        };
        if images.len() == 1 {
            return Ok(vec![Spec::Sweeper(SweeperSpec {
                tool: self.tool(center),
                lambda: self.lambda(),
                falloff: self.falloff,
                motion: motion_of(&images[0]),
                steps: None,
                allow_foldover: false,
            })]);
        }
        Ok(vec![Spec::Sweepers(SweepersSpec {
            tools: images
                .iter()
                .map(|r| ToolMotionSpec {
                    tool: self.tool(*r * center),
                    lambda: self.lambda(),
                    falloff: self.falloff,
                    motion: motion_of(r),
                })
                .collect(),
            mirror: None,
            blending: Blending::default(),
            steps: None,
            allow_foldover: false,
        })])
    }

    /// The inflate tool's shape scaled to hold `fraction` of its full volume.
    fn inflate_tool(&self, fraction: f64) -> InflateTool {
        let s = self.radius * cbrt(fraction.abs());
        if self.ellipsoid {
            InflateTool::Ellipsoid { radii: [s, s, s * self.flatten] }
        } else {
            InflateTool::Sphere { radius: s }
        }
    }

    /// The tool's full volume (what a drag of one tool radius adds).
    #[must_use]
    pub fn tool_volume(&self) -> f64 {
        let r = self.radius;
        4.0 / 3.0 * std::f64::consts::PI * r * r * r * if self.ellipsoid { self.flatten } else { 1.0 }
    }

    /// One inflation per image (they commute to second order in the
    /// frame's volume: the images' displacements at each other's centres
    /// are small, so the mirror is kept up to that order).
    fn inflate_frame(&self, images: &[DMat3], center: DVec3, motion: FrameMotion) -> Vec<Spec> {
        let FrameMotion::Inflate(v) = motion else { return Vec::new() };
        // An axis-aligned ellipsoid is its own mirror image through the coordinate planes.
        images
            .iter()
            .map(|r| {
                Spec::Inflate(InflateSpec {
                    center: (*r * center).to_array(),
                    tool: self.inflate_tool(v),
                    inverse: v < 0.0,
                    placement: None,
                })
            })
            .collect()
    }

    /// The Twister's reach: its ball's radius (the sweepers' λ beyond the tool).
    fn twister_radius(&self) -> f64 {
        self.radius + self.lambda()
    }

    /// One Twister entry per turn of at most [`TWISTER_MAX_DEGREES`]: the
    /// tool's twist and its images, with the anchor's (still) twists,
    /// constrained when there are several.
    fn twister_frame(&self, images: &[DMat3], center: DVec3, motion: FrameMotion) -> Result<Vec<Spec>, String> {
        let radius = self.twister_radius();
        let (pieces, axis, angle, slide) = match motion {
            FrameMotion::Rotate { axis, angle_deg } => {
                let n = steps(angle_deg.abs(), TWISTER_MAX_DEGREES);
                (n, axis, angle_deg / n as f64, DVec3::ZERO)
            }
            FrameMotion::Translate(t) => {
                let n = steps(t.length(), 0.1 * radius);
                (n, DVec3::Z, 0.0, t / n as f64)
            }
            _ => return Ok(Vec::new()),
        };
        let mut origins: Vec<DVec3> = images.iter().map(|r| *r * center).collect();
        if let Some(a) = self.anchor {
            origins.extend(images.iter().map(|r| *r * a));
        }
        for (i, a) in origins.iter().enumerate() {
            for b in &origins[i + 1..] {
                if (*a - *b).length() < TWISTER_MIN_SEPARATION * radius {
                    return Err(format!(
                        "twister: centres {a} and {b} (the tool, its anchor or their mirror images) are closer than {:.3}, a quarter of its reach; move the tool or the anchor apart",
                        TWISTER_MIN_SEPARATION * radius
                    ));
                }
            }
        }
        let mut out = Vec::with_capacity(pieces);
        let mut at = center;
        for _ in 0..pieces {
            let mut twists: Vec<TwistSpecOfTwister> = images
                .iter()
                .map(|r| TwistSpecOfTwister {
                    origin: (*r * at).to_array(),
                    radius,
                    target_origin: (slide != DVec3::ZERO).then(|| (*r * (at + slide)).to_array()),
                    frame: None,
                    target_frame: None,
                    // An axis is a pseudo-vector: a reflection also flips it.
                    rotation_axis: (angle != 0.0).then(|| (r.determinant() * (*r * axis)).to_array()),
                    rotation_deg: angle,
                })
                .collect();
            if let Some(a) = self.anchor {
                twists.extend(images.iter().map(|r| TwistSpecOfTwister {
                    origin: (*r * a).to_array(),
                    radius,
                    target_origin: None,
                    frame: None,
                    target_frame: None,
                    rotation_axis: None,
                    rotation_deg: 0.0,
                }));
            }
            let constrained = twists.len() > 1;
            out.push(Spec::Twister(TwisterSpec { twists, constrained, placement: None }));
            at += slide;
        }
        Ok(out)
    }

    /// One scodef entry per step of at most a fifth of the moved pin's radius
    /// (a pin's φ has slope at most 2/r, so a lone pin's map stays
    /// one-to-one while its step is under r/2): the moved pin at `center`
    /// goes by the step, the others and every image stay.
    fn pins_frame(&self, images: &[DMat3], center: DVec3, motion: FrameMotion) -> Vec<Spec> {
        let (FrameMotion::Translate(t), Some(moving)) = (motion, self.pins.moving) else { return Vec::new() };
        let radius = self.pins.iter().nth(moving).map_or(self.radius, |(_, r)| r);
        let pieces = steps(t.length(), 0.2 * radius);
        let step = t / pieces as f64;
        let mut at = center;
        let mut out = Vec::with_capacity(pieces);
        for _ in 0..pieces {
            let mut constraints = Vec::with_capacity(images.len() * self.pins.len());
            for r in images {
                for (i, (p, radius)) in self.pins.iter().enumerate() {
                    let (p, d) = if i == moving { (at, step) } else { (p, DVec3::ZERO) };
                    let (p, d) = (*r * p, *r * d);
                    constraints.push([p.x, p.y, p.z, d.x, d.y, d.z, radius]);
                }
            }
            out.push(Spec::Scodef(ScodefSpec { constraints }));
            at += step;
        }
        out
    }

    /// One `wires` entry per step of at most a fifth of the radius: the wire
    /// as it is (the reference curve R) to the wire pulled at `center` (W),
    /// with a wire per mirror image; and the wire after the last step.
    fn wires_frame(&self, images: &[DMat3], center: DVec3, motion: FrameMotion) -> (Vec<Spec>, WireCurve) {
        let FrameMotion::Translate(t) = motion else { return (Vec::new(), self.wire) };
        if self.wire.points().len() < 2 {
            return (Vec::new(), self.wire);
        }
        let pieces = steps(t.length(), 0.2 * self.radius);
        let step = t / pieces as f64;
        let (mut at, mut wire) = (center, self.wire);
        let mut out = Vec::with_capacity(pieces);
        for _ in 0..pieces {
            let moved: Vec<DVec3> = wire
                .points()
                .iter()
                .map(|p| *p + step * mu(((*p - at).length() - self.radius) / self.lambda()))
                .collect();
            let wires = images
                .iter()
                .map(|r| WireSpec {
                    reference: wire.points().iter().map(|p| (*r * *p).to_array()).collect(),
                    wire: moved.iter().map(|p| (*r * *p).to_array()).collect(),
                    scale: 1.0,
                    radius: Some(self.radius + self.lambda()),
                    holder: None,
                    locators: Vec::new(),
                })
                .collect();
            out.push(Spec::Wires(WiresSpec { wires, curve: Default::default(), blending: Default::default(), m: 2.0 }));
            wire = WireCurve::with(&moved);
            at += step;
        }
        (out, wire)
    }

    /// The wire after a frame of `motion` pulled at `center` (the wire itself
    /// for other tools).
    #[must_use]
    pub fn wire_after(&self, center: DVec3, motion: FrameMotion) -> WireCurve {
        if self.kind != ToolKind::Wires {
            return self.wire;
        }
        self.wires_frame(&reflections(self.mirror), center, motion).1
    }

    /// Where a drag's tool is centred for a surface point and its normal:
    /// the point itself, or for the inflation half a radius below it (the
    /// centre must lie inside the shape for the shape to gain the tool's
    /// volume, and off the surface, where eq. 4 is singular).
    #[must_use]
    pub fn start_center(&self, point: DVec3, normal: DVec3) -> DVec3 {
        match self.kind {
            ToolKind::Inflate => point - normal * (0.5 * self.radius),
            _ => point,
        }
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

    /// The dabs of a painting tool at the surface point `point`, with its
    /// mirror images: a ball of the brush's radius, at full strength within
    /// a quarter (smooth) or a half (mask) of it ([`DAB_HARDNESS`]); its
    /// strength the brush's λ factor (at most 1; the pen's pressure scales it).
    #[must_use]
    pub fn dabs(&self, point: DVec3) -> Vec<DabSpec> {
        self.images(point)
            .into_iter()
            .map(|c| DabSpec {
                center: c.to_array(),
                radius: self.radius,
                strength: self.strength.clamp(0.0, 1.0),
                hardness: DAB_HARDNESS[usize::from(self.kind == ToolKind::Mask)],
            })
            .collect()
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
    use spacewarp::math::real::powi;
    use spacewarp::Deformation;

    #[test]
    fn mirror_images_reflect_the_tool_and_its_motion() {
        let brush = Brush { mirror: [true, false, false], ..Brush::default() };
        let c = DVec3::new(0.5, 0.2, 0.1);
        let specs = brush.frame(c, FrameMotion::Translate(DVec3::new(0.1, 0.0, 0.05))).unwrap();
        let [Spec::Sweepers(s)] = specs.as_slice() else { panic!("one sweepers entry: {specs:?}") };
        assert_eq!(s.tools.len(), 2);
        assert_eq!(s.tools[1].tool, ToolSpec::Ball { center: [-0.5, 0.2, 0.1], radius: brush.radius });
        assert_eq!(s.tools[1].motion, MotionSpec::Translate([-0.1, 0.0, 0.05]));
        // A rotation's axis is a pseudo-vector: mirrored by x = 0, an axis along x stays, one along y flips.
        let specs = brush.frame(c, FrameMotion::Rotate { axis: DVec3::Y, angle_deg: 10.0 }).unwrap();
        let [Spec::Sweepers(s)] = specs.as_slice() else { panic!() };
        let MotionSpec::Rotate(m) = &s.tools[1].motion else { panic!() };
        assert_eq!(m.axis, [0.0, -1.0, 0.0]);
        assert_eq!(reflections([true, true, true]).len(), 8);
    }

    fn apply(specs: &[Spec], p: DVec3) -> DVec3 {
        specs.iter().fold(p, |q, s| s.build().unwrap().apply(q))
    }

    /// Eq. 4 about one centre: the frames' tools add their volumes, so that
    /// ρ³ grows by their sum (and eq. 5 takes it off again).
    #[test]
    fn inflation_frames_add_their_tools_volumes() {
        let brush = Brush { kind: ToolKind::Inflate, radius: 0.3, ..Brush::default() };
        let c = DVec3::new(0.1, -0.2, 0.3);
        let fractions = [0.1, 0.25, 0.05, 0.4];
        let mut specs = Vec::new();
        for f in fractions {
            specs.extend(brush.frame(c, FrameMotion::Inflate(f)).unwrap());
        }
        let total: f64 = fractions.iter().sum::<f64>() * powi(brush.radius, 3);
        for p in [DVec3::new(1.0, 0.5, -0.2), DVec3::new(-0.3, 0.2, 0.31), DVec3::new(0.1, -0.2, 0.9)] {
            let (rho, moved) = ((p - c).length(), apply(&specs, p) - c);
            assert!((powi(moved.length(), 3) - (powi(rho, 3) + total)).abs() < 1e-12, "{p}");
            assert!((moved.normalize() - (p - c).normalize()).length() < 1e-12, "radial");
            let back: Vec<Spec> =
                fractions.iter().rev().flat_map(|f| brush.frame(c, FrameMotion::Inflate(-f)).unwrap()).collect();
            assert!((apply(&back, apply(&specs, p)) - p).length() < 1e-12, "deflating undoes it");
        }
        // The mirror images inflate at the images of the centre.
        let mirrored = Brush { mirror: [true, false, false], ..brush };
        let specs = mirrored.frame(c, FrameMotion::Inflate(0.2)).unwrap();
        let centers: Vec<[f64; 3]> =
            specs.iter().map(|s| if let Spec::Inflate(i) = s { i.center } else { panic!("{s:?}") }).collect();
        assert_eq!(centers, vec![c.to_array(), [-c.x, c.y, c.z]]);
    }

    /// The two-point constraint: the tool's centre reaches its target, the
    /// anchor and the mirror images' centres theirs, exactly, although the
    /// balls overlap; unconstrained, the overlap would move them.
    #[test]
    fn the_twister_keeps_its_anchor_still_and_turns_its_centre_exactly() {
        let anchor = DVec3::new(0.35, 0.4, 0.2);
        let brush = Brush {
            kind: ToolKind::Twister,
            radius: 0.3,
            mirror: [true, false, false],
            anchor: Some(anchor),
            ..Brush::default()
        };
        let c = DVec3::new(0.3, 0.0, 0.0);
        for motion in [
            FrameMotion::Rotate { axis: DVec3::new(0.0, 0.6, 0.8), angle_deg: 12.0 },
            FrameMotion::Translate(DVec3::new(0.0, 0.1, 0.04)),
        ] {
            let specs = brush.frame(c, motion).unwrap();
            assert!(specs.len() > 1, "a large motion is cut into several entries");
            let target = match motion {
                FrameMotion::Translate(t) => c + t,
                _ => c,
            };
            for (p, to) in
                [(c, target), (anchor, anchor), (DVec3::new(-c.x, c.y, c.z), DVec3::new(-target.x, target.y, target.z))]
            {
                assert!((apply(&specs, p) - to).length() < 1e-12, "{p} went to {} not {to}", apply(&specs, p));
            }
            // Unconstrained, the anchor moves (the balls overlap).
            let loose: Vec<Spec> = specs
                .iter()
                .map(|s| match s {
                    Spec::Twister(t) => Spec::Twister(TwisterSpec { constrained: false, ..t.clone() }),
                    s => s.clone(),
                })
                .collect();
            assert!((apply(&loose, anchor) - anchor).length() > 1e-4);
        }
        // Centres too close to mix are refused, naming them.
        let close = Brush { anchor: Some(c + DVec3::new(0.01, 0.0, 0.0)), ..brush };
        let e = close.frame(c, FrameMotion::Rotate { axis: DVec3::Z, angle_deg: 1.0 }).unwrap_err();
        assert!(e.contains("closer than"), "{e}");
    }

    /// Eq. 42's interpolation: the moved pin goes exactly by the motion, the
    /// other pins and the images stay exactly, though their balls overlap.
    #[test]
    fn the_moved_pin_goes_by_the_motion_and_the_others_stay() {
        let mut brush = Brush { kind: ToolKind::Pins, radius: 0.4, mirror: [true, false, false], ..Brush::default() };
        let (a, b) = (DVec3::new(0.3, 0.1, 0.2), DVec3::new(0.35, 0.3, 0.1));
        brush.pins.add(a, 0.4);
        brush.pins.add(b, 0.3);
        brush.pins.moving = Some(0);
        let t = DVec3::new(0.0, 0.05, 0.2);
        let specs = brush.frame(a, FrameMotion::Translate(t)).unwrap();
        assert!(specs.len() >= 3, "a motion longer than a fifth of the radius is cut");
        for (p, to) in [(a, a + t), (b, b), (DVec3::new(-b.x, b.y, b.z), DVec3::new(-b.x, b.y, b.z))] {
            assert!((apply(&specs, p) - to).length() < 1e-9, "{p} went to {}, not {to}", apply(&specs, p));
        }
        brush.pins.moving = None;
        assert!(brush.frame(a, FrameMotion::Translate(t)).unwrap().is_empty(), "no pin moved, no entry");
        assert_eq!(brush.pins.at(b + DVec3::new(0.05, 0.0, 0.0)), Some(1));
        brush.pins.remove(0);
        assert_eq!(brush.pins.len(), 1);
        assert_eq!(brush.pins.at(b), Some(0));
    }

    /// The surface follows the wire: every point of the reference curve goes
    /// to its point on the wire (Singh and Fiume's map at distance 0), and the
    /// wire after the frame is the last entry's W.
    #[test]
    fn the_reference_curve_goes_onto_the_pulled_wire() {
        let mut brush = Brush { kind: ToolKind::Wires, radius: 0.2, ..Brush::default() };
        for i in 0..7 {
            let a = -0.6 + 0.2 * f64::from(i);
            assert!(brush.wire.extend(DVec3::new(a, 0.1 * a * a, 1.0 - 0.3 * a * a), 0.05));
        }
        let c = brush.wire.points()[3];
        let t = DVec3::new(0.0, 0.1, 0.15);
        let specs = brush.frame(c, FrameMotion::Translate(t)).unwrap();
        assert!(specs.len() >= 2);
        let mut p: Vec<DVec3> = brush.wire.points().to_vec();
        for s in &specs {
            let Spec::Wires(w) = s else { panic!("{s:?}") };
            let f = s.build().unwrap();
            for (q, (r, to)) in p.iter_mut().zip(w.wires[0].reference.iter().zip(&w.wires[0].wire)) {
                assert!((*q - DVec3::from_array(*r)).length() < 1e-12);
                *q = f.apply(*q);
                assert!((*q - DVec3::from_array(*to)).length() < 1e-9, "{q} vs {to:?}");
            }
        }
        let after = brush.wire_after(c, FrameMotion::Translate(t));
        assert!((after.points()[3] - (c + t)).length() < 1e-12, "the grabbed point moves by the whole motion");
        assert_eq!(after.points()[0], brush.wire.points()[0], "a point beyond λ stays");
        for (a, b) in after.points().iter().zip(&p) {
            assert!((*a - *b).length() < 1e-9);
        }
    }

    #[test]
    fn a_nil_motion_makes_no_entry() {
        let brush = Brush::default();
        assert!(brush.frame(DVec3::ZERO, FrameMotion::Translate(DVec3::ZERO)).unwrap().is_empty());
        assert!(brush.frame(DVec3::ZERO, FrameMotion::Scale(1.0)).unwrap().is_empty());
        let inflate = Brush { kind: ToolKind::Inflate, ..brush };
        assert!(inflate.frame(DVec3::ZERO, FrameMotion::Inflate(0.0)).unwrap().is_empty());
    }
}
