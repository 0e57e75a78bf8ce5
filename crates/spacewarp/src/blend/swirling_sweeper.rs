//! The swirling-sweeper: a pull of h to h + t that preserves volume (survey
//! §2.5.7, eq. 65–71, figures 32–33; Angelidis, Cani, Wyvill, King 2004).
//!
//! n swirls (default 8) sit on the circle of radius r about h in the plane
//! perpendicular to t, with unit tangent axes v_i = t̂ × e_i (e_i the radial
//! direction of swirl i), angles θ_i = 2‖t‖/(n r s) and radii of influence
//! λ_i = 2r. The circle advances by t/s at each of s = max(1, ⌈4‖t‖/r⌉) steps
//! (eq. 67). Two ways to apply the swirls of a step:
//!
//! * `summed` (eq. 65): exp(Σ_i φ_i(p) log R_i)·p, the logs (n_i, m_i) =
//!   (θ v_i, c_i × θ v_i) of eq. 68–69 summed and exponentiated in closed form
//!   (eq. 70–71). Each swirl preserves volume, their weighted sum only nearly:
//!   the survey reports 99.993% to 103.6% of the initial volume on its models.
//! * `split` (the default): the swirls applied one after the other, with half
//!   their angle in the order 0 … n−1 and again in the order n−1 … 0 (a
//!   symmetrised splitting of the same flow). Every factor is a swirl, whose
//!   Jacobian has determinant 1 exactly (its weight is constant on its orbits), so
//!   the composition preserves volume exactly as a map of space; what drift
//!   remains on a mesh comes from its flat triangles.
//!
//! With θ_i as above, each swirl moves the centre of its ring by r θ_i μ(1/2) =
//! θ_i r/2, so the ring moves h by ‖t‖/s per step (eq. 66). For `summed` this is
//! exact: at the centre the axes v_i cancel and the summed log is the translation
//! t/s. The split steps follow the flow of the summed velocity field (which is
//! divergence-free), along which h leaves the ring's plane; their ring sits at the
//! middle of the step, so that the weights' change cancels to first order, and h
//! lands on h + t within 1% of ‖t‖ (tested). The summed steps are only first-order
//! volume-preserving: locally they compress and dilate space by a few per cent
//! per step (det J of one step ranges over about 0.98–1.02 for ‖t‖/s = r/4).
//!
//! ```
//! use spacewarp::{Deformation, blend::{SwirlingSweeper, SwirlMethod}};
//! use glam::DVec3;
//! let h = DVec3::new(0.0, 0.0, 1.0);
//! let t = DVec3::new(0.0, 0.0, 0.5);
//! let f = SwirlingSweeper::new(h, t, 0.5, 8, SwirlMethod::Split, None)?;
//! assert!((f.apply(h) - (h + t)).length() < 0.01 * 0.5);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::{direction, finite, finite3, positive};
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::mu;
use crate::math::real::{cos, sin};
use crate::math::screw::AffineLog;
use crate::math::swirl::Swirl;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How the swirls of one step are combined.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SwirlMethod {
    /// Eq. 65: the weighted logs summed, then exponentiated; nearly volume-preserving.
    Summed,
    /// The swirls one after another, symmetrised; exactly volume-preserving.
    #[default]
    Split,
}

/// The most swirls per ring.
pub const MAX_SWIRLS: u32 = 64;

/// One ring of swirls: step k of a swirling-sweeper.
#[derive(Clone, Debug)]
pub struct SwirlRing {
    swirls: Vec<Swirl>,
    /// (c_i, n_i = θ v_i) for the summed method.
    logs: Vec<(DVec3, DVec3)>,
    lambda: f64,
    method: SwirlMethod,
    support: Aabb,
}

impl SwirlRing {
    /// The split method swirl by swirl over blocks of points inside the ring's
    /// box, so that the points' independent chains of 2n swirls overlap in the
    /// processor; normals too when given (same length as the points).
    fn split_blocks(&self, points: &mut [DVec3], mut normals: Option<&mut [DVec3]>) {
        const LANES: usize = 8;
        let mut idx = [0usize; LANES];
        let mut count = 0;
        let with_normals = normals.is_some();
        let flush = |idx: &[usize], points: &mut [DVec3], normals: &mut Option<&mut [DVec3]>| {
            let mut q = [DVec3::ZERO; LANES];
            let mut m = [DVec3::ZERO; LANES];
            for (k, &i) in idx.iter().enumerate() {
                q[k] = points[i];
                if let Some(n) = normals.as_deref() {
                    m[k] = n[i];
                }
            }
            for s in self.swirls.iter().chain(self.swirls.iter().rev()) {
                if with_normals {
                    for k in 0..idx.len() {
                        (q[k], m[k]) = s.apply_cotangent(q[k], m[k]);
                    }
                } else {
                    for qk in q.iter_mut().take(idx.len()) {
                        *qk = s.apply(*qk);
                    }
                }
            }
            for (k, &i) in idx.iter().enumerate() {
                points[i] = q[k];
                if let Some(n) = normals.as_deref_mut() {
                    n[i] = m[k].try_normalize().unwrap_or(n[i]);
                }
            }
        };
        for i in 0..points.len() {
            if self.support.contains(points[i]) {
                idx[count] = i;
                count += 1;
                if count == LANES {
                    flush(&idx, points, &mut normals);
                    count = 0;
                }
            }
        }
        flush(&idx[..count], points, &mut normals);
    }
}

impl Deformation for SwirlRing {
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.contains(p) {
            return p;
        }
        match self.method {
            SwirlMethod::Summed => {
                // Eq. 65 with eq. 68–69: M = Σ φ_i (n_i, c_i × n_i).
                let mut omega = DVec3::ZERO;
                let mut b = DVec3::ZERO;
                for (c, n) in &self.logs {
                    let w = mu((p - *c).length() / self.lambda);
                    if w != 0.0 {
                        omega += w * *n;
                        b += w * c.cross(*n);
                    }
                }
                AffineLog { omega, delta: DVec3::ZERO, b }.exp_apply(p)
            }
            SwirlMethod::Split => {
                let q = self.swirls.iter().fold(p, |q, s| s.apply(q));
                self.swirls.iter().rev().fold(q, |q, s| s.apply(q))
            }
        }
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        match self.method {
            SwirlMethod::Summed => crate::central_difference(&|q| self.apply(q), p),
            SwirlMethod::Split => {
                let mut q = p;
                let mut j = DMat3::IDENTITY;
                for s in self.swirls.iter().chain(self.swirls.iter().rev()) {
                    j = s.jacobian(q) * j;
                    q = s.apply(q);
                }
                j
            }
        }
    }

    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        if !self.support.contains(p) {
            return (p, n);
        }
        match self.method {
            SwirlMethod::Summed => (self.apply(p), crate::deform_normal(self.jacobian(p), n)),
            SwirlMethod::Split => {
                let (q, m) = self
                    .swirls
                    .iter()
                    .chain(self.swirls.iter().rev())
                    .fold((p, n), |(q, m), s| s.apply_cotangent(q, m));
                (q, m.try_normalize().unwrap_or(n))
            }
        }
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        if self.method == SwirlMethod::Summed {
            for p in points.iter_mut() {
                *p = self.apply(*p);
            }
            return;
        }
        self.split_blocks(points, None);
    }

    fn apply_chunk_with_normals(&self, points: &mut [DVec3], normals: &mut [DVec3]) {
        if self.method == SwirlMethod::Summed {
            for (p, n) in points.iter_mut().zip(normals.iter_mut()) {
                (*p, *n) = self.apply_with_normal(*p, *n);
            }
            return;
        }
        self.split_blocks(points, Some(normals));
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support)
    }
}

/// A validated swirling-sweeper: its rings of swirls, one per step.
pub type SwirlingSweeper = crate::combine::Steps<SwirlRing>;

impl SwirlingSweeper {
    /// The pull of `h` by `t` with `n` swirls on a circle of radius `r`, in
    /// `steps` steps (eq. 67's s when `None`).
    ///
    /// # Errors
    /// Values that are not finite, r ≤ 0, n outside 1 … 64, or zero steps.
    pub fn new(
        h: DVec3,
        t: DVec3,
        r: f64,
        n: u32,
        method: SwirlMethod,
        steps: Option<usize>,
    ) -> Result<Self, ParamError> {
        if !h.is_finite() {
            return Err(ParamError::invalid("from", "must be finite"));
        }
        if !t.is_finite() {
            return Err(ParamError::invalid("translate", "must be finite"));
        }
        crate::error::positive("radius", r)?;
        if n == 0 || n > MAX_SWIRLS {
            return Err(ParamError::out_of_range("swirls", f64::from(n), format!("1 to {MAX_SWIRLS}")));
        }
        let len = t.length();
        // Eq. 67.
        let auto = ((4.0 * len / r).ceil() as usize).max(1);
        let s = match steps {
            None => auto,
            Some(0) => return Err(ParamError::out_of_range("steps", 0.0, "at least 1")),
            Some(k) if k > crate::blend::sweeper::MAX_STEPS => {
                return Err(ParamError::out_of_range("steps", k as f64, "at most 100000"))
            }
            Some(k) => k,
        };
        if auto > crate::blend::sweeper::MAX_STEPS {
            return Err(ParamError::out_of_range("translate", len, "the pull is too long for the radius"));
        }
        if len == 0.0 {
            return Ok(Self::from_parts(Vec::new(), ()));
        }
        let dir = t / len;
        let (e1, e2) = dir.any_orthonormal_pair();
        let lambda = 2.0 * r;
        // Eq. 66, per step.
        let theta = 2.0 * len / (f64::from(n) * r * s as f64);
        let half = match method {
            SwirlMethod::Summed => 1.0,
            SwirlMethod::Split => 0.5,
        };
        let mut rings = Vec::with_capacity(s);
        for k in 0..s {
            // The summed step freezes the weights at the point, so its ring sits at
            // the point's start of step; the split step follows the flow, so its
            // ring sits at the middle of the step (the midpoint rule).
            let at = match method {
                SwirlMethod::Summed => k as f64,
                SwirlMethod::Split => k as f64 + 0.5,
            };
            let hk = h + t * (at / s as f64);
            let mut swirls = Vec::with_capacity(n as usize);
            let mut logs = Vec::with_capacity(n as usize);
            for i in 0..n {
                let a = std::f64::consts::TAU * f64::from(i) / f64::from(n);
                let radial = e1 * cos(a) + e2 * sin(a);
                let c = hk + r * radial;
                let v = dir.cross(radial);
                swirls.push(Swirl::new(c, v, theta * half, lambda)?);
                logs.push((c, theta * v));
            }
            let support = Aabb::cube(hk, r + lambda);
            rings.push(SwirlRing { swirls, logs, lambda, method, support });
        }
        Ok(Self::from_parts(rings, ()))
    }
}

/// Parameters of `kind = "swirl"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SwirlSpec {
    /// The centre c.
    pub center: [f64; 3],
    /// The rotation axis v through c (non-zero).
    pub axis: [f64; 3],
    /// The rotation at the centre, in degrees.
    pub angle_deg: f64,
    /// The radius of influence λ (> 0).
    pub lambda: f64,
}

fn default_swirls() -> u32 {
    8
}

/// Parameters of `kind = "swirling_sweeper"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SwirlingSweeperSpec {
    /// The point h that is pulled.
    pub from: [f64; 3],
    /// The translation t: h goes to h + t.
    pub translate: [f64; 3],
    /// The radius r of the circle of swirls (> 0); their influence reaches 3r from h.
    pub radius: f64,
    /// Number of swirls n on the circle (1–64, default 8).
    #[serde(default = "default_swirls")]
    pub swirls: u32,
    /// "split" (default: exactly volume-preserving) or "summed" (eq. 65).
    #[serde(default)]
    pub method: SwirlMethod,
    /// Force the number of steps (default: eq. 67, max(1, ⌈4‖t‖/r⌉)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
}

impl KindSpec for SwirlSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(Swirl::new(
            finite3("center", self.center)?,
            direction("axis", self.axis)?,
            finite("angle_deg", self.angle_deg)?.to_radians(),
            positive("lambda", self.lambda)?,
        )?))
    }
    fn handles(&self) -> Vec<Handle> {
        let c = DVec3::from_array(self.center);
        let n = DVec3::from_array(self.axis).normalize_or_zero() * self.lambda;
        vec![
            Handle::new(Role::Anchor, Shape::Ball { center: c, radius: self.lambda }, "lambda"),
            Handle::new(Role::Anchor, Shape::Polyline(vec![c - n, c + n]), "axis"),
        ]
    }
}

impl KindSpec for SwirlingSweeperSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(SwirlingSweeper::new(
            finite3("from", self.from)?,
            finite3("translate", self.translate)?,
            self.radius,
            self.swirls,
            self.method,
            self.steps,
        )?))
    }
    fn handles(&self) -> Vec<Handle> {
        let (h, t) = (DVec3::from_array(self.from), DVec3::from_array(self.translate));
        let normal = t.normalize_or(DVec3::Z);
        vec![
            Handle::new(Role::Anchor, Shape::Circle { center: h, normal, radius: self.radius }, "radius"),
            Handle::new(Role::Anchor, Shape::Arrow { from: h, to: h + t }, "translate"),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn h_lands_on_h_plus_t_within_one_percent(tx in -1.0f64..1.0, ty in -1.0f64..1.0, tz in -1.0f64..1.0,
                                                  r in 0.2f64..1.0, scale in 0.1f64..2.5, summed: bool) {
            let dir = DVec3::new(tx, ty, tz);
            prop_assume!(dir.length() > 0.1);
            let t = dir.normalize() * scale * r;
            let h = DVec3::new(0.3, -0.1, 0.2);
            let method = if summed { SwirlMethod::Summed } else { SwirlMethod::Split };
            let f = SwirlingSweeper::new(h, t, r, 8, method, None).unwrap();
            let err = (f.apply(h) - (h + t)).length();
            prop_assert!(err < 0.01 * t.length(), "error {} for |t| = {}", err, t.length());
        }

        #[test]
        fn split_preserves_volume_exactly(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.5) {
            let f = SwirlingSweeper::new(DVec3::ZERO, DVec3::new(0.2, 0.1, 1.0), 0.5, 8, SwirlMethod::Split, None).unwrap();
            let p = DVec3::new(x, y, z);
            prop_assert!((f.jacobian(p).determinant() - 1.0).abs() < 1e-9);
            check_jacobian(&f, p, 1e-5).map_err(TestCaseError::fail)?;
            check_identity_outside(&f, p * 4.0).map_err(TestCaseError::fail)?;
        }
    }

    #[test]
    fn batches_with_normals_agree_with_single_points() {
        for method in [SwirlMethod::Split, SwirlMethod::Summed] {
            let f = SwirlingSweeper::new(DVec3::ZERO, DVec3::new(0.1, 0.0, 0.6), 0.4, 8, method, None).unwrap();
            let pts = cloud(3000, DVec3::ZERO, 1.0);
            check_batch(&f, &pts, 1e-14).unwrap();
            let normals: Vec<DVec3> = pts.iter().map(|p| (*p + DVec3::X).normalize()).collect();
            let (mut bp, mut bn) = (pts.clone(), normals.clone());
            f.apply_slice_with_normals(&mut bp, &mut bn).unwrap();
            for i in 0..pts.len() {
                let (p, n) = f.apply_with_normal(pts[i], normals[i]);
                assert!((p - bp[i]).length() < 1e-14 && (n - bn[i]).length() < 1e-12, "{i}");
            }
        }
    }

    #[test]
    fn summed_is_close_to_but_not_exactly_volume_preserving() {
        let f =
            SwirlingSweeper::new(DVec3::ZERO, DVec3::new(0.0, 0.0, 1.0), 0.5, 8, SwirlMethod::Summed, None).unwrap();
        let mut worst: f64 = 0.0;
        for p in cloud(500, DVec3::new(0.0, 0.0, 0.5), 0.5) {
            let det = f.jacobian(p).determinant();
            assert!(det > 0.0);
            worst = worst.max((det - 1.0).abs());
        }
        // Locally the frozen weights compress and dilate space by up to tens of per cent.
        assert!(worst > 1e-6 && worst < 1.0, "{worst}");
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let h = DVec3::ZERO;
        assert!(SwirlingSweeper::new(h, DVec3::Z, 0.0, 8, SwirlMethod::Split, None).is_err());
        assert!(SwirlingSweeper::new(h, DVec3::Z, 1.0, 0, SwirlMethod::Split, None).is_err());
        assert!(SwirlingSweeper::new(h, DVec3::NAN, 1.0, 8, SwirlMethod::Split, None).is_err());
        assert!(SwirlingSweeper::new(h, DVec3::Z, 1.0, 8, SwirlMethod::Split, Some(0)).is_err());
        assert_eq!(
            SwirlingSweeper::new(h, DVec3::ZERO, 1.0, 8, SwirlMethod::Split, None).unwrap().apply(DVec3::ONE),
            DVec3::ONE
        );
    }
}
