//! Recipe kinds of the curve controls (survey §2.2): their parameters as
//! written in recipes, their conversion into the techniques of this folder,
//! and their handles.

use crate::curve::chang_rockwood::{ChangRockwood, KnotFrame, Recursion};
use crate::curve::{Curve, CurveKind};
use crate::error::{finite, finite3, interval};
use crate::handle::{samples, Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::placement::{frame_of, placed, Axis, PlacementParams};
use crate::{Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
    pub fn kind(self) -> crate::curve::CurveKind {
        use crate::curve::CurveKind;
        match self {
            Self::CatmullRom => CurveKind::CatmullRom,
            Self::Polyline => CurveKind::Polyline,
            Self::Bspline => CurveKind::BSpline,
            Self::Bezier => CurveKind::Bezier,
        }
    }
}

fn default_unit() -> [f64; 2] {
    [0.0, 1.0]
}

/// One knot frame of a Chang–Rockwood deformation: where the knot goes, and
/// its handles, given or as a turned and scaled rest frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KnotFrameSpec {
    /// The knot's new position c_i.
    pub center: [f64; 3],
    /// The handle u_i (the image of e_x); default e_x turned and scaled as below.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u: Option<[f64; 3]>,
    /// The handle v_i (the image of e_y); default e_y turned and scaled as below.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<[f64; 3]>,
    /// Axis of a rotation of the rest handles (default e_z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_axis: Option<[f64; 3]>,
    /// Angle of that rotation in degrees (default 0).
    #[serde(default)]
    pub rotation_deg: f64,
    /// Scale of the rest handles (default 1).
    #[serde(default = "default_one")]
    pub scale: f64,
}

fn default_one() -> f64 {
    1.0
}

/// Which recursion of Chang and Rockwood.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RecursionName {
    /// Eq. 14 on points: exact linear tapers, the last knot needs no handles.
    #[default]
    Points,
    /// On rigid maps by screw interpolation: exact Barr twists and bends.
    RigidMaps,
}

/// Parameters of `kind = "chang_rockwood"` (survey §2.2.1, eq. 13–14).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChangRockwoodSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1]: the part of the axis the knots divide evenly (default [0, 1]).
    #[serde(default = "default_unit")]
    pub range: [f64; 2],
    /// The frames at the n + 1 knots z0 + i (z1 − z0)/n, first to last.
    pub frames: Vec<KnotFrameSpec>,
    /// "points" (default) or "rigid_maps".
    #[serde(default)]
    pub recursion: RecursionName,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl ChangRockwoodSpec {
    /// The placed deformation.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let frames = self
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let at = format!("frames[{i}]");
                let axis = match f.rotation_axis {
                    Some(a) => crate::error::direction(&format!("{at}.rotation_axis"), a)?,
                    None => DVec3::Z,
                };
                let angle = finite(&format!("{at}.rotation_deg"), f.rotation_deg)?.to_radians();
                let scale = finite(&format!("{at}.scale"), f.scale)?;
                let r = crate::math::rotation::about_axis(axis, angle) * scale;
                let handle = |given: Option<[f64; 3]>, rest: DVec3, name: &str| match given {
                    Some(h) => finite3(&format!("{at}.{name}"), h),
                    None => Ok(r * rest),
                };
                Ok(KnotFrame {
                    center: finite3(&format!("{at}.center"), f.center)?,
                    u: handle(f.u, DVec3::X, "u")?,
                    v: handle(f.v, DVec3::Y, "v")?,
                })
            })
            .collect::<Result<Vec<_>, ParamError>>()?;
        let recursion = match self.recursion {
            RecursionName::Points => Recursion::Points,
            RecursionName::RigidMaps => Recursion::RigidMaps,
        };
        placed(self.axis, self.placement.as_ref(), Box::new(ChangRockwood::new(z0, z1, &frames, recursion)?))
    }
}

/// b_z of a blendeforming recipe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BlendProfileName {
    /// Eq. 19, 16 t²(1 − t)²: amplitudes below 3√3/16 ≈ 0.325.
    #[default]
    Quartic,
    /// Linear flanks eased over `width`: amplitudes below ½ − width.
    Ramped,
}

/// The streamlines of a blendeforming recipe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StreamlinesName {
    /// Parallel to the axis over `range` (eq. 18).
    #[default]
    Parallel,
    /// Circles about the axis over `angles_deg` (the bending variant).
    Cylindrical,
}

/// A blendeforming control curve with height and radial control points (figure 14).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BlendCurveSpec {
    /// The curve's points `[x, y]` in the plane across the streamlines (`[r, z]` for cylindrical ones).
    pub points: Vec<[f64; 2]>,
    /// The height at each point, in units of the bundle's length.
    pub heights: Vec<f64>,
    /// The radius of influence at each point (> 0).
    pub radii: Vec<f64>,
    /// "catmull_rom" (default) or "polyline".
    #[serde(default)]
    pub kind: CurveName,
}

/// Parameters of `kind = "blendeform"` (survey §2.2.3, eq. 18–19; Mason and Wyvill).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BlendeformSpec {
    /// The streamlines' axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1]: the bundle along the axis (default [0, 1]).
    #[serde(default = "default_unit")]
    pub range: [f64; 2],
    /// "parallel" (default) or "cylindrical".
    #[serde(default)]
    pub streamlines: StreamlinesName,
    /// For cylindrical streamlines, [θ0, θ1] in degrees about the axis (default [0, 90]).
    #[serde(default = "default_angles")]
    pub angles_deg: [f64; 2],
    /// "quartic" (default, eq. 19) or "ramped".
    #[serde(default)]
    pub profile: BlendProfileName,
    /// The easing width of the ramped profile, in (0, 1/4] (default 0.1).
    #[serde(default = "default_width")]
    pub width: f64,
    /// Height points `[x, y, height, radius]` (`[r, z, …]` for cylindrical streamlines); heights in units of the bundle.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<[f64; 4]>,
    /// Or a control curve with height and radial control points.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curve: Option<BlendCurveSpec>,
    /// Accept amplitudes above d_max, where the streamlines' points change order (foldover).
    #[serde(default)]
    pub allow_foldover: bool,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

fn default_angles() -> [f64; 2] {
    [0.0, 90.0]
}

fn default_width() -> f64 {
    0.1
}

impl BlendeformSpec {
    /// The placed deformation.
    ///
    /// # Errors
    /// The first invalid field; an amplitude above d_max without `allow_foldover` (`amplitude`).
    pub fn technique(&self) -> Result<Box<dyn Deformation>, ParamError> {
        use crate::curve::blendeform::{Amplitude, Blendeform, HeightPoint, Profile, Streamlines};
        let amplitude = match (&self.curve, self.points.is_empty()) {
            (Some(_), false) => {
                return Err(ParamError::invalid("curve", "give height points or a control curve, not both"));
            }
            (None, true) => return Err(ParamError::invalid("points", "give height points or a control curve")),
            (None, false) => Amplitude::Points(
                self.points.iter().map(|p| HeightPoint { center: [p[0], p[1]], height: p[2], radius: p[3] }).collect(),
            ),
            (Some(c), true) => {
                let kind = c.kind.kind();
                let pts = c.points.iter().map(|p| DVec3::new(p[0], p[1], 0.0)).collect();
                let curve = crate::curve::Curve::new(pts, kind).map_err(|e| e.at("curve"))?;
                Amplitude::Curve { curve, heights: c.heights.clone(), radii: c.radii.clone() }
            }
        };
        let profile = match self.profile {
            BlendProfileName::Quartic => Profile::Quartic,
            BlendProfileName::Ramped => Profile::Ramped { width: self.width },
        };
        let streamlines = match self.streamlines {
            StreamlinesName::Parallel => Streamlines::Parallel,
            StreamlinesName::Cylindrical => {
                let (a, b) = interval("angles_deg", self.angles_deg)?;
                Streamlines::Cylindrical { from: a.to_radians(), to: b.to_radians() }
            }
        };
        let f = Blendeform::new(amplitude, profile, streamlines, self.range, self.allow_foldover).map_err(|e| {
            let f = e.field();
            if f.starts_with("heights") || f.starts_with("radii") || f == "curve" {
                e.at("curve")
            } else {
                e
            }
        })?;
        placed(self.axis, self.placement.as_ref(), Box::new(f))
    }
}

/// How an axial deformation carries frames along its curves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FrameMethodName {
    /// Rotation minimising frames by double reflection.
    #[default]
    DoubleReflection,
    /// Eq. 15–17's rotation of the previous normal (corrected).
    Rotation,
    /// Frenet frames (they flip at inflection points).
    Frenet,
}

/// Parameters of `kind = "axial"` (survey §2.2.2, eq. 15–17; Lazarus et al.).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AxialSpec {
    /// The reference axis's points (curved or not).
    pub reference: Vec<[f64; 3]>,
    /// The deformed axis's points, as many.
    pub deformed: Vec<[f64; 3]>,
    /// "catmull_rom" (default), "polyline", "bspline" or "bezier", for both curves.
    #[serde(default)]
    pub curve: CurveName,
    /// "double_reflection" (default), "rotation" or "frenet".
    #[serde(default)]
    pub frames: FrameMethodName,
    /// The reference frame's normal at the first point (default e_z, or e_x along z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<[f64; 3]>,
    /// The deformed frame's normal at the first point (default: the reference's, turned with the first tangent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformed_normal: Option<[f64; 3]>,
    /// A radius of influence around the reference axis, with a smooth falloff (default: all space follows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
}

impl AxialSpec {
    /// The axial deformation.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::curve::axial::Axial, ParamError> {
        use crate::curve::axial::{Axial, FrameMethod};
        use crate::curve::Curve;
        let kind = self.curve.kind();
        let pts = |field: &str, list: &[[f64; 3]]| -> Result<Vec<DVec3>, ParamError> {
            list.iter().enumerate().map(|(i, p)| finite3(&format!("{field}[{i}]"), *p)).collect()
        };
        let r = Curve::new(pts("reference", &self.reference)?, kind).map_err(|e| e.at("reference"))?;
        let d = Curve::new(pts("deformed", &self.deformed)?, kind).map_err(|e| e.at("deformed"))?;
        let method = match self.frames {
            FrameMethodName::DoubleReflection => FrameMethod::DoubleReflection,
            FrameMethodName::Rotation => FrameMethod::Rotation,
            FrameMethodName::Frenet => FrameMethod::Frenet,
        };
        Axial::new(
            r,
            d,
            method,
            self.normal.map(DVec3::from_array),
            self.deformed_normal.map(DVec3::from_array),
            self.radius,
        )
    }
}

/// A bone of a skeleton recipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BoneSpec {
    /// The joint it turns about.
    pub head: [f64; 3],
    /// Its end.
    pub tail: [f64; 3],
    /// The bone it hangs from (an earlier one), which carries it along.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<usize>,
}

/// A key pose: every bone's rotation about its head, relative to its parent, reached at `frame`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyPoseSpec {
    /// The frame (≥ 1) at which the pose is reached; frame 0 is the rest pose.
    pub frame: usize,
    /// Per bone `[ax, ay, az, angle_deg]`: the rotation about the axis through its head.
    pub rotations: Vec<[f64; 4]>,
}

fn default_time_step() -> f64 {
    1.0 / 30.0
}

fn default_substeps() -> usize {
    4
}

/// Parameters of `kind = "skeleton"` (survey §2.2.4; Capell et al. 2002).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SkeletonDrivenSpec {
    /// The rest skeleton.
    pub bones: Vec<BoneSpec>,
    /// `[[x0, y0, z0], [x1, y1, z1]]`: the box the lattice covers (the shape must lie in it).
    pub bounds: [[f64; 3]; 2],
    /// The side of the lattice's cubic cells.
    pub cell: f64,
    /// Lattice nodes this close to a bone follow it rigidly.
    pub bind_radius: f64,
    /// Young's modulus (default 500).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub young: Option<f64>,
    /// Poisson's ratio (default 0.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poisson: Option<f64>,
    /// Density (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// Mass-proportional damping α (default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_damping: Option<f64>,
    /// Stiffness-proportional damping β (default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_damping: Option<f64>,
    /// Key poses, in increasing frames; bones' angles are interpolated linearly between them and held after the last.
    pub keys: Vec<KeyPoseSpec>,
    /// The frame the recipe produces (default: the last key's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<usize>,
    /// Seconds per frame (default 1/30).
    #[serde(default = "default_time_step")]
    pub time_step: f64,
    /// Implicit Euler steps per frame (default 4).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
}

impl SkeletonDrivenSpec {
    /// Simulates up to the frame and returns its deformation (stepped by frames).
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::curve::skeleton::SkeletonFrames, ParamError> {
        use crate::curve::skeleton::{Bone, Material, SkeletonLattice};
        use crate::math::screw::Affine;
        let bones: Vec<Bone> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let at = format!("bones[{i}]");
                if b.parent.is_some_and(|p| p >= i) {
                    return Err(ParamError::invalid(&format!("{at}.parent"), "must name an earlier bone"));
                }
                Ok(Bone {
                    head: finite3(&format!("{at}.head"), b.head)?,
                    tail: finite3(&format!("{at}.tail"), b.tail)?,
                })
            })
            .collect::<Result<_, _>>()?;
        let d = Material::default();
        let material = Material {
            young: self.young.unwrap_or(d.young),
            poisson: self.poisson.unwrap_or(d.poisson),
            density: self.density.unwrap_or(d.density),
            mass_damping: self.mass_damping.unwrap_or(d.mass_damping),
            stiffness_damping: self.stiffness_damping.unwrap_or(d.stiffness_damping),
        };
        let (lo, hi) = (finite3("bounds[0]", self.bounds[0])?, finite3("bounds[1]", self.bounds[1])?);
        if !(lo.cmplt(hi).all()) {
            return Err(ParamError::invalid("bounds", "the first corner must be below the second along every axis"));
        }
        let lattice = SkeletonLattice::new(&bones, crate::Aabb::new(lo, hi), self.cell, self.bind_radius, material)?;
        // Key angles per bone: (axis, radians) at each key frame, the rest at frame 0.
        let mut last_frame = 0;
        let mut keys: Vec<(usize, Vec<(DVec3, f64)>)> = vec![(0, vec![(DVec3::Z, 0.0); bones.len()])];
        for (k, key) in self.keys.iter().enumerate() {
            let at = format!("keys[{k}]");
            if key.frame <= last_frame {
                return Err(ParamError::invalid(&format!("{at}.frame"), "key frames must increase, from 1"));
            }
            if key.rotations.len() != bones.len() {
                return Err(ParamError::invalid(
                    &format!("{at}.rotations"),
                    format!("{} rotations for {} bones", key.rotations.len(), bones.len()),
                ));
            }
            let rot = key
                .rotations
                .iter()
                .enumerate()
                .map(|(b, r)| {
                    let field = format!("{at}.rotations[{b}]");
                    let angle = finite(&field, r[3])?.to_radians();
                    let axis =
                        if angle == 0.0 { DVec3::Z } else { crate::error::direction(&field, [r[0], r[1], r[2]])? };
                    Ok((axis, angle))
                })
                .collect::<Result<Vec<_>, ParamError>>()?;
            last_frame = key.frame;
            keys.push((key.frame, rot));
        }
        let frame = self.frame.unwrap_or(last_frame);
        if frame > 10_000 {
            return Err(ParamError::out_of_range("frame", frame as f64, "at most 10000"));
        }
        // Forward kinematics: a bone's world map is its parent's after its own rotation about its head.
        let pose_at = |f: usize| -> Vec<Affine> {
            let k = keys.iter().rposition(|k| k.0 <= f).unwrap_or(0);
            let local: Vec<(DVec3, f64)> = match keys.get(k + 1) {
                Some(next) => {
                    let w = (f - keys[k].0) as f64 / (next.0 - keys[k].0) as f64;
                    // Linear in angle about the next key's axis when the axes agree; else the next key's axis.
                    keys[k]
                        .1
                        .iter()
                        .zip(&next.1)
                        .map(|(a, b)| (b.0, a.1 * (1.0 - w) * a.0.dot(b.0) + b.1 * w))
                        .collect()
                }
                None => keys[k].1.clone(),
            };
            let mut world: Vec<Affine> = Vec::with_capacity(bones.len());
            for (i, b) in bones.iter().enumerate() {
                let r = crate::math::rotation::about_axis(local[i].0, local[i].1);
                let own = Affine { linear: r, translation: b.head - r * b.head };
                let m = match self.bones[i].parent {
                    Some(p) => world[p].then_after(&own),
                    None => own,
                };
                world.push(m);
            }
            world
        };
        let poses: Vec<Vec<Affine>> = (1..=frame).map(pose_at).collect();
        let anim = lattice.simulate(&poses, self.time_step, self.substeps)?;
        anim.deformation(frame)
    }
}

/// `n + 1` samples of the curve of `kind` through `points`, if it is a valid curve.
#[must_use]
pub(crate) fn sampled(points: &[[f64; 3]], kind: CurveKind, n: u32) -> Option<Vec<DVec3>> {
    let c = Curve::new(points.iter().map(|p| DVec3::from_array(*p)).collect(), kind).ok()?;
    Some(samples(n, |t| c.eval(c.end() * t).0))
}

impl KindSpec for ChangRockwoodSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        self.technique()
    }
    fn handles(&self) -> Vec<Handle> {
        // The rest axis; the knots' control polygon and their handles after.
        let f = frame_of(self.axis, self.placement.as_ref()).unwrap_or_default();
        let rest: Vec<DVec3> = self.range.iter().map(|z| f.to_world(DVec3::new(0.0, 0.0, *z))).collect();
        let centers: Vec<DVec3> = self.frames.iter().map(|k| f.to_world(DVec3::from_array(k.center))).collect();
        let mut h = vec![
            Handle::new(Role::Reference, Shape::Polyline(rest), "range"),
            Handle::new(Role::Deformed, Shape::Polyline(centers), "frames"),
        ];
        if let Ok(d) = self.technique() {
            // Each knot's handles, drawn as where the deformation takes a short step along e_x and e_y.
            let n = self.frames.len().max(2) - 1;
            let mut seg = Vec::new();
            for i in 0..=n {
                let z = self.range[0] + (self.range[1] - self.range[0]) * i as f64 / n as f64;
                let at = |x: f64, y: f64| d.apply(f.to_world(DVec3::new(x, y, z)));
                seg.push([at(0.0, 0.0), at(0.25, 0.0)]);
                seg.push([at(0.0, 0.0), at(0.0, 0.25)]);
            }
            h.push(Handle::new(Role::Deformed, Shape::Segments(seg), "frames"));
        }
        h
    }
}

impl KindSpec for BlendeformSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        self.technique()
    }
    fn handles(&self) -> Vec<Handle> {
        // The height points' streamline bundles (their discs at both ends), or the control curve.
        if self.streamlines == StreamlinesName::Cylindrical {
            return Vec::new();
        }
        let f = frame_of(self.axis, self.placement.as_ref()).unwrap_or_default();
        let mut h = Vec::new();
        for (i, p) in self.points.iter().enumerate() {
            let at = format!("points[{i}]");
            for z in self.range {
                let disc = Shape::Circle { center: DVec3::new(p[0], p[1], z), normal: DVec3::Z, radius: p[3] };
                h.push(Handle::new(Role::Anchor, disc, at.clone()));
            }
            let bundle = vec![DVec3::new(p[0], p[1], self.range[0]), DVec3::new(p[0], p[1], self.range[1])];
            h.push(Handle::new(Role::Anchor, Shape::Polyline(bundle), at));
        }
        if let Some(c) = &self.curve {
            // Drawn where the shape is when the bundle holds z = 0, else at the bundle's start.
            let z = if self.range[0] <= 0.0 && self.range[1] >= 0.0 { 0.0 } else { self.range[0] };
            let pts: Vec<[f64; 3]> = c.points.iter().map(|p| [p[0], p[1], z]).collect();
            if let Some(line) = sampled(&pts, c.kind.kind(), 96) {
                h.push(Handle::new(Role::Anchor, Shape::Polyline(line), "curve"));
            }
        }
        h.iter().map(|x| x.map(|p| f.to_world(p))).collect()
    }
}

impl KindSpec for AxialSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let kind = self.curve.kind();
        [(Role::Reference, &self.reference, "reference"), (Role::Deformed, &self.deformed, "deformed")]
            .into_iter()
            .filter_map(|(role, pts, name)| Some(Handle::new(role, Shape::Polyline(sampled(pts, kind, 96)?), name)))
            .collect()
    }
}

impl KindSpec for SkeletonDrivenSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        // The rest bones, then the bones carried by the frame's deformation (their nodes follow them).
        let bones: Vec<[DVec3; 2]> =
            self.bones.iter().map(|b| [DVec3::from_array(b.head), DVec3::from_array(b.tail)]).collect();
        let mut h = vec![Handle::new(Role::Reference, Shape::Segments(bones.clone()), "bones")];
        if let Ok(d) = self.technique() {
            for (i, [a, b]) in bones.iter().enumerate() {
                let pts = samples(16, |t| d.apply(*a + (*b - *a) * t));
                h.push(Handle::new(Role::Deformed, Shape::Polyline(pts), format!("bones[{i}]")));
            }
        }
        h
    }
}
