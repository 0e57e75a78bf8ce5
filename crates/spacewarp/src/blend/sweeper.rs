//! The single sweeper: a transformation M spread over space by a tool's field,
//! in small steps that never fold (survey §2.5.6, eq. 47–58; A. Angelidis,
//! G. Wyvill, M.-P. Cani, "Sweepers: Swept User-Defined Tools for Modeling by
//! Deformation", Shape Modeling International 2004).
//!
//! The naive f̂(p) = exp(φ(p) log M)·p (eq. 47) folds when M is large. The
//! sweeper splits it into s steps (eq. 48):
//!
//! f = f_{s−1} ∘ … ∘ f_0,  f_k(p) = exp(φ^k(p)/s · log M)·p,  φ^k(p) = φ(exp(−(k/s) log M)·p),
//!
//! the field φ being carried along with the tool. Writing L = log M, the step's
//! Jacobian is exactly J_k = E (I + (L p/s) ∇φ^kᵀ) with E the linear part of
//! exp(φ^k L/s), so det J_k = det E · (1 + ∇φ^k·(L p)/s): every step, hence the
//! sweeper, is foldover-free when s > max‖∇φ‖ · max‖L p‖ over the region the
//! tool sweeps — eq. 49, whose special cases are eq. 50 (translation:
//! ‖L p‖ = ‖d‖), eq. 53 (scaling) and eq. 56 (rotation: θ times the distance to
//! the axis). We evaluate the maximum at the corners of the tool's box (grown by
//! λ) at the start and at the end of the gesture, which bounds it for the three
//! motions (‖L p‖ is invariant under rotations and screws, and monotone along a
//! scaling), take max‖∇φ‖ = (15/8)/λ times the tool's distance-gradient bound,
//! and use s = ⌊1.1 × bound⌋ + 1: a 10% margin over the strict inequality.
//!
//! The closed forms of the steps (eq. 51, 54, 57) are what
//! [`AffineLog::exp_apply`] computes for translations, scalings and rotations.
//! Normals use the co-matrix of J_k at each step (eq. 2) rather than the
//! garbled eq. 52, 55, 58; the tests check J_k against finite differences.
//!
//! ```
//! use spacewarp::{Deformation, blend::Sweeper, tool::{Field, Tool}, math::screw::AffineLog};
//! use glam::DVec3;
//! let field = Field::new(Tool::ball(DVec3::ZERO, 0.3).unwrap(), 0.5).unwrap();
//! let s = Sweeper::new(field, AffineLog::translation(DVec3::new(0.0, 0.0, 1.0)), None, false)?;
//! // The tool's inside moves rigidly by d.
//! assert!((s.apply(DVec3::new(0.1, 0.0, 0.0)) - DVec3::new(0.1, 0.0, 1.0)).length() < 1e-12);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::handle::Handle;
use crate::kind::{Files, KindSpec};
use crate::math::outer;
use crate::math::screw::{Affine, AffineLog};
use crate::motion::MotionSpec;
use crate::spec::{default_lambda, field, is_default, tool_handles};
use crate::tool::Field;
use crate::tool::{Profile, ToolSpec};
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most steps a sweeper may take.
pub const MAX_STEPS: usize = 100_000;

/// One step f_k of a sweeper.
#[derive(Clone, Debug)]
pub struct SweeperStep {
    field: Field,
    /// L/s.
    log_step: AffineLog,
    /// exp(−(k/s) L): carries a point back into the tool's rest frame.
    back: Affine,
    support: Aabb,
}

impl SweeperStep {
    /// Step `k` of `s` of the motion `log` weighted by `field`.
    #[must_use]
    pub fn new(field: Field, log: &AffineLog, k: usize, s: usize) -> Self {
        let t = k as f64 / s as f64;
        let forward = (log * t).exp();
        Self {
            field: field.clone(),
            log_step: log * (1.0 / s as f64),
            back: (log.neg() * t).exp(),
            support: field.aabb().transformed(forward.linear, forward.translation),
        }
    }

    /// φ^k(p) and ∇φ^k(p).
    #[inline]
    fn weight(&self, p: DVec3) -> (f64, DVec3) {
        let (phi, g) = self.field.value_gradient(self.back.apply(p));
        (phi, self.back.linear.transpose() * g)
    }
}

impl Deformation for SweeperStep {
    /// Eq. 48 (eq. 51, 54, 57 for translations, scalings, rotations).
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.contains(p) {
            return p;
        }
        let phi = self.field.value(self.back.apply(p));
        if phi == 0.0 {
            return p;
        }
        (self.log_step * phi).exp_apply(p)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let (phi, grad) = self.weight(p);
        if phi == 0.0 && grad == DVec3::ZERO {
            return DMat3::IDENTITY;
        }
        let e = (self.log_step * phi).exp().linear;
        e * (DMat3::IDENTITY + outer(self.log_step.velocity(p), grad))
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support)
    }
}

/// The lower bound of eq. 49 on the number of steps: max‖∇φ‖ · max‖L p‖ over the
/// corners of the tool's box at the start and at the end of the motion.
#[must_use]
pub fn step_bound(field: &Field, log: &AffineLog) -> f64 {
    let start = field.aabb();
    let end_map = log.exp();
    let end = start.transformed(end_map.linear, end_map.translation);
    let reach = start.corners().into_iter().chain(end.corners()).map(|p| log.velocity(p).length()).fold(0.0, f64::max);
    field.gradient_bound() * reach
}

/// The number of steps for a bound: ⌊1.1 × bound⌋ + 1.
#[must_use]
pub fn steps_for(bound: f64) -> usize {
    (1.1 * bound).floor().min(MAX_STEPS as f64) as usize + 1
}

/// Checks a forced number of steps against the bound, or picks one.
///
/// # Errors
/// No step, too many, or fewer than the bound without `allow_foldover`.
pub fn choose_steps(bound: f64, forced: Option<usize>, allow_foldover: bool) -> Result<usize, ParamError> {
    if !bound.is_finite() || bound > MAX_STEPS as f64 {
        return Err(ParamError::out_of_range(
            "motion",
            bound,
            format!("the gesture needs more than {MAX_STEPS} steps: make it smaller or λ larger"),
        ));
    }
    match forced {
        None => Ok(steps_for(bound)),
        Some(0) => Err(ParamError::out_of_range("steps", 0.0, "at least 1")),
        Some(n) if n > MAX_STEPS => Err(ParamError::out_of_range("steps", n as f64, format!("at most {MAX_STEPS}"))),
        Some(n) if (n as f64) <= bound && !allow_foldover => Err(ParamError::out_of_range(
            "steps",
            n as f64,
            format!(
                "more than the foldover bound {bound:.3} (eq. 49); {} would do, or set allow_foldover = true",
                steps_for(bound)
            ),
        )),
        Some(n) => Ok(n),
    }
}

/// A validated single sweeper: its steps, in order, and the bound of eq. 49
/// they were counted from.
pub type Sweeper = crate::combine::Steps<SweeperStep, f64>;

impl Sweeper {
    /// The sweeper of `field` and motion `log` (= log M), in the number of steps
    /// of eq. 49 with a 10% margin, or in `steps`.
    ///
    /// # Errors
    /// A forced number of steps at or below the bound (unless `allow_foldover`),
    /// or a gesture that needs more than [`MAX_STEPS`] steps.
    pub fn new(field: Field, log: AffineLog, steps: Option<usize>, allow_foldover: bool) -> Result<Self, ParamError> {
        if !(log.omega.is_finite() && log.delta.is_finite() && log.b.is_finite()) {
            return Err(ParamError::invalid("motion", "must be finite"));
        }
        let bound = step_bound(&field, &log);
        let s = choose_steps(bound, steps, allow_foldover)?;
        Ok(Self::from_parts((0..s).map(|k| SweeperStep::new(field.clone(), &log, k, s)).collect(), bound))
    }

    /// The lower bound of eq. 49 for this gesture.
    #[must_use]
    pub fn bound(&self) -> f64 {
        *self.meta()
    }
}

/// Parameters of `kind = "sweeper"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SweeperSpec {
    /// `{ shape = "ball", center, radius }` or `{ shape = "ellipsoid", center, radii }`.
    pub tool: ToolSpec,
    /// λ of eq. 46: the thickness over which the tool's effect falls to 0 (length, > 0; default 0.5).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// How the effect falls across λ: "smooth" (eq. 46's μ, default), "cos2"
    /// (eq. 12), "poly2" or "poly4" ((1 − x²)^k, eq. 7–9).
    #[serde(default, skip_serializing_if = "is_default")]
    pub falloff: Profile,
    /// The motion M.
    pub motion: MotionSpec,
    /// Force the number of steps s (default: eq. 49's bound with a 10% margin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    /// Accept `steps` at or below the foldover bound (default false).
    #[serde(default)]
    pub allow_foldover: bool,
}

impl KindSpec for SweeperSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let f = field(&self.tool, self.lambda, self.falloff)?;
        let log = self.motion.log().map_err(|e| e.at("motion"))?;
        Ok(Box::new(Sweeper::new(f, log, self.steps, self.allow_foldover)?))
    }
    fn handles(&self) -> Vec<Handle> {
        tool_handles(&self.tool, &self.motion, "")
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.tool.load_files(files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::about_axis;
    use crate::testing::*;
    use crate::tool::Tool;
    use proptest::prelude::*;

    fn field() -> Field {
        Field::new(Tool::ball(DVec3::new(0.1, 0.0, 0.2), 0.3).unwrap(), 0.4).unwrap()
    }

    fn motions(a: f64, b: f64, c: f64) -> Vec<AffineLog> {
        let center = DVec3::new(0.1, 0.0, 0.2);
        vec![
            AffineLog::translation(DVec3::new(a, b, c)),
            AffineLog::rotation(center + DVec3::new(0.2, 0.0, 0.0), DVec3::new(a, b, c + 0.1).normalize(), 3.0 * a),
            AffineLog::scaling(center, DVec3::splat((1.5 * b).exp())),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn foldover_free_at_the_chosen_number_of_steps(a in -1.0f64..1.0, b in -1.0f64..1.0, c in -1.0f64..1.0) {
            for log in motions(a, b, c) {
                let s = Sweeper::new(field(), log, None, false).unwrap();
                for p in cloud(4000, DVec3::new(0.1, 0.0, 0.2), 1.2) {
                    let det = s.jacobian(p).determinant();
                    prop_assert!(det > 0.0, "det {} at {:?} for {:?} in {} steps", det, p, log, s.steps().len());
                }
            }
        }

        #[test]
        fn step_jacobians_match_finite_differences(a in -1.0f64..1.0, b in -1.0f64..1.0, c in -1.0f64..1.0,
                                                   x in -0.8f64..0.8, y in -0.8f64..0.8, z in -0.8f64..0.8) {
            for log in motions(a, b, c) {
                let s = Sweeper::new(field(), log, None, false).unwrap();
                let p = DVec3::new(x, y, z);
                check_jacobian(&s, p, 1e-5).map_err(TestCaseError::fail)?;
                check_normal(&s, p, DVec3::new(0.3, -0.2, 0.9), 1e-4).map_err(TestCaseError::fail)?;
                check_identity_outside(&s, p * 3.0).map_err(TestCaseError::fail)?;
            }
        }
    }

    #[test]
    fn one_hundred_thousand_points_stay_foldover_free() {
        let pts = cloud(100_000, DVec3::new(0.1, 0.0, 0.2), 1.5);
        for log in motions(0.9, -0.7, 0.6) {
            let s = Sweeper::new(field(), log, None, false).unwrap();
            let worst = pts.iter().map(|p| s.jacobian(*p).determinant()).fold(f64::INFINITY, f64::min);
            assert!(worst > 0.0, "{log:?}: min det {worst}");
        }
    }

    /// Eq. 49's bound with each profile's own slope: every profile's sweeper
    /// is foldover-free at its chosen number of steps, its step Jacobians
    /// agree with finite differences, and a profile with a steeper slope
    /// takes more steps.
    #[test]
    fn every_profile_sweeps_without_folding() {
        use crate::tool::Profile;
        let pts = cloud(20_000, DVec3::new(0.1, 0.0, 0.2), 1.3);
        for profile in Profile::ALL {
            let f = field().with_profile(profile);
            for log in motions(0.8, -0.6, 0.5) {
                let s = Sweeper::new(f.clone(), log, None, false).unwrap();
                let worst = pts.iter().map(|p| s.jacobian(*p).determinant()).fold(f64::INFINITY, f64::min);
                assert!(worst > 0.0, "{profile:?} {log:?}: min det {worst}");
                for p in pts.iter().step_by(2000) {
                    check_jacobian(&s, *p, 1e-5).unwrap();
                }
            }
        }
        let log = AffineLog::translation(DVec3::new(0.0, 0.0, 2.0));
        let steps = |p: Profile| Sweeper::new(field().with_profile(p), log, None, false).unwrap().steps().len();
        assert!(steps(Profile::Poly4) > steps(Profile::Cos2), "(1 − x²)⁴ is steeper than cos²");
    }

    #[test]
    fn a_mesh_tool_sweeps_without_folding() {
        let v: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new(f64::from(i & 1), f64::from((i >> 1) & 1), f64::from((i >> 2) & 1)) * 0.4 - DVec3::splat(0.2)
            })
            .collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let f: Vec<[u32; 3]> = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        let tool = Tool::mesh(crate::tool::mesh::MeshTool::new(v, f).unwrap());
        let field = Field::new(tool, 0.3).unwrap();
        for log in [
            AffineLog::translation(DVec3::new(0.5, 0.2, 0.9)),
            AffineLog::rotation(DVec3::new(0.3, 0.0, 0.0), DVec3::Z, 2.0),
        ] {
            let s = Sweeper::new(field.clone(), log, None, false).unwrap();
            for p in cloud(20_000, DVec3::ZERO, 1.0) {
                let det = s.jacobian(p).determinant();
                assert!(det > 0.0, "det {det} at {p:?}");
            }
            // The inside of the tool moves rigidly.
            let e = log.exp();
            assert!((s.apply(DVec3::new(0.05, -0.1, 0.0)) - e.apply(DVec3::new(0.05, -0.1, 0.0))).length() < 1e-12);
        }
    }

    #[test]
    fn the_bound_matters_for_large_gestures() {
        let log = AffineLog::translation(DVec3::new(0.0, 0.0, 3.0));
        assert!(Sweeper::new(field(), log, Some(1), false).is_err());
        let naive = Sweeper::new(field(), log, Some(1), true).unwrap();
        assert!(naive.bound() > 5.0);
        let pts = cloud(20_000, DVec3::new(0.1, 0.0, 0.2), 1.0);
        let worst = pts.iter().map(|p| naive.jacobian(*p).determinant()).fold(f64::INFINITY, f64::min);
        assert!(worst <= 0.0, "one step of a long translation folds: min det {worst}");
        let rot = AffineLog::rotation(DVec3::new(1.0, 0.0, 0.2), DVec3::Y, 3.0);
        let naive = Sweeper::new(field(), rot, Some(1), true).unwrap();
        let worst = pts.iter().map(|p| naive.jacobian(*p).determinant()).fold(f64::INFINITY, f64::min);
        assert!(worst <= 0.0, "one step of a large rotation folds: min det {worst}");
    }

    #[test]
    fn translation_moves_the_inside_rigidly_by_d_and_rotation_turns_it() {
        let d = DVec3::new(0.4, -1.3, 0.7);
        let s = Sweeper::new(field(), AffineLog::translation(d), None, false).unwrap();
        assert!(s.steps().len() > 1);
        for p in cloud(500, DVec3::new(0.1, 0.0, 0.2), 0.17) {
            assert!((s.apply(p) - (p + d)).length() < 1e-12);
        }
        let c = DVec3::new(0.1, 0.0, 0.2);
        let rot = Sweeper::new(field(), AffineLog::rotation(c, DVec3::Z, 2.0), None, false).unwrap();
        let r = about_axis(DVec3::Z, 2.0);
        for p in cloud(500, c, 0.17) {
            assert!((rot.apply(p) - (c + r * (p - c))).length() < 1e-12);
        }
        assert_eq!(s.as_stepped().map(|x| x.step_count()), Some(s.steps().len()));
    }
}

/// The kind as recipes write it: fields, files and their errors.
#[cfg(test)]
mod recipe_tests {
    use crate::recipe::Recipe;
    use crate::Deformation;
    use glam::DVec3;

    #[test]
    fn mesh_tools_load_through_the_callback() {
        let text = "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"mesh\", file = \"cube.obj\" }\nlambda = 0.3\nmotion = { translate = [0.0, 0.0, 0.5] }";
        let mut r = Recipe::from_toml(text).unwrap();
        assert!(r.build().unwrap_err().to_string().contains("cube.obj"));
        r.load_mesh_tools(|name| {
            assert_eq!(name, "cube.obj");
            let v: Vec<[f64; 3]> =
                (0..8).map(|i| [f64::from(i & 1), f64::from((i >> 1) & 1), f64::from((i >> 2) & 1)]).collect();
            let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
            Ok((v, quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect()))
        })
        .unwrap();
        let f = r.build().unwrap();
        // The inside of the cube moves rigidly.
        assert!((f.apply(DVec3::new(0.5, 0.5, 0.5)) - DVec3::new(0.5, 0.5, 1.0)).length() < 1e-12);
        assert_eq!(f.apply(DVec3::new(5.0, 5.0, 5.0)), DVec3::new(5.0, 5.0, 5.0));
        let mut bad = Recipe::from_toml(text).unwrap();
        assert!(bad.load_mesh_tools(|_| Err("cube.obj: no such file".into())).is_err());
    }

    #[test]
    fn sweeper_errors_name_the_field() {
        let bad = |text: &str| Recipe::from_toml(text).unwrap().build().unwrap_err().field().to_string();
        let sweep =
            "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"ball\", center = [0.0, 0.0, 0.0], radius = 0.2 }\n";
        assert_eq!(bad(&format!("{sweep}motion = {{ translate = [0.0, 0.0, 5.0] }}\nsteps = 2")), "deform[0].steps");
        assert_eq!(
            bad(&format!("{sweep}lambda = -1.0\nmotion = {{ translate = [0.0, 0.0, 1.0] }}")),
            "deform[0].lambda"
        );
        assert_eq!(
            bad(&format!("{sweep}motion = {{ scale = {{ center = [0.0, 0.0, 0.0], factor = 0.0 }} }}")),
            "deform[0].motion.scale.factor[0]"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"ball\", center = [0.0, 0.0, 0.0], radius = 0.0 }\nmotion = { translate = [0.0, 0.0, 1.0] }"),
            "deform[0].tool.radius"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"swirling_sweeper\"\nfrom = [0.0, 0.0, 0.0]\ntranslate = [0.0, 0.0, 1.0]\nradius = 0.3\nswirls = 0"),
            "deform[0].swirls"
        );
        assert_eq!(bad("[[deform]]\nkind = \"sweepers\"\ntools = []"), "deform[0].tools");
    }
}
