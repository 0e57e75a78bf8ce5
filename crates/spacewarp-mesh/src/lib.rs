//! Triangle meshes and point sets for spacewarp.
//!
//! * [`Mesh`] — an indexed triangle mesh with f64 positions and optional unit
//!   vertex normals (a point set has no faces); [`Mesh::deform`] moves it by any
//!   [`spacewarp::Deformation`], evaluating only the vertices inside the
//!   deformation's support, with normals by the co-matrix of the Jacobian (eq. 2).
//! * [`primitives`] — the survey's superellipsoid, spheres, a plane, a box and the
//!   U-shape of figure 35, watertight and consistently oriented.
//! * [`measure`] — area, volume, edge lengths, closed and manifold tests and the
//!   count of self-intersecting face pairs (an R-tree and exact predicates).
//! * [`io`] — OBJ, PLY, STL, OFF, GLB and XYZ, read and written; LAS and LAZ read.
//! * [`stream`] — point files (XYZ, PLY, LAS, LAZ) deformed a chunk at a time,
//!   in bounded memory whatever their size.
//! * [`volume`] — volume meshes (VTK `.vtk`/`.vtu`, Gmsh `.msh`): every cell
//!   type read and written back with its data, and the cell-quality
//!   certificate (scaled Jacobians, inverted cells).
//! * [`adaptive`] — the surface that splits and collapses its edges between the
//!   steps of a deformation (survey §3.2).
//!
//! ```
//! use spacewarp_mesh::{primitives, measure};
//! use spacewarp::recipe::Recipe;
//! let mut m = primitives::icosphere(1.0, 3);
//! let twist = Recipe::from_toml("[[deform]]\nkind = \"twist\"\nrange = [-1.0, 1.0]\nangle_deg = 90.0")?.build()?;
//! let before = measure::volume(&m);
//! let stats = m.deform(&twist);
//! assert_eq!(stats.touched, m.vertex_count());
//! // A twist preserves volume; the mesh's flat triangles nearly do.
//! assert!((measure::volume(&m) / before - 1.0).abs() < 1e-2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Written here rather than taken from a crate: the text readers (OBJ, OFF, XYZ,
//! PLY, STL), because every error must name its line or byte offset, coordinates
//! must stay f64 and NaN must be refused, which `tobj`, `ply-rs` and `stl_io` do
//! not do; the GLB writer (a few lines of JSON next to the binary chunk). GLB
//! files are read with `gltf`, spatial queries use `rstar` and the exact
//! predicates come from `robust`.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
// Tests compare with the platform's own libm: an independent reference.
#![cfg_attr(test, allow(clippy::disallowed_methods))]

pub mod adaptive;
#[doc(hidden)]
pub mod fuzz;
pub mod io;
pub mod measure;
mod mesh;
pub mod primitives;
pub mod run;
pub mod stream;
#[cfg(feature = "volume")]
pub mod volume;

pub use mesh::{neighbours, DeformStats, Mesh, MeshError, Surface, Topology};
