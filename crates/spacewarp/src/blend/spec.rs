//! Recipe kinds of the blendable controls (survey §2.5): their parameters as
//! written in recipes, their conversion into the techniques of this folder,
//! and their handles.

use crate::blend::dmffd::Unknowns;
use crate::blend::idw::{Idw, IdwWeights};
use crate::blend::rbf::{Rbf, RbfKernel};
use crate::blend::sweeper::Sweeper;
use crate::blend::sweepers::{Blending, Mirror, Sweepers};
use crate::blend::swirling_sweeper::{SwirlMethod, SwirlingSweeper};
use crate::curve::spec::CurveName;
use crate::error::{direction, finite, finite3, points, positive};
use crate::handle::{samples, Handle, Role, Shape};
use crate::kind::{Files, KindSpec};
use crate::lattice::basis::Basis;
use crate::lattice::ffd::{Ffd, LatticeBox};
use crate::lattice::foldover;
use crate::lattice::spec::{default_degree, lattice_box};
use crate::math::swirl::Swirl;
use crate::motion::MotionSpec;
use crate::tool::{Field, Profile, Tool as SweepTool, ToolSpec};
use crate::{Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

fn default_lambda() -> f64 {
    0.5
}

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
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

/// Which foldover test guards a direct-manipulation FFD.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RepairName {
    /// Split into foldover-free steps by the survey's Gain–Dodgson test (default).
    #[default]
    GainDodgson,
    /// Split by the stricter test that is sufficient by construction (more steps).
    Certified,
    /// No repair: one FFD, which may fold.
    None,
}

/// Parameters of `kind = "dmffd"` (survey §2.5.1, eq. 33–36; repair §2.4.3):
/// an FFD whose control vectors come from point constraints, split into
/// foldover-free steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DmffdSpec {
    /// The corner of control point (0, 0, 0) (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 3]>,
    /// Edge lengths, each > 0 (default [1, 1, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lengths: Option<[f64; 3]>,
    /// Rotation angles about x, y and z in degrees, R = Rx·Ry·Rz (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<[f64; 3]>,
    /// Control points along the box's x, y and z (default [6, 6, 6]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_points: Option<[usize; 3]>,
    /// "bspline" (default), "bernstein" or "polynomial".
    #[serde(default)]
    pub basis: DmffdBasisName,
    /// The B-spline degree (1–15, default 3).
    #[serde(default = "default_degree")]
    pub degree: usize,
    /// `[x, y, z, dx, dy, dz]`: move the point (x, y, z), inside the box, by (dx, dy, dz).
    pub constraints: Vec<[f64; 6]>,
    /// "gain_dodgson" (default), "certified" or "none".
    #[serde(default)]
    pub repair: RepairName,
}

/// The basis whose coefficients a direct manipulation solves for (Hsu et al.'s three).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DmffdBasisName {
    /// Clamped uniform B-splines of `degree`: local control.
    #[default]
    Bspline,
    /// Bernstein polynomials: every control point reaches everywhere.
    Bernstein,
    /// Simple polynomials u^a v^b w^c (a below the control points along x, and so on): the minimum norm is
    /// taken over their coefficients, and the field is then written exactly on the Bernstein net.
    Polynomial,
}

/// The template lattice and the unknowns of a DMFFD recipe.
fn dmffd_template(
    lattice: LatticeBox,
    basis: DmffdBasisName,
    degree: usize,
    control_points: Option<[usize; 3]>,
) -> Result<(Ffd, Unknowns), ParamError> {
    let (b, unknowns) = match basis {
        DmffdBasisName::Bspline => (Basis::BSpline { degree }, Unknowns::ControlVectors),
        DmffdBasisName::Bernstein => (Basis::Bernstein, Unknowns::ControlVectors),
        DmffdBasisName::Polynomial => (Basis::Bernstein, Unknowns::Monomials),
    };
    Ok((Ffd::with_basis(lattice, b, control_points.unwrap_or([6; 3]))?, unknowns))
}

/// Parameters of `kind = "dmffd_space_time"` (survey §2.5.1, eq. 38; Borrel and
/// Bechmann 1991): timed constraints on an FFD whose control vectors vary with
/// time through T_k(t) = (t − t₀)(t − t_f) t^k, so that the shapes at t₀ and t_f
/// are untouched; the recipe deforms by the FFD at `time`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DmffdSpaceTimeSpec {
    /// The corner of control point (0, 0, 0) (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 3]>,
    /// Edge lengths, each > 0 (default [1, 1, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lengths: Option<[f64; 3]>,
    /// Rotation angles about x, y and z in degrees, R = Rx·Ry·Rz (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<[f64; 3]>,
    /// Control points along the box's x, y and z (default [6, 6, 6]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_points: Option<[usize; 3]>,
    /// "bspline" (default), "bernstein" or "polynomial".
    #[serde(default)]
    pub basis: DmffdBasisName,
    /// The B-spline degree (1–15, default 3).
    #[serde(default = "default_degree")]
    pub degree: usize,
    /// The start of the animation, where nothing moves (default 0).
    #[serde(default)]
    pub t0: f64,
    /// Its end, where nothing moves either (default 1).
    #[serde(default = "default_tf")]
    pub tf: f64,
    /// Time terms T_0 … T_{terms−1} (1–8, default 3).
    #[serde(default = "default_terms")]
    pub terms: usize,
    /// `[x, y, z, t, dx, dy, dz]`: at time t, strictly between t0 and tf, move the point (x, y, z) by (dx, dy, dz).
    pub constraints: Vec<[f64; 7]>,
    /// The time of the frame this recipe produces.
    pub time: f64,
}

fn default_tf() -> f64 {
    1.0
}

fn default_terms() -> usize {
    3
}

impl DmffdSpaceTimeSpec {
    /// The FFD at `time`.
    ///
    /// # Errors
    /// The first invalid field, or a constraint outside the box or outside (t0, tf).
    pub fn technique(&self) -> Result<Ffd, ParamError> {
        let lattice = lattice_box(self.origin, self.lengths, self.rotation_deg)?;
        let (template, unknowns) = dmffd_template(lattice, self.basis, self.degree, self.control_points)?;
        let constraints: Vec<(DVec3, f64, DVec3)> = self
            .constraints
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let field = format!("constraints[{i}]");
                Ok((finite3(&field, [c[0], c[1], c[2]])?, c[3], finite3(&field, [c[4], c[5], c[6]])?))
            })
            .collect::<Result<_, ParamError>>()?;
        let st =
            crate::blend::dmffd::SpaceTime::fit_with(&template, self.t0, self.tf, self.terms, &constraints, unknowns)?;
        st.at(self.time)
    }
}

impl DmffdSpec {
    /// The (possibly stepped) deformation.
    ///
    /// # Errors
    /// The first invalid field, a constraint outside the box, or a repair that
    /// did not converge (`repair`).
    pub fn technique(&self) -> Result<Box<dyn crate::Deformation>, ParamError> {
        let lattice = lattice_box(self.origin, self.lengths, self.rotation_deg)?;
        let (template, unknowns) = dmffd_template(lattice, self.basis, self.degree, self.control_points)?;
        let constraints: Vec<(DVec3, DVec3)> = self
            .constraints
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let field = format!("constraints[{i}]");
                Ok((finite3(&field, [c[0], c[1], c[2]])?, finite3(&field, [c[3], c[4], c[5]])?))
            })
            .collect::<Result<_, ParamError>>()?;
        let test = match self.repair {
            RepairName::None => return Ok(Box::new(crate::blend::dmffd::fit_with(&template, &constraints, unknowns)?)),
            RepairName::GainDodgson => foldover::Test::GainDodgson,
            RepairName::Certified => foldover::Test::Certified,
        };
        match crate::blend::repair::repair_with(&template, &constraints, test, unknowns) {
            Ok(r) => Ok(Box::new(r)),
            Err(crate::blend::repair::RepairError::Param(e)) => Err(e),
            Err(e) => Err(ParamError::invalid("repair", e.to_string())),
        }
    }
}

/// Parameters of `kind = "scodef"` (survey §2.5.2, eq. 39–42; Borrel and
/// Rappoport 1994): point constraints with radii of influence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ScodefSpec {
    /// `[x, y, z, dx, dy, dz, r]`: move the point (x, y, z) by (dx, dy, dz), influencing space within r (> 0) of it.
    pub constraints: Vec<[f64; 7]>,
}

impl ScodefSpec {
    /// The validated scodef.
    ///
    /// # Errors
    /// The first invalid constraint.
    pub fn technique(&self) -> Result<crate::blend::scodef::Scodef, ParamError> {
        let c: Vec<(DVec3, DVec3, f64)> = self
            .constraints
            .iter()
            .map(|c| (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5]), c[6]))
            .collect();
        crate::blend::scodef::Scodef::new(&c)
    }
}

/// An RBF kernel by PyGeM's name (`func`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum KernelName {
    /// exp(−d²/r²).
    #[default]
    GaussianSpline,
    /// √(d² + r²).
    MultiQuadraticBiharmonicSpline,
    /// 1 / √(d² + r²).
    InvMultiQuadraticBiharmonicSpline,
    /// (d/r)^k ln(d/r), k = `extra_parameter` (default 2).
    ThinPlateSpline,
    /// max(1 − d/r, 0)⁴ (4d/r + 1).
    BeckertWendlandC2Basis,
    /// (d/r)^k for odd k, (d/r)^k ln(d/r) for even k; k = `extra_parameter` (default 2).
    PolyharmonicSpline,
}

impl KernelName {
    /// The kernel, with the exponent k where it takes one.
    ///
    /// # Errors
    /// An exponent out of range (`extra_parameter`).
    pub fn with_exponent(self, k: Option<f64>) -> Result<RbfKernel, ParamError> {
        let field = "extra_parameter";
        Ok(match self {
            Self::GaussianSpline => RbfKernel::Gaussian,
            Self::MultiQuadraticBiharmonicSpline => RbfKernel::MultiQuadratic,
            Self::InvMultiQuadraticBiharmonicSpline => RbfKernel::InverseMultiQuadratic,
            Self::BeckertWendlandC2Basis => RbfKernel::BeckertWendland,
            Self::ThinPlateSpline => {
                let k = k.unwrap_or(2.0);
                if !(k.is_finite() && (1.0..=64.0).contains(&k)) {
                    return Err(ParamError::out_of_range(field, k, "an exponent from 1 to 64"));
                }
                RbfKernel::ThinPlate { k }
            }
            Self::PolyharmonicSpline => {
                let k = k.unwrap_or(2.0);
                if !((1.0..=64.0).contains(&k) && k.fract() == 0.0) {
                    return Err(ParamError::out_of_range(field, k, "an integer exponent from 1 to 64"));
                }
                RbfKernel::Polyharmonic { k: k as u32 }
            }
        })
    }
}

/// The moved control points of an RBF or IDW: their images (`deformed`) or
/// their displacements, exactly one of the two.
fn moved_points(
    original: &[DVec3],
    deformed: Option<&[[f64; 3]]>,
    displacements: Option<&[[f64; 3]]>,
) -> Result<Vec<DVec3>, ParamError> {
    match (deformed, displacements) {
        (Some(d), None) => points("deformed", d),
        (None, Some(v)) => {
            if v.len() != original.len() {
                return Err(ParamError::invalid(
                    "displacements",
                    format!(
                        "{} displacements for {} original points: give one per control point",
                        v.len(),
                        original.len()
                    ),
                ));
            }
            Ok(points("displacements", v)?.iter().zip(original).map(|(v, x)| *x + *v).collect())
        }
        (Some(_), Some(_)) => Err(ParamError::invalid("deformed", "give `deformed` or `displacements`, not both")),
        (None, None) => {
            Err(ParamError::invalid("deformed", "give the control points' images `deformed` or their `displacements`"))
        }
    }
}

fn default_rbf_radius() -> f64 {
    0.5
}

/// Parameters of `kind = "rbf"`: radial basis function interpolation with an
/// affine part, PyGeM's `RBF` (positions in, positions out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RbfSpec {
    /// The control points X_i before the deformation.
    pub original: Vec<[f64; 3]>,
    /// Where they go, Y_i (absolute positions, as PyGeM's `deformed_control_points`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformed: Option<Vec<[f64; 3]>>,
    /// Or their displacements Y_i − X_i.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacements: Option<Vec<[f64; 3]>>,
    /// The kernel φ (default "gaussian_spline").
    #[serde(default)]
    pub kernel: KernelName,
    /// The kernel's radius r (length, > 0; default 0.5).
    #[serde(default = "default_rbf_radius")]
    pub radius: f64,
    /// The exponent k of the thin plate and polyharmonic kernels (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra_parameter: Option<f64>,
}

impl RbfSpec {
    /// The validated RBF.
    ///
    /// # Errors
    /// The first invalid field, or a singular system.
    pub fn technique(&self) -> Result<Rbf, ParamError> {
        let x = points("original", &self.original)?;
        let y = moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref())?;
        Rbf::new(&x, &y, self.kernel.with_exponent(self.extra_parameter)?, self.radius)
    }
}

/// Which inverse distance an IDW weighs by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum IdwWeightsName {
    /// Shepard's ‖x − X_i‖^(−power), as PyGeM documents it.
    #[default]
    Shepard,
    /// 1 / ‖x − X_i‖_power, the Minkowski distance, as PyGeM computes it.
    Minkowski,
}

fn default_idw_power() -> f64 {
    2.0
}

/// Parameters of `kind = "idw"`: Shepard's inverse distance weighting of
/// control points' motions (PyGeM's `IDW`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IdwSpec {
    /// The control points X_i before the deformation.
    pub original: Vec<[f64; 3]>,
    /// Where they go, Y_i (absolute positions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformed: Option<Vec<[f64; 3]>>,
    /// Or their displacements Y_i − X_i.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacements: Option<Vec<[f64; 3]>>,
    /// The power p (> 0, ≥ 1 for "minkowski"; default 2).
    #[serde(default = "default_idw_power")]
    pub power: f64,
    /// "shepard" (default) or "minkowski" (PyGeM's computed weights).
    #[serde(default)]
    pub weights: IdwWeightsName,
}

impl IdwSpec {
    /// The validated IDW.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<Idw, ParamError> {
        let x = points("original", &self.original)?;
        let y = moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref())?;
        let w = match self.weights {
            IdwWeightsName::Shepard => IdwWeights::Shepard,
            IdwWeightsName::Minkowski => IdwWeights::Minkowski,
        };
        Idw::new(&x, &y, self.power, w)
    }
}

/// Handles of point-to-point interpolations: the control points and their arrows.
fn control_point_handles(original: &[[f64; 3]], moved: Result<Vec<DVec3>, ParamError>) -> Vec<Handle> {
    let x: Vec<DVec3> = original.iter().map(|p| DVec3::from_array(*p)).collect();
    let mut h: Vec<Handle> = x
        .iter()
        .enumerate()
        .map(|(i, p)| Handle::new(Role::Reference, Shape::Point(*p), format!("original[{i}]")))
        .collect();
    if let Ok(y) = moved {
        h.extend(x.iter().zip(&y).enumerate().filter(|(_, (a, b))| a != b).map(|(i, (a, b))| {
            Handle::new(Role::Deformed, Shape::Arrow { from: *a, to: *b }, format!("deformed[{i}]"))
        }));
    }
    h
}

impl KindSpec for RbfSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let x: Vec<DVec3> = self.original.iter().map(|p| DVec3::from_array(*p)).collect();
        control_point_handles(&self.original, moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref()))
    }
}

impl KindSpec for IdwSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let x: Vec<DVec3> = self.original.iter().map(|p| DVec3::from_array(*p)).collect();
        control_point_handles(&self.original, moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref()))
    }
}

/// How a DFFD interpolates (survey §2.5.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ContinuityName {
    /// Eq. 43: Sibson's interpolation, kinks at the control points.
    C0,
    /// Farin's cubic Bernstein polynomial on the Sibson coordinates: smooth everywhere.
    #[default]
    C1,
}

/// The gradients of a C1 DFFD's displacement at its control points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GradientsName {
    /// Least squares over each point's Voronoi neighbours (affine fields come out exact).
    #[default]
    Estimated,
    /// Zero: each control point carries a flat neighbourhood along.
    Zero,
}

/// Parameters of `kind = "dffd"` (survey §2.5.3, eq. 43; Moccozet and
/// Magnenat-Thalmann): control points anywhere, their Voronoi diagram as the lattice.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DffdSpec {
    /// The control points `[x, y, z]`, distinct.
    pub points: Vec<[f64; 3]>,
    /// The vector `[dx, dy, dz]` each control point moves by (same count as `points`).
    pub displacements: Vec<[f64; 3]>,
    /// `c1` (default) or `c0`.
    #[serde(default)]
    pub continuity: ContinuityName,
    /// For `c1`: `estimated` (default) or `zero`.
    #[serde(default)]
    pub gradients: GradientsName,
    /// The fixed frame around the points (the support), grown by this length; half their bounding diagonal by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
}

impl DffdSpec {
    /// The validated DFFD.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::blend::dffd::Dffd, ParamError> {
        use crate::blend::dffd::{Continuity, Dffd, Gradients};
        let p: Vec<DVec3> = self.points.iter().map(|q| DVec3::from_array(*q)).collect();
        let v: Vec<DVec3> = self.displacements.iter().map(|q| DVec3::from_array(*q)).collect();
        let continuity = match self.continuity {
            ContinuityName::C0 => Continuity::C0,
            ContinuityName::C1 => Continuity::C1,
        };
        let gradients = match self.gradients {
            GradientsName::Estimated => Gradients::Estimated,
            GradientsName::Zero => Gradients::Zero,
        };
        Dffd::new(&p, &v, continuity, gradients, self.margin)
    }
}

/// A skeleton of an IFFD field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SkeletonSpec {
    /// A point.
    Point([f64; 3]),
    /// A segment between two points.
    Segment([[f64; 3]; 2]),
    /// A polyline through the points (a curve skeleton).
    Polyline(Vec<[f64; 3]>),
}

fn default_iffd_exponent() -> f64 {
    3.0
}

/// One field of an IFFD.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IffdFieldSpec {
    /// `{ point = [x, y, z] }`, `{ segment = [[..], [..]] }` or `{ polyline = [[..], ...] }`.
    pub skeleton: SkeletonSpec,
    /// The radius R of the field (> 0).
    pub radius: f64,
    /// k of the falloff φ = (1 − (d/R)²)^k (≥ 1, default 3).
    #[serde(default = "default_iffd_exponent")]
    pub exponent: f64,
    /// The transformation M the field modulates, as for sweepers.
    pub motion: MotionSpec,
}

/// How the fields of an IFFD combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum IffdBlendingName {
    /// Figure 22, eq. 45: continuous (default).
    #[default]
    Profile,
    /// Figure 21: the φ-weighted mean of the images, discontinuous where the fields end.
    Normalized,
    /// Eq. 44 for exactly one field.
    Single,
}

/// Parameters of `kind = "iffd"` (survey §2.5.4, eq. 44–45; Crespin 1999).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IffdSpec {
    /// The fields, each a skeleton, a radius and a transformation.
    pub fields: Vec<IffdFieldSpec>,
    /// "profile" (default), "normalized" or "single".
    #[serde(default)]
    pub blending: IffdBlendingName,
}

impl IffdSpec {
    /// The validated IFFD.
    ///
    /// # Errors
    /// The first invalid field, or `single` with other than one field.
    pub fn technique(&self) -> Result<crate::blend::iffd::Iffd, ParamError> {
        use crate::blend::iffd::{Iffd, IffdBlending, IffdField, Skeleton};
        let fields = self
            .fields
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let at = format!("fields[{i}]");
                let skeleton = match &f.skeleton {
                    SkeletonSpec::Point(p) => Skeleton::Point(DVec3::from_array(*p)),
                    SkeletonSpec::Segment([a, b]) => Skeleton::Segment(DVec3::from_array(*a), DVec3::from_array(*b)),
                    SkeletonSpec::Polyline(v) => Skeleton::Polyline(v.iter().map(|p| DVec3::from_array(*p)).collect()),
                };
                let motion = f.motion.log().map_err(|e| e.at(&format!("{at}.motion")))?;
                IffdField::new(skeleton, f.radius, crate::math::falloff::Falloff::Poly { exponent: f.exponent }, motion)
                    .map_err(|e| e.at(&at))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(match self.blending {
            IffdBlendingName::Single => match <[IffdField; 1]>::try_from(fields) {
                Ok([f]) => Iffd::single(f),
                Err(_) => return Err(ParamError::invalid("blending", "`single` (eq. 44) takes exactly one field")),
            },
            IffdBlendingName::Profile => Iffd::blended(fields, IffdBlending::Profile),
            IffdBlendingName::Normalized => Iffd::blended(fields, IffdBlending::Normalized),
        })
    }
}

fn default_one() -> f64 {
    1.0
}
fn default_two() -> f64 {
    2.0
}

/// One wire (R, W, s, r).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WireSpec {
    /// The reference curve R's points.
    pub reference: Vec<[f64; 3]>,
    /// The wire curve W's points, as many as R's.
    pub wire: Vec<[f64; 3]>,
    /// The scale s about the curve (> 0, default 1: no bulge).
    #[serde(default = "default_one")]
    pub scale: f64,
    /// The radius of influence r (> 0); needed unless a holder curve sets it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// A holder (domain) curve, as many points as R: the radius at each point of R is its distance to the holder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holder: Option<Vec<[f64; 3]>>,
    /// Locators `{ t = 0..1, scale = .., radius = .. }` setting s and r along the wire (linear between them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub locators: Vec<LocatorSpec>,
}

/// A locator of a wire: s and/or r at the parameter t ∈ [0, 1] along it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LocatorSpec {
    /// Where along the wire: 0 at its first point, 1 at its last.
    pub t: f64,
    /// The scale s there (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// The radius r there (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
}

/// How wires combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WireBlendingName {
    /// Weights F_i^m: unmoved wires hold space as anchors (default, figure 26).
    #[default]
    Influence,
    /// Weights ‖Δp_i‖^m (figure 24).
    Displacement,
    /// Weights Π_{j≠i} ‖Δp_j‖^{−m}, defined where a wire does not move for m < 0 (figure 25).
    Product,
}

/// Parameters of `kind = "wires"` (survey §2.5.5; Singh and Fiume 1998).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WiresSpec {
    /// The wires.
    pub wires: Vec<WireSpec>,
    /// "catmull_rom" (default) or "polyline", for every curve.
    #[serde(default)]
    pub curve: CurveName,
    /// "influence" (default), "displacement" or "product".
    #[serde(default)]
    pub blending: WireBlendingName,
    /// The exponent m of the blending (default 2; use m < 0 with "product").
    #[serde(default = "default_two")]
    pub m: f64,
}

impl WiresSpec {
    /// The validated wires.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::blend::wires::Wires, ParamError> {
        use crate::blend::wires::{Locator, Wire, WireBlending, Wires};
        use crate::curve::Curve;
        let kind = self.curve.kind();
        let wires = self
            .wires
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let at = format!("wires[{i}]");
                let r = Curve::new(points("reference", &w.reference)?, kind)
                    .map_err(|e| e.at(&format!("{at}.reference")))?;
                let c = Curve::new(points("wire", &w.wire)?, kind).map_err(|e| e.at(&format!("{at}.wire")))?;
                let radius = match (w.radius, &w.holder) {
                    (Some(radius), _) => radius,
                    // Unused: the holder sets the radius.
                    (None, Some(_)) => 1.0,
                    (None, None) => {
                        return Err(ParamError::invalid(
                            &format!("{at}.radius"),
                            "a wire needs a radius of influence, or a holder curve",
                        ))
                    }
                };
                let mut wire = Wire::new(r, c, w.scale, radius).map_err(|e| e.at(&at))?;
                if let Some(h) = &w.holder {
                    let h = Curve::new(points("holder", h)?, kind).map_err(|e| e.at(&format!("{at}.holder")))?;
                    wire = wire.with_holder(h).map_err(|e| e.at(&at))?;
                }
                let locators: Vec<Locator> =
                    w.locators.iter().map(|l| Locator { t: l.t, scale: l.scale, radius: l.radius }).collect();
                wire.with_locators(&locators).map_err(|e| e.at(&at))
            })
            .collect::<Result<Vec<_>, ParamError>>()?;
        let m = self.m;
        Wires::new(
            wires,
            match self.blending {
                WireBlendingName::Influence => WireBlending::Influence { m },
                WireBlendingName::Displacement => WireBlending::Displacement { m },
                WireBlendingName::Product => WireBlending::Product { m },
            },
        )
    }
}

fn field(tool: &ToolSpec, lambda: f64, falloff: Profile) -> Result<Field, ParamError> {
    Ok(Field::new(SweepTool::try_from(tool).map_err(|e| e.at("tool"))?, positive("lambda", lambda)?)?
        .with_profile(falloff))
}

/// The path of a point under a motion, sampled.
fn motion_path(center: DVec3, motion: &MotionSpec) -> Option<Vec<DVec3>> {
    let log = motion.log().ok()?;
    Some(samples(48, |t| (log * t).exp_apply(center)))
}

/// A tool and the path its centre takes; `at` is the field path of the tool.
fn tool_handles(tool: &ToolSpec, motion: &MotionSpec, at: &str) -> Vec<Handle> {
    let mut h = Vec::new();
    if let Some(path) = motion_path(tool.center(), motion) {
        h.push(Handle::new(Role::Anchor, Shape::Polyline(path), format!("{at}motion")));
    }
    h.push(Handle::new(Role::Tool, tool.shape(), format!("{at}tool")));
    h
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

/// Direct-manipulation constraints as arrows, and the lattice's box.
fn constraint_handles(
    constraints: impl Iterator<Item = (DVec3, DVec3)>,
    origin: Option<[f64; 3]>,
    lengths: Option<[f64; 3]>,
    rotation_deg: Option<[f64; 3]>,
) -> Vec<Handle> {
    let mut h: Vec<Handle> = constraints
        .enumerate()
        .map(|(i, (p, d))| Handle::new(Role::Anchor, Shape::Arrow { from: p, to: p + d }, format!("constraints[{i}]")))
        .collect();
    if let Ok(b) = lattice_box(origin, lengths, rotation_deg) {
        let o = b.to_world(DVec3::ZERO);
        let edges = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| b.to_world(e) - o);
        h.push(Handle::new(Role::Anchor, Shape::Box { origin: o, edges }, "lengths"));
    }
    h
}

impl KindSpec for DmffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        self.technique()
    }
    fn handles(&self) -> Vec<Handle> {
        let c = self.constraints.iter().map(|c| (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5])));
        constraint_handles(c, self.origin, self.lengths, self.rotation_deg)
    }
}

impl KindSpec for DmffdSpaceTimeSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let c = self.constraints.iter().map(|c| (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[4], c[5], c[6])));
        constraint_handles(c, self.origin, self.lengths, self.rotation_deg)
    }
}

impl KindSpec for ScodefSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        self.constraints
            .iter()
            .enumerate()
            .flat_map(|(i, c)| {
                let (p, v) = (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5]));
                [
                    Handle::new(Role::Anchor, Shape::Ball { center: p, radius: c[6] }, format!("constraints[{i}]")),
                    Handle::new(Role::Anchor, Shape::Arrow { from: p, to: p + v }, format!("constraints[{i}]")),
                ]
            })
            .collect()
    }
}

impl KindSpec for DffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let Ok(d) = self.technique() else {
            return Vec::new();
        };
        // The Voronoi cells that serve as the lattice, cut at the control points' box
        // grown by 15%, and the moved points' vectors.
        let pts: Vec<DVec3> = self.points.iter().map(|p| DVec3::from_array(*p)).collect();
        let mut h = Vec::new();
        if let Some(b) = crate::Aabb::from_points(pts.iter().copied()) {
            let grow = 0.15 * (b.max() - b.min()).max_element().max(1e-9);
            let view = crate::Aabb::new(b.min() - DVec3::splat(grow), b.max() + DVec3::splat(grow));
            let cells = (0..pts.len())
                .flat_map(|i| d.voronoi_edges(i))
                .filter_map(|(a, b)| crate::handle::clip_segment(a, b, &view))
                .collect();
            h.push(Handle::new(Role::Reference, Shape::Segments(cells), "points"));
        }
        h.extend(pts.iter().zip(&self.displacements).enumerate().filter(|(_, (_, v))| **v != [0.0; 3]).map(
            |(i, (p, v))| {
                let shape = Shape::Arrow { from: *p, to: *p + DVec3::from_array(*v) };
                Handle::new(Role::Deformed, shape, format!("displacements[{i}]"))
            },
        ));
        h
    }
}

impl KindSpec for IffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h = Vec::new();
        for (i, f) in self.fields.iter().enumerate() {
            let pts: Vec<DVec3> = match &f.skeleton {
                SkeletonSpec::Point(p) => vec![DVec3::from_array(*p)],
                SkeletonSpec::Segment([a, b]) => vec![DVec3::from_array(*a), DVec3::from_array(*b)],
                SkeletonSpec::Polyline(p) => p.iter().map(|q| DVec3::from_array(*q)).collect(),
            };
            let at = format!("fields[{i}].skeleton");
            if let [p] = pts.as_slice() {
                h.push(Handle::new(Role::Anchor, Shape::Ball { center: *p, radius: f.radius }, at));
            } else {
                h.push(Handle::new(Role::Anchor, Shape::Polyline(pts), at));
            }
        }
        h
    }
}

impl KindSpec for WiresSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let kind = self.curve.kind();
        let mut h = Vec::new();
        for (i, w) in self.wires.iter().enumerate() {
            for (role, pts, name) in [(Role::Reference, &w.reference, "reference"), (Role::Deformed, &w.wire, "wire")] {
                if let Some(c) = crate::curve::spec::sampled(pts, kind, 64) {
                    h.push(Handle::new(role, Shape::Polyline(c), format!("wires[{i}].{name}")));
                }
            }
        }
        h
    }
}
