//! Volume meshes — tetrahedra, hexahedra, wedges, pyramids and every other
//! cell of VTK and Gmsh files — read, deformed and written back with all
//! they carry, and certified cell by cell ([`quality`]).
//!
//! A space deformation moves the points of a volume mesh as it moves any
//! point; the cells keep their nodes. What a CFD or FE engineer needs on top
//! is the guarantee that no cell turned inside out, which [`Certificate`]
//! gives after the move.
//!
//! Formats, by extension:
//! * `.vtk`: VTK legacy unstructured grids, ASCII or binary, versions up to
//!   5.1. Read by a forward reader of our own (`volume/legacy.rs`), which also writes
//!   a file back over itself: only its points change, every other byte
//!   (cells, types, point and cell data, whatever follows) is the file's.
//!   `vtkio` reads the whole file as well, to check its data sections, and
//!   converts it to `.vtu`; it writes the meshes made in memory;
//! * `.vtu`: VTK XML unstructured grids (inline, base64 or appended data,
//!   zlib-compressed or not), with `vtkio`;
//! * `.msh`: Gmsh 4.1, ASCII or binary. Read and written here: `mshio`, the
//!   crate for this format, writes nothing, refuses parametric nodes and
//!   drops the node tags of densely numbered files, which rewriting a file
//!   needs. Every section but `$Nodes` (entities, physical names, elements,
//!   node and element data, anything unknown) is written back byte for byte,
//!   and `$Nodes` keeps its blocks, tags and parametric coordinates.
//!
//! Point and cell data (VTK attributes, Gmsh `$NodeData`) are kept as they
//! came: a deformation moves points, and what the data mean (a pressure, a
//! displacement) is not the toolkit's to transform. VTK files keep their
//! points' precision: a single-precision file is written in single precision.
//! Writes are atomic and a file is written in its own format (`.vtk` and
//! `.vtu` convert into each other).
//!
//! [`deform_file`] deforms a Gmsh or VTK legacy file as it streams,
//! certifying each cell as it is read; [`VolumeMesh`] holds a whole file, for
//! every format.

mod airfoil;
mod forward;
mod gmsh;
mod legacy;
pub mod quality;
mod stream;
mod vtk;

#[cfg(test)]
mod tests;

pub use airfoil::{airfoil_grid, AirfoilGrid};
pub use quality::{scaled_jacobian, Certificate, Shape, Summary};
pub use stream::{deform_file, streams, Streamed};

use crate::io::{Location, ReadError, WriteError};
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::Path;

/// A volume-mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VolumeFormat {
    /// VTK legacy (`.vtk`).
    VtkLegacy,
    /// VTK XML unstructured grid (`.vtu`).
    Vtu,
    /// Gmsh 4.1 (`.msh`).
    Gmsh,
}

impl VolumeFormat {
    /// The format of a path's extension (case-insensitive), if a volume one.
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "vtk" => Self::VtkLegacy,
            "vtu" => Self::Vtu,
            "msh" => Self::Gmsh,
            _ => return None,
        })
    }

    /// The extensions, for messages.
    pub const EXTENSIONS: &'static str = ".vtk, .vtu, .msh";
}

/// The type of a cell: its name, the linear shape of its corners, and where
/// in its node list those corners are, in [`quality`]'s order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CellKind {
    /// meshio's name of the type (`tetra`, `hexahedron20`, `wedge`, …), or the
    /// format's own for types meshio does not name.
    pub name: String,
    /// The linear shape of its corners.
    pub shape: Shape,
    /// The corners' positions in the cell's node list, in the order of
    /// [`quality`]; empty for shapes not measured.
    pub corners: Vec<usize>,
}

impl CellKind {
    fn new(name: impl Into<String>, shape: Shape) -> Self {
        let corners = if shape.is_volume() { (0..shape.corners()).collect() } else { Vec::new() };
        Self { name: name.into(), shape, corners }
    }

    fn with_corners(mut self, corners: &[usize]) -> Self {
        self.corners = corners.to_vec();
        self
    }

    /// The scaled Jacobian of a cell of this kind with `nodes` over `points`;
    /// `None` where the kind is not measured or a corner is missing.
    #[must_use]
    pub fn measure(&self, nodes: &[usize], points: &[DVec3]) -> Option<f64> {
        if self.corners.is_empty() || self.corners.len() > 8 {
            return None;
        }
        let mut corners = [DVec3::ZERO; 8];
        for (c, &j) in corners.iter_mut().zip(&self.corners) {
            *c = *points.get(*nodes.get(j)?)?;
        }
        scaled_jacobian(self.shape, &corners[..self.corners.len()])
    }
}

/// The cells of a mesh: a type table and, per cell, its type and nodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Cells {
    pub kinds: Vec<CellKind>,
    /// Per cell, an index into `kinds`.
    pub kind: Vec<u32>,
    /// Cell i's nodes are `nodes[offsets[i]..offsets[i + 1]]`.
    pub offsets: Vec<usize>,
    pub nodes: Vec<usize>,
}

impl Cells {
    fn new() -> Self {
        Self { offsets: vec![0], ..Self::default() }
    }

    /// The index of `kind` in the table, added if new.
    fn kind_index(&mut self, kind: &CellKind) -> u32 {
        match self.kinds.iter().position(|k| k == kind) {
            Some(i) => i as u32,
            None => {
                self.kinds.push(kind.clone());
                (self.kinds.len() - 1) as u32
            }
        }
    }

    fn push(&mut self, kind: u32, nodes: impl IntoIterator<Item = usize>) {
        self.kind.push(kind);
        self.nodes.extend(nodes);
        self.offsets.push(self.nodes.len());
    }

    fn len(&self) -> usize {
        self.kind.len()
    }
}

/// Where the mesh came from, to write it back with all it carries.
#[derive(Clone, Debug)]
enum Source {
    Vtk(vtk::VtkSource),
    Gmsh(gmsh::GmshSource),
}

/// A volume mesh read from a file: its points, its cells, and everything
/// else the file holds, kept for writing it back.
#[derive(Clone, Debug)]
pub struct VolumeMesh {
    points: Vec<DVec3>,
    cells: Cells,
    format: VolumeFormat,
    source: Source,
}

impl VolumeMesh {
    /// Reads the volume mesh in `path`, in the format of its extension.
    ///
    /// # Errors
    /// A [`ReadError`] naming the file, and the line or byte where it is known.
    pub fn read(path: &Path) -> Result<Self, ReadError> {
        let fail = |location, message: String| ReadError { path: path.to_path_buf(), location, message };
        let format = VolumeFormat::from_path(path).ok_or_else(|| {
            fail(Location::File, format!("not a volume mesh: use one of {}", VolumeFormat::EXTENSIONS))
        })?;
        let bytes = std::fs::read(path).map_err(|e| fail(Location::File, format!("cannot read: {e}")))?;
        Self::from_bytes(&bytes, format, path)
    }

    /// Reads a volume mesh from `bytes` in `format`; `name` is used in errors.
    ///
    /// # Errors
    /// As [`VolumeMesh::read`].
    pub fn from_bytes(bytes: &[u8], format: VolumeFormat, name: &Path) -> Result<Self, ReadError> {
        let fail = |(location, message): (Location, String)| ReadError { path: name.to_path_buf(), location, message };
        if bytes.is_empty() {
            return Err(fail((Location::File, "the file is empty".into())));
        }
        let (points, cells, source) = match format {
            VolumeFormat::VtkLegacy | VolumeFormat::Vtu => {
                let (p, c, s) = vtk::read(bytes, format).map_err(fail)?;
                (p, c, Source::Vtk(s))
            }
            VolumeFormat::Gmsh => {
                let (p, c, s) = gmsh::read(bytes).map_err(fail)?;
                (p, c, Source::Gmsh(s))
            }
        };
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(fail((Location::File, format!("point {i} (counted from 0) is not finite: {}", points[i]))));
        }
        let n = points.len();
        if let Some(k) =
            (0..cells.len()).find(|&k| cells.nodes[cells.offsets[k]..cells.offsets[k + 1]].iter().any(|&v| v >= n))
        {
            return Err(fail((
                Location::File,
                format!("cell {k} (counted from 0) names a point past the {n} points of the file"),
            )));
        }
        Ok(Self { points, cells, format, source })
    }

    /// A new mesh of `points` and `cells`, each a meshio cell name (VTK's
    /// node order: `tetra`, `hexahedron`, `wedge`, `pyramid`, `triangle`, …)
    /// and its node indices. It is written as VTK (`.vtu` or `.vtk`, binary).
    ///
    /// # Errors
    /// An unknown name, a node past the points, or a point that is not finite.
    pub fn new(points: Vec<DVec3>, cells: &[(&str, Vec<usize>)]) -> Result<Self, String> {
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(format!("point {i} (counted from 0) is not finite: {}", points[i]));
        }
        let mut types = Vec::with_capacity(cells.len());
        let mut table = Cells::new();
        let (mut connectivity, mut offsets) = (Vec::new(), Vec::with_capacity(cells.len()));
        for (i, (name, nodes)) in cells.iter().enumerate() {
            let t = vtk::cell_type(name).ok_or_else(|| format!("cell {i}: unknown cell type `{name}`"))?;
            if let Some(&n) = nodes.iter().find(|&&n| n >= points.len()) {
                return Err(format!("cell {i} names point {n}, past the {} points", points.len()));
            }
            types.push(t);
            let k = table.kind_index(&vtk::kind(t));
            table.push(k, nodes.iter().copied());
            connectivity.extend(nodes.iter().map(|&n| n as u64));
            offsets.push(connectivity.len() as u64);
        }
        let source = vtk::VtkSource::new(points.len(), types, connectivity, offsets);
        Ok(Self { points, cells: table, format: VolumeFormat::Vtu, source: Source::Vtk(source) })
    }

    /// The file format it was read from.
    #[must_use]
    pub fn format(&self) -> VolumeFormat {
        self.format
    }

    /// The points.
    #[must_use]
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// The number of cells (of every dimension).
    #[must_use]
    pub fn cell_count(&self) -> usize {
        self.cells.len()
    }

    /// Cell `i`'s type and node indices.
    #[must_use]
    pub fn cell(&self, i: usize) -> Option<(&CellKind, &[usize])> {
        let k = *self.cells.kind.get(i)? as usize;
        Some((&self.cells.kinds[k], &self.cells.nodes[self.cells.offsets[i]..self.cells.offsets[i + 1]]))
    }

    /// The number of cells of each type, by name.
    #[must_use]
    pub fn cell_counts(&self) -> BTreeMap<String, usize> {
        let mut per_kind = vec![0usize; self.cells.kinds.len()];
        for &k in &self.cells.kind {
            per_kind[k as usize] += 1;
        }
        let mut out = BTreeMap::new();
        for (kind, n) in self.cells.kinds.iter().zip(per_kind) {
            *out.entry(kind.name.clone()).or_insert(0) += n;
        }
        out.retain(|_, n| *n > 0);
        out
    }

    /// The cell-quality certificate of the mesh as it is.
    #[must_use]
    pub fn certificate(&self) -> Certificate {
        let c = &self.cells;
        let scaled: Vec<Option<f64>> = (0..c.len())
            .map(|i| c.kinds[c.kind[i] as usize].measure(&c.nodes[c.offsets[i]..c.offsets[i + 1]], &self.points))
            .collect();
        Certificate::from_scaled(scaled)
    }

    /// Moves the points by `f`, every result checked; on error nothing changes.
    ///
    /// # Errors
    /// [`spacewarp::NonFinite`] for the first point sent to a non-finite position.
    pub fn deform(&mut self, f: &dyn spacewarp::Deformation) -> Result<(), spacewarp::NonFinite> {
        self.points = spacewarp::apply_checked(f, &self.points)?;
        Ok(())
    }

    /// Replaces the points (as many as there are).
    ///
    /// # Errors
    /// A message when the count differs or a point is not finite.
    pub fn set_points(&mut self, points: Vec<DVec3>) -> Result<(), String> {
        if points.len() != self.points.len() {
            return Err(format!("{} points given for a mesh of {}", points.len(), self.points.len()));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(format!("point {i} (counted from 0) is not finite: {}", points[i]));
        }
        self.points = points;
        Ok(())
    }

    /// The file's bytes in `format` (its own, or the other VTK one).
    ///
    /// # Errors
    /// A format the mesh cannot be written in, or an encoding failure.
    pub fn to_bytes(&self, format: VolumeFormat) -> Result<Vec<u8>, String> {
        match (&self.source, format) {
            (Source::Vtk(s), VolumeFormat::VtkLegacy | VolumeFormat::Vtu) => s.write(&self.points, format),
            (Source::Gmsh(s), VolumeFormat::Gmsh) => s.write(&self.points),
            (Source::Vtk(_), VolumeFormat::Gmsh) | (Source::Gmsh(_), _) => Err(format!(
                "a {} mesh is written to its own format: its cell and data layout has no exact equivalent in the other",
                match self.format {
                    VolumeFormat::Gmsh => "Gmsh (.msh)",
                    _ => "VTK (.vtk, .vtu)",
                }
            )),
        }
    }

    /// Writes the mesh to `path`, in the format of its extension, atomically.
    ///
    /// # Errors
    /// As [`VolumeMesh::to_bytes`], or an I/O failure, naming the file; the
    /// target is left as it was.
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        let fail = |m: String| WriteError { path: path.display().to_string(), message: m };
        let format = VolumeFormat::from_path(path)
            .ok_or_else(|| fail(format!("not a volume mesh format: use one of {}", VolumeFormat::EXTENSIONS)))?;
        let bytes = self.to_bytes(format).map_err(fail)?;
        crate::io::write_atomic(path, &bytes)
    }
}

/// Whether `path` names a volume mesh by its extension.
#[must_use]
pub fn is_volume(path: &Path) -> bool {
    VolumeFormat::from_path(path).is_some()
}

/// The cell kind of a meshio name (VTK's node order), for callers that give
/// cells by name (Python's `cell_quality`).
#[must_use]
pub fn kind_of_name(name: &str) -> Option<CellKind> {
    vtk::kind_of_name(name)
}
