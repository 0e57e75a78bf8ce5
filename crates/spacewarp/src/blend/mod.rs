//! Blendable controls (survey §2.5): handles placed anywhere and blended freely.
//! So far: direct manipulation of FFD (§2.5.1), scodef (§2.5.2), DFFD (§2.5.3), IFFD (§2.5.4), sweepers (§2.5.6) and
//! swirling-sweepers (§2.5.7), wires (§2.5.5); beside scodef and DFFD, the scattered-data interpolations of
//! PyGeM: RBF with an affine part and inverse distance weighting.

pub(crate) mod dffd;
pub(crate) mod dmffd;
pub(crate) mod idw;
pub(crate) mod iffd;
pub(crate) mod rbf;
pub(crate) mod scodef;
pub(crate) mod sweeper;
pub(crate) mod sweepers;
pub use crate::math::swirl::Swirl;
pub(crate) mod repair;
pub(crate) mod swirling_sweeper;
pub(crate) mod wires;

pub use dffd::{Continuity, ContinuityName, Dffd, DffdSpec, Gradients, GradientsName, MAX_CONTROL_POINTS};
pub use dmffd::{fit, fit_with, DmffdBasisName, DmffdSpaceTime, DmffdSpaceTimeSpec, Unknowns, MAX_SYSTEM};
pub use idw::{Idw, IdwSpec, IdwWeights, IdwWeightsName, MAX_IDW_POINTS};
pub use iffd::{Iffd, IffdBlending, IffdBlendingName, IffdField, IffdFieldSpec, IffdSpec, Skeleton, SkeletonSpec};
pub use rbf::{KernelName, Rbf, RbfKernel, RbfSolver, RbfSpec, MAX_RBF_POINTS, MAX_SPARSE_RBF_POINTS, SPARSE_FROM};
pub use repair::{repair, repair_with, DmffdSpec, RepairError, RepairName, Repaired, MAX_DEPTH};
pub use scodef::{phi, Scodef, ScodefSpec, MAX_CONSTRAINTS};
pub use sweeper::{choose_steps, step_bound, steps_for, Sweeper, SweeperSpec, SweeperStep, MAX_STEPS};
pub use sweepers::{Blending, Mirror, MirrorSpec, Sweepers, SweepersSpec, SweepersStep, ToolMotionSpec};
pub use swirling_sweeper::{SwirlMethod, SwirlRing, SwirlSpec, SwirlingSweeper, SwirlingSweeperSpec, MAX_SWIRLS};
pub use wires::{Locator, LocatorSpec, Wire, WireBlending, WireBlendingName, WireSpec, Wires, WiresSpec};
