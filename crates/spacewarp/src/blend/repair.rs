//! The Gain–Dodgson repair of a direct-manipulation FFD (survey §2.4.3 with
//! §2.5.1): where the fitted FFD may fold (by a [`Test`] of
//! [`crate::lattice::foldover`]), the constraints are split in halves and each
//! half fitted again, recursively, into a sequence of foldover-free steps.
//! It lives with DMFFD because it refits by DMFFD; the tests it uses are the
//! lattice family's. The `dmffd` kind's spec is here too, beside the
//! [`Repaired`] steps it builds (the space-time kind's is in `dmffd.rs`).

use crate::blend::dmffd::{self, constraint_handles, dmffd_template, DmffdBasisName};
use crate::error::finite3;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::lattice::basis::default_degree;
use crate::lattice::ffd::{lattice_box, Ffd};
use crate::lattice::foldover::{self, Test};
use crate::{Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Why a repair did not finish.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RepairError {
    /// A piece could not be fitted (a constraint outside the box, say).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Still folding after halving `depth` times.
    #[error("the deformation still folds after {depth} halvings ({steps} steps); reduce the displacements or refine the lattice")]
    NotConverged {
        /// The halvings tried.
        depth: usize,
        /// The steps made so far.
        steps: usize,
    },
}

/// The deepest halving [`repair`] tries: 2^12 = 4096 steps at most.
pub const MAX_DEPTH: usize = 12;

/// A foldover-free sequence of FFDs whose composition meets the constraints
/// of a direct-manipulation FFD: a stepped deformation.
pub type Repaired = crate::combine::Steps<Ffd>;

/// Fits the constraints (p_i, v_i) on `template`'s lattice (the
/// direct-manipulation FFD of [`dmffd::fit`]) and, where the result may fold,
/// halves the constraints recursively (see the module docs).
///
/// # Errors
/// A constraint the lattice cannot take, or no foldover-free split within
/// [`MAX_DEPTH`] halvings.
pub fn repair(template: &Ffd, constraints: &[(DVec3, DVec3)], test: Test) -> Result<Repaired, RepairError> {
    repair_with(template, constraints, test, dmffd::Unknowns::ControlVectors)
}

/// [`repair`], each step fitted with the minimum norm over `unknowns`.
///
/// # Errors
/// As [`repair`].
pub fn repair_with(
    template: &Ffd,
    constraints: &[(DVec3, DVec3)],
    test: Test,
    unknowns: dmffd::Unknowns,
) -> Result<Repaired, RepairError> {
    let mut steps = Vec::new();
    split(template, constraints, 0, test, unknowns, &mut steps)?;
    Ok(Repaired::from_parts(steps, ()))
}

/// Fits, and halves the constraints again where the fit may fold.
fn split(
    template: &Ffd,
    constraints: &[(DVec3, DVec3)],
    depth: usize,
    test: Test,
    unknowns: dmffd::Unknowns,
    out: &mut Vec<Ffd>,
) -> Result<(), RepairError> {
    let f = dmffd::fit_with(template, constraints, unknowns)?;
    if test.passes(&f) {
        out.push(f);
        return Ok(());
    }
    if depth >= MAX_DEPTH {
        return Err(RepairError::NotConverged { depth, steps: out.len() });
    }
    let first: Vec<_> = constraints.iter().map(|&(p, v)| (p, v * 0.5)).collect();
    split(template, &first, depth + 1, test, unknowns, out)?;
    let second: Vec<_> = constraints.iter().map(|&(p, v)| (p + v * 0.5, v * 0.5)).collect();
    split(template, &second, depth + 1, test, unknowns, out)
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
            RepairName::None => {
                return Ok(Box::new(crate::blend::dmffd::DmffdFit::new(&template, &constraints, unknowns)?))
            }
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

impl KindSpec for DmffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        self.technique()
    }
    fn handles(&self) -> Vec<Handle> {
        let c = self.constraints.iter().map(|c| (DVec3::new(c[0], c[1], c[2]), DVec3::new(c[3], c[4], c[5])));
        constraint_handles(c, self.origin, self.lengths, self.rotation_deg)
    }
}
