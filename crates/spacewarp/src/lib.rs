//! Space deformations for shape modeling.
//!
//! A space deformation maps space onto space, so it applies to any shape
//! embedded in it. This crate implements the techniques catalogued by Angelidis
//! and Singh's survey *Space Deformations and their Application to Shape
//! Modeling*, each in its own module under the survey's taxonomy, all behind one
//! trait, [`Deformation`], and combined by one algebra ([`combine`]):
//!
//! * [`Deformation`] — apply a point, its Jacobian, its support, its inverse,
//!   batch evaluation of points and of (point, normal) pairs in parallel; normals
//!   follow the co-matrix of the Jacobian (eq. 2, [`comatrix`]).
//! * [`combine::Compose`] (eq. 1) and [`combine::Blend`] (eq. 3) combine any
//!   deformations; [`combine::Steps`] is every stepped technique (sweepers,
//!   swirling-sweepers, the DMFFD repair: many small steps, eq. 48); [`placement`] puts one written in its canonical frame (axis
//!   e_z, unit cube) anywhere.
//! * [`point`] — §2.1: Barr's twist, taper and bend; Blanc's pinch, mold and
//!   shear; Decaudin's inflation; Kurzion–Yagel's ray deflectors; Twister.
//! * [`lattice`] — §2.4: FFD on Bernstein and B-spline lattices (PyGeM's `.prm`
//!   files and FFD included), EFFD, foldover tests and the Gain–Dodgson repair,
//!   SFFD on lattices of arbitrary topology, SFD.
//! * [`curve`] — §2.2: polylines, Catmull–Rom splines, B-splines and Bézier
//!   curves with closest points by subdivision; Chang–Rockwood's generalized de
//!   Casteljau, axial deformation, blendeforming, skeleton-driven dynamics.
//! * [`surface`] — §2.3: SOFFD, and axial deformation along a reference surface.
//! * [`blend`] — §2.5: direct manipulation of FFD (with the space-time form),
//!   scodef and RBF interpolation, DFFD and inverse distance weighting, IFFD,
//!   wires, sweepers with ball, ellipsoid and mesh tools, simultaneous
//!   sweepers, swirls and the volume-preserving swirling-sweeper, on the
//!   closed-form screw logs of [`math::screw`].
//! * [`sensitivity`] — exact design sensitivities ∂(points)/∂(parameters)
//!   for the kinds linear in their parameters (FFD): the sparse weights matrix
//!   and its products, for shape optimisation.
//! * [`recipe`] — the recipe document and the registry: the serde
//!   description of every kind, as read from TOML, one line per kind
//!   ([`recipe::CATALOGUE`] lists them with their parameters). Each kind's
//!   parameters (`point::TwistSpec`, …), their conversion into the technique
//!   and their [`handle`]s, the control structures every front end draws and
//!   drags, live in the technique's own file.
//!
//! Dependencies run one way (a test parses every file and resolves every path
//! it names): the shared core ([`Deformation`], [`combine`], [`placement`],
//! [`handle`], [`motion`], [`tool`], [`math`], and what several kinds'
//! parameters share) uses no family; a family uses the core and the families
//! before it in the survey's order (point, curve, surface, lattice, blend);
//! only [`recipe`] sees them all.
//!
//! ```
//! use spacewarp::{Deformation, recipe::Recipe};
//! use glam::DVec3;
//! let f = Recipe::from_toml(r#"
//!     [[deform]]
//!     kind = "bend"
//!     range = [0.0, 1.0]
//!     angle_deg = 90.0
//! "#)?.build()?;
//! let mut points = vec![DVec3::new(0.0, 0.0, 1.0); 1000];
//! f.apply_slice(&mut points);
//! let rho = 2.0 / std::f64::consts::PI;
//! assert!((points[0] - DVec3::new(rho, 0.0, rho)).length() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Conventions: `f64` throughout, `glam`'s `DVec3`/`DMat3`; angles are radians
//! in the API and degrees in recipes; parameters are validated when a
//! deformation is built ([`ParamError`]), after which evaluation cannot fail.
//! Every kind is defined everywhere in space (a point outside a lattice's
//! cells or a tool's reach is left as it is); what can still give a
//! non-finite point is arithmetic overflow, a point sent beyond the range of
//! `f64` by parameters that allow it (a taper by 10³⁰⁰). Every front end
//! refuses such a result the same way, with [`NonFinite`] naming the point
//! ([`apply_checked`], `spacewarp_mesh::Mesh::try_deform`).
//!
//! Written here rather than taken from a crate: the deformations themselves
//! (with the volumetric subdivision of SFFD), a branch-free sine/cosine kernel
//! for the batch paths of twist and bend (the standard library's is a scalar
//! call the compiler cannot vectorise), and the reader of PyGeM's `.prm`
//! dialect of INI (it must report line numbers and no maintained crate reads
//! its continuation lines); the Voronoi cells and natural-neighbour volumes of
//! DFFD (Rust's maintained Delaunay crates are planar); and the skeleton
//! lattice's hexahedral elements with their matrix-free conjugate gradients
//! (the stiffness, turned into the bones' frames, changes every step, and is
//! applied cell by cell instead of assembled); and a copy by non-temporal
//! stores ([`math::simd::stream_copy`], the crate's one `unsafe`: `std::arch`
//! has no safe form, and no maintained crate offers one); the sensitivities'
//! compressed-row matrix (three arrays, handed to `scipy.sparse` as they are,
//! with no sparse-algebra dependency in the browser's build). Linear algebra beyond 3×3 (the
//! pseudo-inverse of direct manipulation, small solves) is `nalgebra`'s;
//! spatial queries are `rstar`'s.
//!
//! # Throughput
//! The current figures, each with the command that measures it, are in the
//! README's Speed section; every measurement behind them, the criterion
//! benchmarks (`cargo bench -p spacewarp --bench point`, `lattice`, `blend`,
//! `curve`, `real`) among them, is in `docs/speed.md`, with the SIMD path
//! each used.
//!
//! Twist and bend use a branch-free batch sine/cosine; the translate and
//! discontinuous deflectors solve their shape maps by Newton iterations run side
//! by side on groups of 8 points.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
// Tests compare with the platform's own libm: an independent reference.
#![cfg_attr(test, allow(clippy::disallowed_methods))]

mod aabb;
pub mod blend;
pub mod combine;
pub mod curve;
mod deformation;
mod error;
pub mod handle;
mod kind;
pub mod lattice;
pub mod mask;
pub mod math;
pub mod motion;
pub mod placement;
pub mod point;
pub mod recipe;
pub mod sensitivity;
mod spec;
pub mod surface;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod tool;

pub use aabb::Aabb;
pub use deformation::{
    apply_checked, central_difference, comatrix, deform_normal, first_non_finite, in_support, Deformation, Identity,
    LengthMismatch, Linear, NonFinite, Stepped, SurfaceDeformation, SurfaceView, CHUNK,
};
pub use error::ParamError;

// The techniques, flat (each family's module has them all, with their
// parameter types): files can move without breaking users. Every kind's
// technique comes from its registry line; the types beside them are listed.
pub use blend::Wire;
pub use curve::{Curve, CurveKind, SkeletonFrames};
pub use lattice::{LatticeBox, Prm};
pub use recipe::techniques::*;
pub use surface::ControlSurface;
