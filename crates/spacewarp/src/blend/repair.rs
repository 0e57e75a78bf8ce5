//! The Gain–Dodgson repair of a direct-manipulation FFD (survey §2.4.3 with
//! §2.5.1): where the fitted FFD may fold (by a [`Test`] of
//! [`crate::lattice::foldover`]), the constraints are split in halves and each
//! half fitted again, recursively, into a sequence of foldover-free steps.
//! It lives with DMFFD because it refits by DMFFD; the tests it uses are the
//! lattice family's.

use crate::blend::dmffd;
use crate::lattice::ffd::Ffd;
use crate::lattice::foldover::Test;
use crate::ParamError;
use glam::DVec3;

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
