//! Axial deformation (survey §2.2.2, eq. 15–17; Lazarus, Coquillart and
//! Jancène 1994): a reference axis, curved or not, and its deformed copy.
//!
//! A point p is attached to the reference curve R at u = the parameter of its
//! closest point (best of samples on every segment whose hull is near enough,
//! refined by Newton's iteration; see [`Curve::closest_within`]), by its
//! coordinates in R's frame there: p = R(u) + a t_R + b n_R + c b_R. It goes
//! to D(u) + a t_D + b n_D + c b_D on the deformed curve D (same number of
//! points, so the same parameter). With a radius of influence r, the motion
//! fades with the distance to R by the falloff μ of eq. 46, and space farther
//! than r stays.
//!
//! **Frames** are propagated along each curve from a frame at u = 0, over 32
//! steps per segment, and between steps the normal is blended from both ends'
//! frames turned onto the exact tangent, so that frames are continuous in u:
//!
//! * [`FrameMethod::DoubleReflection`] (default): Wang et al.'s rotation
//!   minimising frame by two reflections, fourth-order accurate;
//! * [`FrameMethod::Rotation`]: eq. 15–17, the rotation about t_i × t_{i+1} by
//!   the angle between them applied to the previous normal. The survey's text
//!   is garbled twice and is corrected here: the new normal is R n(u_i) (not
//!   R t(u_i)) and the binormal t(u_{i+1}) × n(u_{i+1}) (not t(u_i) × n(u_i));
//!   and the matrix of eq. 15 as printed is the *transpose* of the rotation
//!   taking t(u_i) to t(u_{i+1}) (its off-diagonal signs are those of row
//!   vectors), checked in a test;
//! * [`FrameMethod::Frenet`]: the Frenet frame, whose normal is the curvature
//!   direction — it flips at inflection points and is undefined on straight
//!   parts (there the previous normal is kept), which is why the survey
//!   propagates frames instead. Offered for comparison.
//!
//! The reference frame at u = 0 has the normal `normal` (default: e_z, or e_x
//! when the tangent is near e_z, made orthogonal to the tangent); the deformed
//! one `deformed_normal`, by default the reference normal turned by the rotation
//! that best fits the two control polygons (Kabsch), so that rigid motions of
//! the axis are reproduced; for a straight polygon, by the
//! smallest rotation taking the reference's first tangent to the deformed one.

use crate::curve::Curve;
use crate::error::finite3;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::mu;
use crate::math::real::atan2;
use crate::spec::{sampled, CurveName};
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Propagation steps per curve segment.
const STEPS: usize = 32;

/// How frames are carried along a curve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrameMethod {
    /// Rotation minimising, by double reflection.
    #[default]
    DoubleReflection,
    /// Eq. 15–17, corrected.
    Rotation,
    /// Frenet frames (they flip at inflections).
    Frenet,
}

/// Unit tangents and normals sampled along a curve.
#[derive(Clone, Debug, PartialEq)]
struct Frames {
    /// At u = k / STEPS.
    normals: Vec<DVec3>,
    tangents: Vec<DVec3>,
}

/// v turned by the smallest rotation taking the unit vector a to b, without
/// trigonometry: v c + k × v + k (k·v)/(1 + c), k = a × b, c = a·b.
fn rotate_onto(a: DVec3, b: DVec3, v: DVec3) -> DVec3 {
    let c = a.dot(b);
    if c <= -1.0 + 1e-12 {
        return minimal_rotation(a, b) * v;
    }
    let k = a.cross(b);
    v * c + k.cross(v) + k * (k.dot(v) / (1.0 + c))
}

/// The rotation of eq. 15–17 taking the unit vector `a` to `b` (Rodrigues,
/// about a × b); the identity when they are parallel.
#[must_use]
pub fn minimal_rotation(a: DVec3, b: DVec3) -> DMat3 {
    let axis = a.cross(b);
    let s = axis.length();
    let c = a.dot(b).clamp(-1.0, 1.0);
    if s < 1e-15 {
        return DMat3::IDENTITY;
    }
    crate::math::rotation::about_axis(axis / s, atan2(s, c))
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

/// Eq. 15 exactly as printed, for the test that shows it is the transpose.
#[cfg(test)]
fn eq15_as_printed(t0: DVec3, t1: DVec3) -> DMat3 {
    let a = t0.cross(t1).normalize();
    let theta = t0.dot(t1);
    let alpha = 1.0 - theta;
    let beta = (1.0 - theta * theta).sqrt();
    let (axx, ayy, azz) = (alpha * a.x * a.x, alpha * a.y * a.y, alpha * a.z * a.z);
    let (axy, ayz, azx) = (alpha * a.x * a.y, alpha * a.y * a.z, alpha * a.z * a.x);
    let (bx, by, bz) = (beta * a.x, beta * a.y, beta * a.z);
    // Rows of eq. 15.
    DMat3::from_cols_array_2d(&[
        [axx + theta, axy + bz, azx - by],
        [axy - bz, ayy + theta, ayz + bx],
        [azx + by, ayz - bx, azz + theta],
    ])
    .transpose()
}

impl Frames {
    fn new(curve: &Curve, n0: DVec3, method: FrameMethod) -> Self {
        let total = (curve.points().len() - 1) * STEPS;
        let mut normals = Vec::with_capacity(total + 1);
        let mut tangents = Vec::with_capacity(total + 1);
        let (x0, t0) = curve.eval(0.0);
        let mut n = (n0 - t0.normalize_or_zero() * n0.dot(t0.normalize_or_zero())).normalize_or(DVec3::X);
        let (mut x, mut t) = (x0, t0.normalize_or(DVec3::Z));
        normals.push(n);
        tangents.push(t);
        for k in 1..=total {
            let u = k as f64 / STEPS as f64;
            let (x1, d1) = curve.eval(u);
            let t1 = d1.normalize_or(t);
            n = match method {
                FrameMethod::DoubleReflection => {
                    // Reflect by the plane bisecting x and x1, then by the one bisecting the reflected tangent and t1.
                    let v1 = x1 - x;
                    let c1 = v1.length_squared();
                    if c1 < 1e-300 {
                        minimal_rotation(t, t1) * n
                    } else {
                        let nl = n - v1 * (2.0 / c1 * v1.dot(n));
                        let tl = t - v1 * (2.0 / c1 * v1.dot(t));
                        let v2 = t1 - tl;
                        let c2 = v2.length_squared();
                        if c2 < 1e-300 {
                            nl
                        } else {
                            nl - v2 * (2.0 / c2 * v2.dot(nl))
                        }
                    }
                }
                FrameMethod::Rotation => minimal_rotation(t, t1) * n,
                FrameMethod::Frenet => {
                    // The curvature direction: C″ made orthogonal to C′ (C″ by a central difference).
                    let h = 1e-5;
                    let dd = (curve.eval((u + h).min(curve.end())).1 - curve.eval((u - h).max(0.0)).1) / (2.0 * h);
                    let k = dd - t1 * dd.dot(t1);
                    if k.length() > 1e-9 * dd.length().max(1.0) {
                        k.normalize()
                    } else {
                        minimal_rotation(t, t1) * n
                    }
                }
            };
            n = (n - t1 * n.dot(t1)).normalize_or(n);
            normals.push(n);
            tangents.push(t1);
            (x, t) = (x1, t1);
        }
        Self { normals, tangents }
    }

    /// The orthonormal frame (t, n, b) at u: both neighbouring samples'
    /// normals turned onto the exact tangent, blended, made orthogonal.
    fn at(&self, curve: &Curve, u: f64) -> DMat3 {
        let (_, d) = curve.eval(u);
        let t = d.normalize_or(DVec3::Z);
        let x = (u.clamp(0.0, curve.end()) * STEPS as f64).min((self.normals.len() - 1) as f64);
        let k = (x.floor() as usize).min(self.normals.len() - 2);
        let s = x - k as f64;
        let turn = |j: usize| rotate_onto(self.tangents[j], t, self.normals[j]);
        let n = turn(k) * (1.0 - s) + turn(k + 1) * s;
        let n = (n - t * n.dot(t)).normalize_or(t.any_orthonormal_vector());
        DMat3::from_cols(t, n, t.cross(n))
    }
}

/// A validated axial deformation.
#[derive(Clone, Debug, PartialEq)]
pub struct Axial {
    reference: Curve,
    deformed: Curve,
    reference_frames: Frames,
    deformed_frames: Frames,
    radius: Option<f64>,
    support: Option<Aabb>,
}

impl Axial {
    /// The deformation of space along `reference` into `deformed`.
    ///
    /// # Errors
    /// Curves with different numbers of points (`deformed`), a radius ≤ 0,
    /// non-finite or zero normals (`normal`, `deformed_normal`).
    pub fn new(
        reference: Curve,
        deformed: Curve,
        method: FrameMethod,
        normal: Option<DVec3>,
        deformed_normal: Option<DVec3>,
        radius: Option<f64>,
    ) -> Result<Self, ParamError> {
        reference.check_same_parameter(&deformed, "deformed", "deformed curve")?;
        if let Some(r) = radius {
            crate::error::positive("radius", r)?;
        }
        let t_r = reference.eval(0.0).1.normalize_or(DVec3::Z);
        let n_r = match normal {
            Some(n) => crate::error::direction("normal", n.to_array())?,
            None if t_r.z.abs() < 0.9 => DVec3::Z,
            None => DVec3::X,
        };
        if n_r.cross(t_r).length() < 1e-9 {
            return Err(ParamError::invalid("normal", "is parallel to the reference curve's first tangent"));
        }
        let t_d = deformed.eval(0.0).1.normalize_or(DVec3::Z);
        let n_d = match deformed_normal {
            Some(n) => crate::error::direction("deformed_normal", n.to_array())?,
            None => {
                // The rotation that best fits the control polygons, so that a rigid motion of the
                // axis moves space rigidly; the minimal rotation of the tangents where the polygon
                // is straight (the turn about it is then not determined by the points).
                let fit = crate::math::rotation::best_fit(reference.points(), deformed.points())
                    .map(|r| r * n_r)
                    .map(|n| n - t_d * n.dot(t_d))
                    .filter(|n| n.length() > 1e-6);
                match fit {
                    Some(n) => n.normalize(),
                    None => minimal_rotation(t_r, t_d) * (n_r - t_r * n_r.dot(t_r)).normalize(),
                }
            }
        };
        if n_d.cross(t_d).length() < 1e-9 {
            return Err(ParamError::invalid("deformed_normal", "is parallel to the deformed curve's first tangent"));
        }
        let reference_frames = Frames::new(&reference, n_r, method);
        let deformed_frames = Frames::new(&deformed, n_d, method);
        let support = radius.map(|r| reference.bounds(r));
        Ok(Self { reference, deformed, reference_frames, deformed_frames, radius, support })
    }

    /// The reference frame (columns t, n, b) at the parameter u.
    #[must_use]
    pub fn reference_frame(&self, u: f64) -> DMat3 {
        self.reference_frames.at(&self.reference, u)
    }

    /// The deformed frame at u.
    #[must_use]
    pub fn deformed_frame(&self, u: f64) -> DMat3 {
        self.deformed_frames.at(&self.deformed, u)
    }
}

impl Deformation for Axial {
    fn apply(&self, p: DVec3) -> DVec3 {
        if self.support.is_some_and(|s| !s.contains(p)) {
            return p;
        }
        let Some((u, d)) = self.reference.closest_within(p, self.radius.unwrap_or(f64::INFINITY)) else {
            return p;
        };
        let f = self.radius.map_or(1.0, |r| mu(d / r));
        if f == 0.0 {
            return p;
        }
        let local = self.reference_frame(u).transpose() * (p - self.reference.eval(u).0);
        let moved = self.deformed.eval(u).0 + self.deformed_frame(u) * local;
        p + (moved - p) * f
    }

    fn support(&self) -> Option<Aabb> {
        self.support
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::CurveKind;
    use crate::math::rotation::about_axis;
    use crate::testing::cloud;

    fn s_curve(kind: CurveKind) -> Curve {
        // An S in the xz-plane with an inflection at its middle.
        let pts = (0..7)
            .map(|k| {
                let z = f64::from(k) / 6.0 * 2.0 - 1.0;
                DVec3::new(0.4 * (std::f64::consts::PI * z).sin(), 0.0, z)
            })
            .collect();
        Curve::new(pts, kind).unwrap()
    }

    #[test]
    fn an_unmoved_axis_is_the_identity() {
        for kind in [CurveKind::CatmullRom, CurveKind::BSpline, CurveKind::Bezier, CurveKind::Polyline] {
            for method in [FrameMethod::DoubleReflection, FrameMethod::Rotation] {
                let c = s_curve(kind);
                let f = Axial::new(c.clone(), c, method, None, None, None).unwrap();
                for p in cloud(400, DVec3::ZERO, 1.2) {
                    assert!((f.apply(p) - p).length() < 1e-9, "{kind:?} {method:?} {p:?}");
                }
            }
        }
    }

    #[test]
    fn a_rigid_motion_of_the_axis_moves_points_rigidly() {
        let r = about_axis(DVec3::new(0.3, 1.0, -0.4).normalize(), 1.1);
        let t = DVec3::new(0.5, -0.2, 1.0);
        for kind in [CurveKind::CatmullRom, CurveKind::BSpline, CurveKind::Bezier] {
            let c = s_curve(kind);
            let moved = Curve::new(c.points().iter().map(|p| r * *p + t).collect(), kind).unwrap();
            // The deformed first normal is the reference one carried by the motion.
            let n0 = DVec3::Y;
            let f = Axial::new(c, moved, FrameMethod::DoubleReflection, Some(n0), Some(r * n0), None).unwrap();
            for p in cloud(400, DVec3::ZERO, 0.6) {
                assert!((f.apply(p) - (r * p + t)).length() < 1e-9, "{kind:?} {p:?}");
            }
            // With the default normals too: the deformed one comes from the polygons' best-fit rotation.
            let c = s_curve(kind);
            let moved = Curve::new(c.points().iter().map(|p| r * *p + t).collect(), kind).unwrap();
            let f = Axial::new(c, moved, FrameMethod::DoubleReflection, None, None, None).unwrap();
            for p in cloud(400, DVec3::ZERO, 0.6) {
                assert!((f.apply(p) - (r * p + t)).length() < 1e-9, "default frame, {kind:?} {p:?}");
            }
        }
    }

    #[test]
    fn propagated_frames_never_flip_at_inflections_and_frenet_frames_do() {
        let c = s_curve(CurveKind::CatmullRom);
        let rmf = Frames::new(&c, DVec3::Y, FrameMethod::DoubleReflection);
        let rot = Frames::new(&c, DVec3::Y, FrameMethod::Rotation);
        let frenet = Frames::new(&c, DVec3::Y, FrameMethod::Frenet);
        // The curve is planar (xz): a rotation minimising normal started at e_y stays e_y.
        let worst = |f: &Frames| {
            (0..=600).map(|k| f.at(&c, f64::from(k) / 100.0).col(1).dot(DVec3::Y)).fold(f64::INFINITY, f64::min)
        };
        assert!(worst(&rmf) > 1.0 - 1e-9 && worst(&rot) > 1.0 - 1e-9);
        // Frenet's normal lies in the curve's plane and turns over at the inflection (u = 3).
        let (a, b) = (frenet.at(&c, 2.5).col(1), frenet.at(&c, 3.5).col(1));
        assert!(a.dot(b) < -0.5, "{a:?} {b:?}");
        // On a twisted space curve the double reflection keeps the frame continuous and smooth.
        let helix: Vec<DVec3> = (0..12)
            .map(|k| DVec3::new((f64::from(k) * 0.6).cos(), (f64::from(k) * 0.6).sin(), 0.2 * f64::from(k)))
            .collect();
        let h = Curve::new(helix, CurveKind::CatmullRom).unwrap();
        let f = Frames::new(&h, DVec3::Z, FrameMethod::DoubleReflection);
        for k in 0..1100 {
            let (u, v) = (f64::from(k) / 100.0, f64::from(k) / 100.0 + 1e-6);
            let (a, b) = (f.at(&h, u), f.at(&h, v));
            assert!((a.col(1) - b.col(1)).length() < 1e-4, "jump at {u}");
        }
    }

    #[test]
    fn rotate_onto_is_the_minimal_rotation() {
        for k in 0..50 {
            let f = f64::from(k);
            let a = DVec3::new((f * 1.3).sin(), (f * 0.7).cos(), (f * 2.9).sin()).normalize();
            let b = DVec3::new((f * 0.4).cos(), (f * 1.1).sin(), (f * 0.3).cos()).normalize();
            let v = DVec3::new(0.3, -0.7, 0.2);
            assert!((rotate_onto(a, b, v) - minimal_rotation(a, b) * v).length() < 1e-12);
        }
    }

    #[test]
    fn eq_15_as_printed_is_the_transpose_of_the_rotation() {
        let t0 = DVec3::new(0.2, 0.3, 0.9).normalize();
        let t1 = DVec3::new(-0.5, 0.4, 0.7).normalize();
        let printed = eq15_as_printed(t0, t1);
        assert!((printed.transpose() * t0 - t1).length() < 1e-12);
        assert!((printed * t0 - t1).length() > 1e-2);
        assert!((minimal_rotation(t0, t1) - printed.transpose()).abs().to_cols_array().iter().all(|x| *x < 1e-12));
    }

    #[test]
    fn a_radius_fades_the_motion_and_keeps_space_beyond() {
        let c = s_curve(CurveKind::CatmullRom);
        let up = Curve::new(c.points().iter().map(|p| *p + DVec3::X * 0.3).collect(), CurveKind::CatmullRom).unwrap();
        let f = Axial::new(c.clone(), up, FrameMethod::DoubleReflection, None, None, Some(0.5)).unwrap();
        for p in cloud(2000, DVec3::ZERO, 1.5) {
            let u = c.closest(p);
            let d = (c.eval(u).0 - p).length();
            let q = f.apply(p);
            if d >= 0.5 {
                assert_eq!(q, p);
            } else if d < 1e-3 {
                assert!((q - p - DVec3::X * 0.3).length() < 1e-3);
            }
            crate::testing::check_identity_outside(&f, p).unwrap();
        }
    }

    #[test]
    fn bad_axes_are_refused() {
        let c = s_curve(CurveKind::CatmullRom);
        let short = Curve::new(vec![DVec3::ZERO, DVec3::Z], CurveKind::Polyline).unwrap();
        assert_eq!(
            Axial::new(c.clone(), short, FrameMethod::Rotation, None, None, None).unwrap_err().field(),
            "deformed"
        );
        assert_eq!(
            Axial::new(c.clone(), c.clone(), FrameMethod::Rotation, None, None, Some(0.0)).unwrap_err().field(),
            "radius"
        );
        let t0 = c.eval(0.0).1.normalize();
        assert_eq!(
            Axial::new(c.clone(), c, FrameMethod::Rotation, Some(t0), None, None).unwrap_err().field(),
            "normal"
        );
    }
}
