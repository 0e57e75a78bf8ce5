//! Lattice controls (survey §2.4): free-form deformation and its descendants.
//!
//! * [`basis`] — Bernstein and uniform B-spline bases along one axis;
//! * [`ffd`] — FFD on a box placed anywhere (§2.4.1, eq. 22–23), from control
//!   vectors or moved control points;
//! * [`prm`] — PyGeM's `.prm` parameter files, read and written, and PyGeM's FFD.
//! * [`effd`] — extended FFD: cells of 4³ control points placed anywhere (§2.4.2, eq. 24);
//! * [`foldover`] — foldover tests and the Gain–Dodgson repair (§2.4.3).
//! * [`sffd`] — FFD on lattices of arbitrary topology by volumetric subdivision (§2.4.4);
//! * [`sfd`] — scalar-field guided deformation of a surface (§2.4.5, eq. 25–32).

pub mod basis;
pub mod effd;
pub mod ffd;
pub mod foldover;
pub mod prm;
pub mod sfd;
pub mod sffd;
pub mod spec;
