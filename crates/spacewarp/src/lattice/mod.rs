//! Lattice controls (survey §2.4): free-form deformation and its descendants.
//!
//! * [`Basis`] — Bernstein and uniform B-spline bases along one axis;
//! * [`Ffd`] — FFD on a box placed anywhere (§2.4.1, eq. 22–23), from control
//!   vectors or moved control points;
//! * [`Prm`] — PyGeM's `.prm` parameter files, read and written, and PyGeM's FFD.
//! * [`Effd`] — extended FFD: cells of 4³ control points placed anywhere (§2.4.2, eq. 24);
//! * [`gain_dodgson`], [`certify`] — foldover tests (§2.4.3); the repair that
//!   refits by DMFFD is [`crate::blend::Repaired`].
//! * [`Sffd`] — FFD on lattices of arbitrary topology by volumetric subdivision (§2.4.4);
//! * [`Sfd`] — scalar-field guided deformation of a surface (§2.4.5, eq. 25–32).

pub(crate) mod basis;
pub(crate) mod effd;
pub(crate) mod ffd;
pub(crate) mod foldover;
pub(crate) mod prm;
pub(crate) mod sfd;
pub(crate) mod sffd;

pub use basis::{AxisBasis, Basis, BasisName, Values, MAX_CONTROL_POINTS, MAX_ORDER};
pub use effd::{Effd, EffdSpec};
pub use ffd::{Ffd, FfdSpec, LatticeBox};
pub use foldover::{certify, gain_dodgson, Fold, Test};
pub use prm::{Prm, PrmError};
pub use sfd::{AnimatedField, Sfd, SfdFieldSpec, SfdReport, SfdSpec};
pub use sffd::{hexahedron_faces, Sffd, SffdSpec, MAX_CELLS, MAX_LEVELS};
