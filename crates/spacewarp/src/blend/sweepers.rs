//! Simultaneous sweepers: several tools blended smoothly (survey §2.5.6, eq. 59–62).
//!
//! At step k every tool j has its field carried along with its own motion,
//! φ_j^k(p) = φ_j(exp(−(k/s) log M_j)·p), and the step is
//!
//! f_k(p) = exp(Σ_i ψ_i(p) log M_i / s)·p,  ψ_i = (1 − Π_j(1 − φ_j^k)) / (Σ_j φ_j^k) · φ_i^k
//!
//! (eq. 60–61; the identity where Σφ = 0): the weights are normalised where
//! tools overlap and fall off as smoothly as the fields elsewhere. The additive
//! blending of eq. 59, ψ_i = φ_i^k, is available for comparison (figure 29).
//! s follows eq. 62: Σ_j max‖∇φ_j‖ · max‖log M_j p‖ < s, evaluated as for the single
//! sweeper, with the same 10% margin. A mirror plane adds, for every tool, its
//! reflection with the reflected motion S M S (log S L S, S the reflection).
//! The steps' Jacobians are central differences: the logs of different tools do
//! not commute, so the single sweeper's closed form does not carry over.
//!
//! ```
//! use spacewarp::{Deformation, blend::{Sweepers, Blending}, tool::{Field, Tool}, math::screw::AffineLog};
//! use glam::DVec3;
//! let ball = |x: f64| Field::new(Tool::ball(DVec3::new(x, 0.0, 0.0), 0.2).unwrap(), 0.5).unwrap();
//! let up = AffineLog::translation(DVec3::new(0.0, 0.0, 0.5));
//! let s = Sweepers::new(vec![(ball(-0.5), up), (ball(0.5), up)], None, Blending::Normalized, None, false)?;
//! // Where the two fields overlap the weights are normalised: the middle moves by at most 0.5.
//! assert!(s.apply(DVec3::ZERO).z <= 0.5 + 1e-12);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::blend::sweeper::{choose_steps, step_bound};
use crate::error::{direction, finite3};
use crate::handle::{Handle, Role, Shape};
use crate::kind::{Files, KindSpec};
use crate::math::screw::{Affine, AffineLog};
use crate::motion::MotionSpec;
use crate::spec::{default_lambda, field, is_default, tool_handles};
use crate::tool::Field;
use crate::tool::{Profile, ToolSpec};
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// How the tools' transformations are combined.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Blending {
    /// Eq. 60: normalised and smooth.
    #[default]
    Normalized,
    /// Eq. 59: the weighted logs added as they are.
    Additive,
}

/// A mirror plane through `point` with unit `normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mirror {
    /// A point of the plane.
    pub point: DVec3,
    /// The unit normal.
    pub normal: DVec3,
}

impl Mirror {
    /// The reflected motion S L S, S the reflection as an affine map.
    ///
    /// # Errors
    /// A non-uniform scaling reflected by a plane that is not normal to an axis.
    pub fn reflect_log(&self, l: &AffineLog) -> Result<AffineLog, ParamError> {
        let n = self.normal;
        let s = DMat3::IDENTITY - crate::math::outer(n, n) * 2.0;
        let s0 = n * (2.0 * self.point.dot(n));
        let uniform = l.delta.x == l.delta.y && l.delta.y == l.delta.z;
        let axis_aligned = n.abs().max_element() > 1.0 - 1e-12;
        if !uniform && !axis_aligned {
            return Err(ParamError::invalid(
                "mirror.normal",
                "a non-uniform scaling can be mirrored only by a plane normal to an axis",
            ));
        }
        // S \[ω\]× S = −[Sω]× for a reflection; S diag(δ) S = diag(δ) in the cases allowed above.
        Ok(AffineLog { omega: -(s * l.omega), delta: l.delta, b: s * (l.omega.cross(s0) + l.delta * s0 + l.b) })
    }
}

#[derive(Clone, Debug)]
struct Carried {
    field: Field,
    log_step: AffineLog,
    back: Affine,
}

/// Step k of simultaneous sweepers.
#[derive(Clone, Debug)]
pub struct SweepersStep {
    tools: Arc<[Carried]>,
    blending: Blending,
    support: Aabb,
}

impl Deformation for SweepersStep {
    /// Eq. 61 (or eq. 59 for additive blending), one step.
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.contains(p) {
            return p;
        }
        let mut sum = 0.0;
        let mut keep = 1.0;
        let mut log = AffineLog::ZERO;
        for t in self.tools.iter() {
            let phi = t.field.value(t.back.apply(p));
            if phi != 0.0 {
                sum += phi;
                keep *= 1.0 - phi;
                log = log + t.log_step * phi;
            }
        }
        if sum == 0.0 {
            return p;
        }
        let scale = match self.blending {
            Blending::Normalized => (1.0 - keep) / sum,
            Blending::Additive => 1.0,
        };
        (log * scale).exp_apply(p)
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support)
    }
}

/// Validated simultaneous sweepers: their steps, in order, and the bound of
/// eq. 62 they were counted from.
pub type Sweepers = crate::combine::Steps<SweepersStep, f64>;

impl Sweepers {
    /// Tools with their motions (log M_j), an optional mirror plane, the blending,
    /// and the number of steps (eq. 62 with a 10% margin when `None`).
    ///
    /// # Errors
    /// No tool, an invalid mirror, or a forced number of steps at or below the
    /// bound without `allow_foldover`.
    pub fn new(
        tools: Vec<(Field, AffineLog)>,
        mirror: Option<Mirror>,
        blending: Blending,
        steps: Option<usize>,
        allow_foldover: bool,
    ) -> Result<Self, ParamError> {
        if tools.is_empty() {
            return Err(ParamError::invalid("tools", "give at least one tool"));
        }
        let mut all = tools.clone();
        if let Some(m) = mirror {
            for (f, l) in &tools {
                all.push((
                    Field { tool: f.tool.mirrored(m.point, m.normal)?, lambda: f.lambda, profile: f.profile },
                    m.reflect_log(l)?,
                ));
            }
        }
        // Eq. 62.
        let bound: f64 = all.iter().map(|(f, l)| step_bound(f, l)).sum();
        let s = choose_steps(bound, steps, allow_foldover)?;
        let steps = (0..s)
            .map(|k| {
                let t = k as f64 / s as f64;
                let carried: Arc<[Carried]> = all
                    .iter()
                    .map(|(f, l)| Carried {
                        field: f.clone(),
                        log_step: l * (1.0 / s as f64),
                        back: (l.neg() * t).exp(),
                    })
                    .collect();
                let support = all
                    .iter()
                    .map(|(f, l)| {
                        let fwd = (l * t).exp();
                        f.aabb().transformed(fwd.linear, fwd.translation)
                    })
                    .reduce(|a, b| a.union(&b))
                    .unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO));
                SweepersStep { tools: carried, blending, support }
            })
            .collect();
        Ok(Self::from_parts(steps, bound))
    }

    /// The lower bound of eq. 62 for this gesture.
    #[must_use]
    pub fn bound(&self) -> f64 {
        *self.meta()
    }
}

/// One tool of `kind = "sweepers"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ToolMotionSpec {
    /// The tool.
    pub tool: ToolSpec,
    /// λ of eq. 46 (default 0.5).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// How its effect falls across λ (as `sweeper`'s `falloff`).
    #[serde(default, skip_serializing_if = "is_default")]
    pub falloff: Profile,
    /// Its motion.
    pub motion: MotionSpec,
}

/// A mirror plane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MirrorSpec {
    /// A point of the plane (default the origin).
    #[serde(default)]
    pub point: [f64; 3],
    /// The plane's normal (non-zero).
    pub normal: [f64; 3],
}

/// Parameters of `kind = "sweepers"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepersSpec {
    /// The tools and their motions.
    pub tools: Vec<ToolMotionSpec>,
    /// Mirror every tool and its motion by this plane (symmetric modeling).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirror: Option<MirrorSpec>,
    /// "normalized" (eq. 60, default) or "additive" (eq. 59).
    #[serde(default)]
    pub blending: Blending,
    /// Force the number of steps (default: eq. 62's bound with a 10% margin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    /// Accept `steps` at or below the foldover bound (default false).
    #[serde(default)]
    pub allow_foldover: bool,
}

impl KindSpec for SweepersSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let tools = self
            .tools
            .iter()
            .enumerate()
            .map(|(i, t)| -> Result<_, ParamError> {
                let at = format!("tools[{i}]");
                Ok((
                    field(&t.tool, t.lambda, t.falloff).map_err(|e| e.at(&at))?,
                    t.motion.log().map_err(|e| e.at(&format!("{at}.motion")))?,
                ))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mirror = match &self.mirror {
            Some(m) => {
                Some(Mirror { point: finite3("mirror.point", m.point)?, normal: direction("mirror.normal", m.normal)? })
            }
            None => None,
        };
        Ok(Box::new(Sweepers::new(tools, mirror, self.blending, self.steps, self.allow_foldover)?))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h: Vec<Handle> = self
            .tools
            .iter()
            .enumerate()
            .flat_map(|(i, t)| tool_handles(&t.tool, &t.motion, &format!("tools[{i}].")))
            .collect();
        if let Some(m) = &self.mirror {
            let (o, n) = (DVec3::from_array(m.point), DVec3::from_array(m.normal).normalize_or_zero());
            let reflect = |p: DVec3| p - 2.0 * (p - o).dot(n) * n;
            let mirrored: Vec<Handle> = h.iter().map(|x| x.map(reflect)).collect();
            h.extend(mirrored);
            h.push(Handle::new(Role::Anchor, Shape::Plane { point: o, normal: n, size: 1.0 }, "mirror"));
        }
        h
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.tools.iter_mut().try_for_each(|t| t.tool.load_files(files))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use crate::tool::Tool;

    fn ball(c: DVec3, r: f64) -> Field {
        Field::new(Tool::ball(c, r).unwrap(), 0.4).unwrap()
    }

    #[test]
    fn one_tool_is_the_single_sweeper() {
        let f = ball(DVec3::ZERO, 0.3);
        let log = AffineLog::rotation(DVec3::X, DVec3::Z, 1.0);
        let one = Sweepers::new(vec![(f.clone(), log)], None, Blending::Normalized, None, false).unwrap();
        let single = crate::blend::sweeper::Sweeper::new(f, log, None, false).unwrap();
        for p in [DVec3::new(0.2, 0.1, 0.0), DVec3::new(-0.4, 0.3, 0.2)] {
            // 1 − (1 − φ) over φ is 1: the same map.
            assert!((one.apply(p) - single.apply(p)).length() < 1e-12);
        }
    }

    #[test]
    fn normalized_blending_does_not_overshoot_where_additive_does() {
        let up = AffineLog::translation(DVec3::new(0.0, 0.0, 0.6));
        let tools = vec![(ball(DVec3::new(-0.15, 0.0, 0.0), 0.2), up), (ball(DVec3::new(0.15, 0.0, 0.0), 0.2), up)];
        let norm = Sweepers::new(tools.clone(), None, Blending::Normalized, None, false).unwrap();
        let add = Sweepers::new(tools, None, Blending::Additive, None, false).unwrap();
        let p = DVec3::ZERO;
        assert!((norm.apply(p).z - 0.6).abs() < 1e-9, "{}", norm.apply(p).z);
        assert!(add.apply(p).z > 0.9, "{}", add.apply(p).z);
    }

    #[test]
    fn foldover_free_and_mirror_symmetric() {
        let tools = vec![
            (ball(DVec3::new(0.4, 0.1, 0.0), 0.25), AffineLog::translation(DVec3::new(0.3, 0.0, 0.8))),
            (ball(DVec3::new(0.2, -0.3, 0.1), 0.2), AffineLog::rotation(DVec3::new(0.2, -0.3, 0.4), DVec3::Y, 1.5)),
        ];
        let m = Mirror { point: DVec3::ZERO, normal: DVec3::X };
        let s = Sweepers::new(tools, Some(m), Blending::Normalized, None, false).unwrap();
        let mirror = |p: DVec3| DVec3::new(-p.x, p.y, p.z);
        for p in cloud(2000, DVec3::ZERO, 1.2) {
            assert!(s.jacobian(p).determinant() > 0.0, "{p:?}");
            assert!((s.apply(mirror(p)) - mirror(s.apply(p))).length() < 1e-9, "symmetry at {p:?}");
        }
        check_identity_outside(&s, DVec3::new(5.0, 5.0, 5.0)).unwrap();
    }

    #[test]
    fn reflected_rotation_is_the_mirror_image() {
        let m = Mirror { point: DVec3::new(0.3, 0.0, 0.0), normal: DVec3::new(1.0, 1.0, 0.0).normalize() };
        let l = AffineLog::rotation(DVec3::new(0.5, 0.2, -0.1), DVec3::new(0.2, 0.5, 0.8).normalize(), 0.9);
        let r = m.reflect_log(&l).unwrap();
        let refl = |p: DVec3| p - 2.0 * (p - m.point).dot(m.normal) * m.normal;
        let p = DVec3::new(0.1, -0.4, 0.7);
        assert!((r.exp_apply(refl(p)) - refl(l.exp_apply(p))).length() < 1e-12);
    }
}
