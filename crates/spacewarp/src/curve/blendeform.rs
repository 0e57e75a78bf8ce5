//! Blendeforming (survey §2.2.3, eq. 18–19, figures 13–14; Mason and Wyvill
//! 2001): a foldover-free, invertible deformation made of a bundle of
//! streamlines that never cross.
//!
//! **Parallel streamlines.** In the canonical frame, with the bundle over
//! z ∈ [z0, z1] of length L and t = (z − z0)/L,
//!
//! z_def = z + L b_xy(x, y) b_z(t)   (eq. 18)
//!
//! and x, y unchanged. ∂z_def/∂z = 1 + b_xy b_z′(t), so the map is monotone
//! along every streamline — foldover-free and invertible — exactly when
//! |b_xy| < d_max = 1 / max |b_z′|, whatever b_xy's slope (det J is that
//! derivative). The amplitude is in units of L, as the survey's z ∈ [0, 1].
//!
//! **Cylindrical streamlines** (the original's bending variant): circles
//! about the z axis over the angles θ ∈ [θ0, θ1] of width Θ, with
//! t = (θ − θ0)/Θ: θ_def = θ + Θ b(r, z) b_z(t), r and z unchanged; the same
//! bound keeps the circles' points in order.
//!
//! **b_z** ([`Profile`]): eq. 19's 16 t²(1 − t)², d_max = 3√3/16 ≈ 0.325, and
//! profiles that allow more: any bump rising from 0 to 1 by t = ½ has a slope
//! of at least 2 somewhere, so d_max ≤ ½; [`Profile::Ramped`] (linear flanks
//! eased by quadratics over a width w, C¹) reaches d_max = ½ − w. (The
//! original paper's own functions were not at hand; these are derived here.)
//!
//! **b_xy** ([`Amplitude`]): height points (a point of the (x, y) plane moved
//! by a height that fades with a radius), a control curve in the plane with
//! heights and radii at its points (figure 14's height and radial control
//! points, interpolated along the curve, faded by the distance to it), or any
//! function with its bound. Amplitudes whose bound exceeds d_max are refused
//! unless foldover is allowed.

use crate::curve::Curve;
use crate::error::interval;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::mu;
use crate::math::real::{atan2, cos, hypot, sin};
use crate::placement::{frame_of, placed, Axis, PlacementParams};
use crate::spec::{default_range, sampled, CurveName};
use crate::{Aabb, Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// b_z: how the streamlines' displacement is distributed along them.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Profile {
    /// Eq. 19: 16 t²(1 − t)², d_max = 3√3/16.
    #[default]
    Quartic,
    /// Linear flanks eased by quadratics over `width` w ∈ (0, ¼]: d_max = ½ − w.
    Ramped {
        /// The easing width w.
        width: f64,
    },
}

impl Profile {
    /// b_z(t) and b_z′(t); 0 outside [0, 1].
    #[must_use]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        if !(0.0..=1.0).contains(&t) {
            return (0.0, 0.0);
        }
        match *self {
            Self::Quartic => {
                let s = t * (1.0 - t);
                (16.0 * s * s, 32.0 * s * (1.0 - 2.0 * t))
            }
            Self::Ramped { width: w } => {
                // Symmetric about ½; the rising half on [0, ½].
                let (u, sign) = if t <= 0.5 { (t, 1.0) } else { (1.0 - t, -1.0) };
                let s = 1.0 / (0.5 - w);
                let (v, d) = if u < w {
                    (s * u * u / (2.0 * w), s * u / w)
                } else if u <= 0.5 - w {
                    (s * w / 2.0 + s * (u - w), s)
                } else {
                    let e = 0.5 - u;
                    (1.0 - s * e * e / (2.0 * w), s * e / w)
                };
                (v, sign * d)
            }
        }
    }

    /// d_max = 1 / max |b_z′|.
    #[must_use]
    pub fn d_max(&self) -> f64 {
        match *self {
            Self::Quartic => 3.0 * 3.0_f64.sqrt() / 16.0,
            Self::Ramped { width } => 0.5 - width,
        }
    }
}

/// A height point: b = height · μ(‖(x, y) − center‖ / radius).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeightPoint {
    /// The point of the plane.
    pub center: [f64; 2],
    /// Its height, in units of the bundle's length.
    pub height: f64,
    /// Its radius of influence (> 0).
    pub radius: f64,
}

/// b_xy (or b(r, z) for cylindrical streamlines).
#[derive(Clone)]
pub enum Amplitude {
    /// The sum of height points.
    Points(Vec<HeightPoint>),
    /// A control curve in the plane — points (x, y, 0), or (r, z, 0) for
    /// cylindrical streamlines — with a height and a radius at each of its
    /// points, interpolated along it: b = h(u) μ(d / r(u)) with u the closest
    /// parameter and d the distance.
    Curve {
        /// The curve.
        curve: Curve,
        /// Heights at its points.
        heights: Vec<f64>,
        /// Radii at its points (> 0).
        radii: Vec<f64>,
    },
    /// Any function, with a bound on |b|.
    Function {
        /// b(x, y).
        f: Arc<dyn Fn(f64, f64) -> f64 + Send + Sync>,
        /// sup |b|, the bound checked against d_max.
        bound: f64,
    },
}

impl std::fmt::Debug for Amplitude {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Points(p) => f.debug_tuple("Points").field(p).finish(),
            Self::Curve { heights, radii, .. } => {
                f.debug_struct("Curve").field("heights", heights).field("radii", radii).finish_non_exhaustive()
            }
            Self::Function { bound, .. } => f.debug_struct("Function").field("bound", bound).finish_non_exhaustive(),
        }
    }
}

impl Amplitude {
    /// sup |b|: the sum of |heights| for points (their supports may overlap), the largest |height| for a curve.
    fn bound(&self) -> f64 {
        match self {
            Self::Points(p) => p.iter().map(|h| h.height.abs()).sum(),
            Self::Curve { heights, .. } => heights.iter().map(|h| h.abs()).fold(0.0, f64::max),
            Self::Function { bound, .. } => *bound,
        }
    }

    /// b at (a, b) of the plane.
    fn eval(&self, a: f64, b: f64) -> f64 {
        match self {
            Self::Points(p) => p
                .iter()
                .map(|h| {
                    let d = hypot(a - h.center[0], b - h.center[1]);
                    h.height * mu(d / h.radius)
                })
                .sum(),
            Self::Curve { curve, heights, radii } => {
                let q = DVec3::new(a, b, 0.0);
                let reach = radii.iter().copied().fold(0.0, f64::max);
                let Some((u, d)) = curve.closest_within(q, reach) else {
                    return 0.0;
                };
                let lerp = |v: &[f64]| {
                    let k = (u.floor() as usize).min(v.len() - 2);
                    let s = u - k as f64;
                    v[k] * (1.0 - s) + v[k + 1] * s
                };
                let r = lerp(radii);
                if d >= r {
                    0.0
                } else {
                    lerp(heights) * mu(d / r)
                }
            }
            Self::Function { f, .. } => f(a, b),
        }
    }
}

/// The shape of the streamlines.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Streamlines {
    /// Parallel to e_z over [z0, z1] (eq. 18).
    #[default]
    Parallel,
    /// Circles about e_z over the angles [θ0, θ1] (radians), θ0 < θ1 ≤ θ0 + 2π.
    Cylindrical {
        /// θ0.
        from: f64,
        /// θ1.
        to: f64,
    },
}

/// A validated blendeforming deformation.
#[derive(Clone, Debug)]
pub struct Blendeform {
    amplitude: Amplitude,
    profile: Profile,
    streamlines: Streamlines,
    z0: f64,
    length: f64,
}

impl Blendeform {
    /// The deformation; `range` is [z0, z1] for parallel streamlines (unused for cylindrical ones).
    ///
    /// # Errors
    /// Bad parameters (named fields), and an amplitude bound ≥ d_max unless
    /// `allow_foldover` (`amplitude`).
    pub fn new(
        amplitude: Amplitude,
        profile: Profile,
        streamlines: Streamlines,
        range: [f64; 2],
        allow_foldover: bool,
    ) -> Result<Self, ParamError> {
        if let Profile::Ramped { width } = profile {
            let w = crate::error::finite("width", width)?;
            if !(w > 0.0 && w <= 0.25) {
                return Err(ParamError::out_of_range("width", w, "in (0, 1/4]"));
            }
        }
        let (z0, z1) = crate::error::interval("range", range)?;
        match &amplitude {
            Amplitude::Points(p) => {
                for (i, h) in p.iter().enumerate() {
                    let at = format!("points[{i}]");
                    crate::error::finite(&format!("{at}.center"), h.center[0])?;
                    crate::error::finite(&format!("{at}.center"), h.center[1])?;
                    crate::error::finite(&format!("{at}.height"), h.height)?;
                    crate::error::positive(&format!("{at}.radius"), h.radius)?;
                }
            }
            Amplitude::Curve { curve, heights, radii } => {
                let n = curve.points().len();
                if heights.len() != n || radii.len() != n {
                    return Err(ParamError::invalid(
                        "curve",
                        format!(
                            "{n} curve points need {n} heights and {n} radii ({} and {} given)",
                            heights.len(),
                            radii.len()
                        ),
                    ));
                }
                for (i, (h, r)) in heights.iter().zip(radii).enumerate() {
                    crate::error::finite(&format!("heights[{i}]"), *h)?;
                    crate::error::positive(&format!("radii[{i}]"), *r)?;
                }
            }
            Amplitude::Function { bound, .. } => {
                crate::error::finite("bound", *bound)?;
            }
        }
        if let Streamlines::Cylindrical { from, to } = streamlines {
            let (a, b) = crate::error::interval("angles", [from, to])?;
            if b - a > std::f64::consts::TAU + 1e-12 {
                return Err(ParamError::out_of_range("angles", b - a, "a sweep of at most 360°"));
            }
        }
        let bound = amplitude.bound();
        let d_max = profile.d_max();
        if bound >= d_max && !allow_foldover {
            return Err(ParamError::out_of_range(
                "amplitude",
                bound,
                format!("below d_max = {d_max:.4} of this profile, or allow foldover"),
            ));
        }
        Ok(Self { amplitude, profile, streamlines, z0, length: z1 - z0 })
    }

    /// Whether the amplitude's bound keeps the map foldover-free.
    #[must_use]
    pub fn is_foldover_free(&self) -> bool {
        self.amplitude.bound() < self.profile.d_max()
    }

    /// The streamline coordinate s of p, its span, and the amplitude there:
    /// (s, s0, span, b).
    fn coordinates(&self, p: DVec3) -> (f64, f64, f64, f64) {
        match self.streamlines {
            Streamlines::Parallel => (p.z, self.z0, self.length, self.amplitude.eval(p.x, p.y)),
            Streamlines::Cylindrical { from, to } => {
                let r = hypot(p.x, p.y);
                // θ in [from, from + 2π).
                let theta = from + (atan2(p.y, p.x) - from).rem_euclid(std::f64::consts::TAU);
                (theta, from, to - from, self.amplitude.eval(r, p.z))
            }
        }
    }

    fn place(&self, p: DVec3, s: f64) -> DVec3 {
        match self.streamlines {
            Streamlines::Parallel => DVec3::new(p.x, p.y, s),
            Streamlines::Cylindrical { .. } => {
                let r = hypot(p.x, p.y);
                DVec3::new(r * cos(s), r * sin(s), p.z)
            }
        }
    }
}

impl Deformation for Blendeform {
    fn apply(&self, p: DVec3) -> DVec3 {
        let (s, s0, span, b) = self.coordinates(p);
        let t = (s - s0) / span;
        if b == 0.0 || !(0.0..=1.0).contains(&t) {
            return p;
        }
        self.place(p, s + span * b * self.profile.eval(t).0)
    }

    fn support(&self) -> Option<Aabb> {
        // Parallel streamlines move only the bundle's slab, over the height points' discs.
        match (&self.streamlines, &self.amplitude) {
            (Streamlines::Parallel, Amplitude::Points(p)) => p
                .iter()
                .map(|h| {
                    let r = DVec3::new(h.radius, h.radius, 0.0);
                    let c = DVec3::new(h.center[0], h.center[1], 0.0);
                    Aabb::new(c - r + DVec3::Z * self.z0, c + r + DVec3::Z * (self.z0 + self.length))
                })
                .reduce(|a, b| a.union(&b))
                .or(Some(Aabb::new(DVec3::ZERO, DVec3::ZERO))),
            _ => None,
        }
    }

    /// Along each streamline s ↦ s + span b b_z(t) is increasing when the
    /// amplitude is below d_max: inverted by a bracketed Newton iteration.
    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        self.is_foldover_free().then(|| Box::new(InverseBlendeform(self.clone())) as Box<dyn Deformation>)
    }
}

/// The inverse of a foldover-free blendeforming deformation.
#[derive(Clone, Debug)]
struct InverseBlendeform(Blendeform);

impl Deformation for InverseBlendeform {
    fn apply(&self, q: DVec3) -> DVec3 {
        let f = &self.0;
        // The streamline through q is p's (x, y or r, z are kept); only s moved, within [s0, s0 + span].
        let (s, s0, span, b) = f.coordinates(q);
        if b == 0.0 || !(s0..=s0 + span).contains(&s) {
            return q;
        }
        let root = crate::math::solve::monotone_root(
            |w| {
                let (v, d) = f.profile.eval((w - s0) / span);
                (w + span * b * v - s, 1.0 + b * d)
            },
            s0,
            s0 + span,
            1e-14 * (1.0 + span.abs() + s.abs()),
        );
        f.place(q, root)
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(self.0.clone()))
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
    #[serde(default = "default_range")]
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cloud;
    use proptest::prelude::*;

    fn points(n: usize, seed: f64, total: f64) -> Vec<HeightPoint> {
        let raw: Vec<(f64, f64, f64, f64)> = (0..n)
            .map(|i| {
                let t = i as f64 + seed;
                ((t * 1.7).sin(), (t * 2.3).cos(), (t * 0.9).sin(), 0.2 + 0.5 * (t * 3.1).sin().abs())
            })
            .collect();
        let sum: f64 = raw.iter().map(|r| r.2.abs()).sum();
        raw.into_iter().map(|(x, y, h, r)| HeightPoint { center: [x, y], height: h / sum * total, radius: r }).collect()
    }

    fn min_det(f: &dyn Deformation, samples: &[DVec3]) -> f64 {
        samples.iter().map(|p| f.jacobian(*p).determinant()).fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn the_profiles_bounds_are_their_slopes() {
        for profile in [Profile::Quartic, Profile::Ramped { width: 0.1 }, Profile::Ramped { width: 0.25 }] {
            let steepest = (0..=20000).map(|k| profile.eval(f64::from(k) / 20000.0).1.abs()).fold(0.0, f64::max);
            assert!((1.0 / steepest - profile.d_max()).abs() < 1e-6, "{profile:?}: {}", 1.0 / steepest);
            assert_eq!(profile.eval(0.0).0, 0.0);
            assert!((profile.eval(0.5).0 - 1.0).abs() < 1e-12);
            assert!(profile.eval(1.0).0.abs() < 1e-12);
            // The derivative is the derivative (C¹).
            for k in 1..100 {
                let t = f64::from(k) / 100.0;
                let fd = (profile.eval(t + 1e-7).0 - profile.eval(t - 1e-7).0) / 2e-7;
                assert!((fd - profile.eval(t).1).abs() < 1e-5, "{profile:?} at {t}");
            }
        }
        assert!((Profile::Quartic.d_max() - 0.324_759_526_419_164_4).abs() < 1e-15);
    }

    #[test]
    fn two_parallel_planes_never_meet_below_d_max() {
        // Figure 13: b_xy = (x² − x + y² − y − ½)², scaled to just below d_max.
        let raw = |x: f64, y: f64| (x * x - x + y * y - y - 0.5).powi(2);
        let peak = (0..=100)
            .flat_map(|i| (0..=100).map(move |j| raw(f64::from(i) / 100.0, f64::from(j) / 100.0)))
            .fold(0.0, f64::max);
        for (factor, folds) in [(0.99, false), (2.5, true)] {
            let scale = factor * Profile::Quartic.d_max() / peak;
            let amplitude = Amplitude::Function {
                f: Arc::new(move |x, y| scale * raw(x, y)),
                bound: factor * Profile::Quartic.d_max(),
            };
            let refused =
                Blendeform::new(amplitude.clone(), Profile::Quartic, Streamlines::Parallel, [0.0, 1.0], false);
            assert_eq!(refused.is_err(), folds);
            let f = Blendeform::new(amplitude, Profile::Quartic, Streamlines::Parallel, [0.0, 1.0], true).unwrap();
            let mut crossed = false;
            for i in 0..=40 {
                for j in 0..=40 {
                    let (x, y) = (f64::from(i) / 40.0, f64::from(j) / 40.0);
                    // The planes z = 0.55 and z = 0.65, where b_z falls (b ≥ 0 here).
                    let (low, high) = (f.apply(DVec3::new(x, y, 0.55)), f.apply(DVec3::new(x, y, 0.65)));
                    crossed |= low.z >= high.z;
                }
            }
            assert_eq!(crossed, folds, "factor {factor}");
            let samples: Vec<DVec3> = cloud(4000, DVec3::splat(0.5), 0.5);
            assert_eq!(min_det(&f, &samples) <= 0.0, folds);
            assert_eq!(f.is_foldover_free(), !folds);
        }
    }

    #[test]
    fn height_points_and_control_curves_move_their_streamlines() {
        let pt = HeightPoint { center: [0.2, -0.1], height: 0.2, radius: 0.5 };
        let f =
            Blendeform::new(Amplitude::Points(vec![pt]), Profile::Quartic, Streamlines::Parallel, [-1.0, 1.0], false)
                .unwrap();
        // At the point, the middle of the bundle moves by L · h · b_z(½) = 2 · 0.2.
        let q = f.apply(DVec3::new(0.2, -0.1, 0.0));
        assert!((q - DVec3::new(0.2, -0.1, 0.4)).length() < 1e-12);
        // Beyond the radius, or beyond the bundle, nothing moves.
        assert_eq!(f.apply(DVec3::new(0.8, -0.1, 0.0)), DVec3::new(0.8, -0.1, 0.0));
        assert_eq!(f.apply(DVec3::new(0.2, -0.1, 1.2)), DVec3::new(0.2, -0.1, 1.2));
        // A control curve along x with heights 0 → 0.3 and radii 0.2 → 0.6 (figure 14).
        let curve =
            Curve::new(vec![DVec3::new(-1.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0)], crate::curve::CurveKind::Polyline)
                .unwrap();
        let c = Blendeform::new(
            Amplitude::Curve { curve, heights: vec![0.0, 0.3], radii: vec![0.2, 0.6] },
            Profile::Quartic,
            Streamlines::Parallel,
            [0.0, 1.0],
            false,
        )
        .unwrap();
        for k in 0..=10 {
            let x = -1.0 + 0.2 * f64::from(k);
            let s = (x + 1.0) / 2.0;
            let (h, r) = (0.3 * s, 0.2 + 0.4 * s);
            let on = c.apply(DVec3::new(x, 0.0, 0.5));
            assert!((on.z - 0.5 - h).abs() < 1e-12, "x = {x}");
            let off = DVec3::new(x, 0.5 * r, 0.5);
            assert!((c.apply(off).z - 0.5 - h * mu(0.5)).abs() < 1e-9, "x = {x}");
            assert_eq!(c.apply(DVec3::new(x, 1.01 * r, 0.5)), DVec3::new(x, 1.01 * r, 0.5));
        }
    }

    #[test]
    fn cylindrical_streamlines_bend_along_circles_and_invert() {
        let amplitude = Amplitude::Points(vec![HeightPoint { center: [1.0, 0.0], height: 0.3, radius: 0.6 }]);
        let f = Blendeform::new(
            amplitude,
            Profile::Ramped { width: 0.1 },
            Streamlines::Cylindrical { from: 0.0, to: std::f64::consts::FRAC_PI_2 },
            [0.0, 1.0],
            false,
        )
        .unwrap();
        let inv = f.inverse().unwrap();
        for p in cloud(2000, DVec3::new(0.5, 0.5, 0.0), 0.8) {
            let q = f.apply(p);
            // Radius and height are kept: the point stays on its circle.
            assert!((q.x.hypot(q.y) - p.x.hypot(p.y)).abs() < 1e-12 && q.z == p.z);
            assert!((inv.apply(q) - p).length() < 1e-9, "{p:?}");
        }
        let samples = cloud(3000, DVec3::new(0.5, 0.5, 0.0), 0.8);
        assert!(min_det(&f, &samples) > 0.0);
    }

    #[test]
    fn bad_parameters_are_refused() {
        let one = |h: f64, r: f64| Amplitude::Points(vec![HeightPoint { center: [0.0, 0.0], height: h, radius: r }]);
        let err = |a: Amplitude, p: Profile| {
            Blendeform::new(a, p, Streamlines::Parallel, [0.0, 1.0], false).unwrap_err().field().to_string()
        };
        assert_eq!(err(one(0.4, 1.0), Profile::Quartic), "amplitude");
        assert!(Blendeform::new(
            one(0.4, 1.0),
            Profile::Ramped { width: 0.05 },
            Streamlines::Parallel,
            [0.0, 1.0],
            false
        )
        .is_ok());
        assert_eq!(err(one(0.1, 0.0), Profile::Quartic), "points[0].radius");
        assert_eq!(err(one(0.1, 1.0), Profile::Ramped { width: 0.3 }), "width");
        assert!(Blendeform::new(one(0.1, 1.0), Profile::Quartic, Streamlines::Parallel, [1.0, 0.0], false).is_err());
    }

    proptest! {
        /// Random sums of height points bounded by d_max never fold (det J > 0 everywhere sampled) and invert.
        #[test]
        fn bounded_amplitudes_never_fold(seed in 0.0f64..100.0, n in 1usize..6, fraction in 0.05f64..0.999) {
            let f = Blendeform::new(
                Amplitude::Points(points(n, seed, fraction * Profile::Quartic.d_max())),
                Profile::Quartic,
                Streamlines::Parallel,
                [0.0, 1.0],
                false,
            ).unwrap();
            let samples = cloud(1500, DVec3::new(0.0, 0.0, 0.5), 1.0);
            prop_assert!(min_det(&f, &samples) > 0.0);
            let inv = f.inverse().unwrap();
            for p in samples.iter().take(200) {
                prop_assert!((inv.apply(f.apply(*p)) - *p).length() < 1e-9);
            }
        }
    }
}
