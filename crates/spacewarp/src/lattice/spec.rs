//! Recipe kinds of the lattice controls (survey §2.4): their parameters as
//! written in recipes, their conversion into the techniques of this folder,
//! and their handles.

use crate::error::{finite3, index, points};
use crate::handle::{Handle, Role, Shape};
use crate::kind::{Files, KindSpec};
use crate::lattice::basis::Basis;
use crate::lattice::ffd::{Ffd, LatticeBox};
use crate::lattice::prm::Prm;
use crate::motion::MotionSpec;
use crate::{Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The basis of a lattice, by name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BasisName {
    /// Bernstein polynomials (Sederberg–Parry, PyGeM): every control point reaches everywhere.
    #[default]
    Bernstein,
    /// Clamped uniform B-splines of `degree` (Griessmair–Purgathofer): local control.
    Bspline,
}

impl BasisName {
    /// The basis, with `degree` for B-splines.
    #[must_use]
    pub fn with_degree(self, degree: usize) -> Basis {
        match self {
            Self::Bernstein => Basis::Bernstein,
            Self::Bspline => Basis::BSpline { degree },
        }
    }
}

pub(crate) fn default_degree() -> usize {
    3
}

/// The box of the optional recipe fields, with their defaults.
pub(crate) fn lattice_box(
    origin: Option<[f64; 3]>,
    lengths: Option<[f64; 3]>,
    rotation_deg: Option<[f64; 3]>,
) -> Result<LatticeBox, ParamError> {
    let origin = finite3("origin", origin.unwrap_or([0.0; 3]))?;
    let lengths = finite3("lengths", lengths.unwrap_or([1.0; 3]))?;
    LatticeBox::from_degrees(origin, lengths, rotation_deg.unwrap_or([0.0; 3]))
}

/// Parameters of `kind = "ffd"` (survey §2.4.1, eq. 22–23).
///
/// The box is either read from a PyGeM parameter file (`prm`) or given by
/// `origin`, `lengths`, `rotation_deg` and `control_points`. The control
/// vectors come from the file, from `displacements` (PyGeM's units: fractions
/// of the box lengths, along the box's own axes) or from `moved` control
/// points (world positions); entries left out are zero.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FfdSpec {
    /// A PyGeM `.prm` file (box and weights), relative to the recipe. Excludes
    /// the box fields and `displacements`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prm: Option<String>,
    /// The corner of control point (0, 0, 0), also the centre of rotation (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<[f64; 3]>,
    /// Edge lengths along the box's own axes, each > 0 (default [1, 1, 1]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lengths: Option<[f64; 3]>,
    /// Rotation angles about x, y and z in degrees, R = Rx·Ry·Rz as in PyGeM (default [0, 0, 0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<[f64; 3]>,
    /// Control points along the box's x, y and z (default [3, 3, 3]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_points: Option<[usize; 3]>,
    /// `[i, j, k, dx, dy, dz]`: the vector of control point (i, j, k) in box units.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub displacements: Vec<[f64; 6]>,
    /// `[i, j, k, x, y, z]`: control point (i, j, k) moved to the world position (x, y, z).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub moved: Vec<[f64; 6]>,
    /// "bernstein" (default) or "bspline".
    #[serde(default)]
    pub basis: BasisName,
    /// The B-spline degree (1–15, default 3); ignored for Bernstein.
    #[serde(default = "default_degree")]
    pub degree: usize,
}

impl FfdSpec {
    /// Replaces `prm` by the box and weights of the file's text.
    ///
    /// # Errors
    /// The file's error, or box fields given beside the file.
    pub fn fill_from_prm(&mut self, text: &str) -> Result<(), String> {
        let given = [
            ("origin", self.origin.is_some()),
            ("lengths", self.lengths.is_some()),
            ("rotation_deg", self.rotation_deg.is_some()),
            ("control_points", self.control_points.is_some()),
            ("displacements", !self.displacements.is_empty()),
        ];
        if let Some((name, _)) = given.iter().find(|g| g.1) {
            return Err(format!("`{name}` cannot be given with `prm`: the file holds the box and its weights"));
        }
        let p = Prm::parse(text).map_err(|e| e.to_string())?;
        self.origin = Some(p.origin);
        self.lengths = Some(p.lengths);
        self.rotation_deg = Some(p.rotation_deg);
        self.control_points = Some(p.control_points);
        let [_, ny, nz] = p.control_points;
        self.displacements =
            p.mu.iter()
                .enumerate()
                .filter(|(_, m)| **m != DVec3::ZERO)
                .map(|(n, m)| [(n / (ny * nz)) as f64, ((n / nz) % ny) as f64, (n % nz) as f64, m.x, m.y, m.z])
                .collect();
        self.prm = None;
        Ok(())
    }

    /// The box these parameters describe.
    ///
    /// # Errors
    /// An unloaded `prm`, non-finite values or lengths ≤ 0.
    pub fn lattice(&self) -> Result<LatticeBox, ParamError> {
        if let Some(file) = &self.prm {
            return Err(ParamError::invalid("prm", format!("`{file}` was not read (see Recipe::load_files)")));
        }
        lattice_box(self.origin, self.lengths, self.rotation_deg)
    }

    /// The basis choice.
    #[must_use]
    pub fn basis(&self) -> Basis {
        self.basis.with_degree(self.degree)
    }

    /// The validated FFD.
    ///
    /// # Errors
    /// The first invalid field: the box, the counts, an index that is not an
    /// integer in range, a non-finite vector or position.
    pub fn technique(&self) -> Result<Ffd, ParamError> {
        let lattice = self.lattice()?;
        let counts = self.control_points.unwrap_or([3; 3]);
        let bases = self.basis().axes(counts)?;
        let rest = Ffd::rest(lattice, bases.clone())?;
        let mut mu = vec![DVec3::ZERO; counts.iter().product()];
        let ijk = |field: &str, row: &[f64; 6]| -> Result<usize, ParamError> {
            let at = |a: usize| index(&format!("{field}[{a}]"), row[a], counts[a]);
            Ok(rest.index(at(0)?, at(1)?, at(2)?))
        };
        for (n, row) in self.displacements.iter().enumerate() {
            let field = format!("displacements[{n}]");
            let i = ijk(&field, row)?;
            mu[i] = finite3(&field, [row[3], row[4], row[5]])?;
        }
        let rest_points = rest.rest_positions();
        for (n, row) in self.moved.iter().enumerate() {
            let field = format!("moved[{n}]");
            let i = ijk(&field, row)?;
            let q = finite3(&field, [row[3], row[4], row[5]])?;
            mu[i] = lattice.vector_to_local(q - rest_points[i]);
        }
        rest.with_local_vectors(mu)
    }
}

/// Parameters of `kind = "effd"` (survey §2.4.2, eq. 24; Coquillart 1990):
/// hexahedral cells placed anywhere, each a tricubic Bézier FFD, joined
/// continuously where they share 4 corners.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EffdSpec {
    /// The cells' corner points.
    pub corners: Vec<[f64; 3]>,
    /// Per cell, its 8 corners (indices into `corners`): corner n sits at
    /// (i, j, k) = (n & 1, (n >> 1) & 1, n >> 2) of the cell, right-handed.
    pub cells: Vec<[u32; 8]>,
    /// `[cell, i, j, k, dx, dy, dz]`: the vector of control point (i, j, k) ∈ 0..4 of a cell (world units).
    #[serde(default)]
    pub displacements: Vec<[f64; 7]>,
}

impl EffdSpec {
    /// The validated lattice with its vectors.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::lattice::effd::Effd, ParamError> {
        let corners = points("corners", &self.corners)?;
        let mut e = crate::lattice::effd::Effd::from_hexahedra(&corners, &self.cells)?;
        for (n, d) in self.displacements.iter().enumerate() {
            let field = format!("displacements[{n}]");
            let int = |a: usize, below: usize| index(&format!("{field}[{a}]"), d[a], below);
            let cell = int(0, e.cell_count())?;
            let (i, j, k) = (int(1, 4)?, int(2, 4)?, int(3, 4)?);
            let index =
                e.point_of(cell, i, j, k).ok_or_else(|| ParamError::invalid(&field, "no such control point"))?;
            e.set_vector(index, finite3(&field, [d[4], d[5], d[6]])?).map_err(|err| err.at(&field))?;
        }
        Ok(e)
    }
}

/// The animated field of an SFD.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum SfdFieldSpec {
    /// A shape's signed distance carried by a motion (its value at t = 1).
    Moving {
        /// The shape.
        tool: crate::tool::ToolSpec,
        /// The motion, as for sweepers.
        motion: MotionSpec,
    },
    /// A morph from one shape's signed distance to another's.
    Morph {
        /// The field at t = 0.
        from: crate::tool::ToolSpec,
        /// The field at t = 1.
        to: crate::tool::ToolSpec,
    },
    /// A shape's signed distance offset by t·offset: the surface inflates (> 0) or deflates.
    Offset {
        /// The shape.
        tool: crate::tool::ToolSpec,
        /// The offset at t = 1, in length units.
        offset: f64,
    },
}

fn default_sfd_lambda() -> f64 {
    0.1
}
fn default_sfd_steps() -> usize {
    20
}
fn default_sfd_substeps() -> usize {
    4
}
fn default_sfd_tolerance() -> f64 {
    1e-9
}

/// Parameters of `kind = "sfd"` (survey §2.4.5, eq. 25–32; Hua and Qin 2004):
/// the surface's vertices ride the level sets of an animated scalar field.
/// Needs a mesh (vertex neighbours), not only points in space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SfdSpec {
    /// The animated field.
    pub field: SfdFieldSpec,
    /// The rigidity weight λ of eq. 31, 0.05–0.25 (default 0.1).
    #[serde(default = "default_sfd_lambda")]
    pub lambda: f64,
    /// Frames from t = 0 to 1 (default 20).
    #[serde(default = "default_sfd_steps")]
    pub steps: usize,
    /// Substeps per frame (default 4).
    #[serde(default = "default_sfd_substeps")]
    pub substeps: usize,
    /// How close to its level set every vertex ends each substep (default 1e-9).
    #[serde(default = "default_sfd_tolerance")]
    pub tolerance: f64,
}

impl SfdSpec {
    /// The validated SFD.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::lattice::sfd::Sfd, ParamError> {
        use crate::lattice::sfd::AnimatedField;
        use crate::tool::Tool;
        let tool =
            |t: &crate::tool::ToolSpec, name: &str| Tool::try_from(t).map_err(|e| e.at(&format!("field.{name}")));
        let field = match &self.field {
            SfdFieldSpec::Moving { tool: t, motion } => AnimatedField::Moving {
                shape: tool(t, "tool")?,
                motion: motion.log().map_err(|e| e.at("field.motion"))?,
            },
            SfdFieldSpec::Morph { from, to } => AnimatedField::Morph { from: tool(from, "from")?, to: tool(to, "to")? },
            SfdFieldSpec::Offset { tool: t, offset } => AnimatedField::Offset {
                shape: tool(t, "tool")?,
                offset: crate::error::finite("field.offset", *offset)?,
            },
        };
        crate::lattice::sfd::Sfd::new(field, self.lambda, self.steps, self.substeps, self.tolerance)
    }
}

fn default_levels() -> usize {
    2
}

/// Parameters of `kind = "sffd"` (survey §2.4.4; MacCracken and Joy 1996): a
/// lattice of arbitrary topology refined by volumetric subdivision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SffdSpec {
    /// The control points.
    pub points: Vec<[f64; 3]>,
    /// Hexahedral cells by their 8 corners: corner n at (i, j, k) = (n & 1, (n >> 1) & 1, n >> 2), right-handed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hexahedra: Vec<[u32; 8]>,
    /// Other cells (prisms, pyramids, any closed polyhedron): each a list of faces, each a loop of point indices, counter-clockwise seen from outside.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cells: Vec<Vec<Vec<u32>>>,
    /// Refinements (1–5, default 2).
    #[serde(default = "default_levels")]
    pub levels: usize,
    /// `[point, dx, dy, dz]`: the vector of a control point.
    #[serde(default)]
    pub displacements: Vec<[f64; 4]>,
}

impl SffdSpec {
    /// The validated SFFD with its vectors.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::lattice::sffd::Sffd, ParamError> {
        let points = points("points", &self.points)?;
        let hexes = self.hexahedra.len();
        // Cells are numbered hexahedra first, then the others.
        let cells: Vec<Vec<Vec<u32>>> = self
            .hexahedra
            .iter()
            .map(crate::lattice::sffd::hexahedron_faces)
            .chain(self.cells.iter().cloned())
            .collect();
        let mut f = crate::lattice::sffd::Sffd::new(points, cells, self.levels).map_err(|e| {
            // Name the recipe's own list for the cells beyond the hexahedra.
            let field = e.field().to_string();
            match field.strip_prefix("cells[").and_then(|r| r.split(']').next()).and_then(|n| n.parse::<usize>().ok()) {
                Some(n) if n < hexes => ParamError::invalid(&format!("hexahedra[{n}]"), e.to_string()),
                Some(n) => ParamError::invalid(&format!("cells[{}]", n - hexes), e.to_string()),
                None => e,
            }
        })?;
        let mut vectors = vec![DVec3::ZERO; self.points.len()];
        for (n, d) in self.displacements.iter().enumerate() {
            let field = format!("displacements[{n}]");
            let i = index(&format!("{field}[0]"), d[0], vectors.len())?;
            vectors[i] = finite3(&field, [d[1], d[2], d[3]])?;
        }
        f.set_vectors(vectors)?;
        Ok(f)
    }
}

impl KindSpec for FfdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let Ok(f) = self.technique() else {
            return Vec::new();
        };
        let net = |points: Vec<DVec3>| Shape::Lattice { points, counts: f.counts() };
        if f.local_vectors().len() <= 64 {
            return vec![
                Handle::new(Role::Reference, net(f.rest_positions()), "control_points"),
                Handle::new(Role::Deformed, net(f.control_points()), "moved"),
            ];
        }
        // A fine lattice would hide the shape: its box, and the net around the moved points only.
        let b = f.lattice();
        let o = b.to_world(DVec3::ZERO);
        let edges = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| b.to_world(e) - o);
        let moved: Vec<bool> = f.local_vectors().iter().map(|m| *m != DVec3::ZERO).collect();
        let near = |pts: &[DVec3]| -> Vec<[DVec3; 2]> {
            let whole = Handle::new(Role::Reference, Shape::Lattice { points: pts.to_vec(), counts: f.counts() }, "");
            whole
                .segments()
                .into_iter()
                .filter(|[a, c]| pts.iter().zip(&moved).any(|(p, m)| *m && (a == p || c == p)))
                .collect()
        };
        vec![
            Handle::new(Role::Anchor, Shape::Box { origin: o, edges }, "lengths"),
            Handle::new(Role::Reference, Shape::Segments(near(&f.rest_positions())), "control_points"),
            Handle::new(Role::Deformed, Shape::Segments(near(&f.control_points())), "moved"),
        ]
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        match self.prm.clone() {
            Some(file) => {
                let contents = files.text(&file)?;
                self.fill_from_prm(&contents).map_err(|e| format!("{file}: {e}"))
            }
            None => Ok(()),
        }
    }
}

impl KindSpec for EffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let Ok(e) = self.technique() else {
            return Vec::new();
        };
        // The cells' corner boxes, and each moved control point's vector.
        let pts = e.control_points();
        let mut h: Vec<Handle> = (0..e.cell_count())
            .map(|c| {
                let corners: Vec<DVec3> = (0..8)
                    .filter_map(|n| e.point_of(c, 3 * (n >> 2), 3 * ((n >> 1) & 1), 3 * (n & 1)))
                    .map(|i| pts[i])
                    .collect();
                Handle::new(Role::Anchor, Shape::Lattice { points: corners, counts: [2, 2, 2] }, format!("cells[{c}]"))
            })
            .collect();
        h.extend(
            pts.iter()
                .zip(e.vectors())
                .filter(|(_, v)| **v != DVec3::ZERO)
                .map(|(p, v)| Handle::new(Role::Deformed, Shape::Arrow { from: *p, to: *p + *v }, "displacements")),
        );
        h
    }
}

impl KindSpec for SffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        // The control lattice's edges, at rest and moved.
        let mut edges: Vec<(u32, u32)> = self
            .hexahedra
            .iter()
            .map(crate::lattice::sffd::hexahedron_faces)
            .chain(self.cells.iter().cloned())
            .flatten()
            .flat_map(|f| {
                (0..f.len())
                    .map(move |k| (f[k].min(f[(k + 1) % f.len()]), f[k].max(f[(k + 1) % f.len()])))
                    .collect::<Vec<_>>()
            })
            .collect();
        edges.sort_unstable();
        edges.dedup();
        let rest: Vec<DVec3> = self.points.iter().map(|p| DVec3::from_array(*p)).collect();
        let mut moved = rest.clone();
        for d in &self.displacements {
            if let Some(p) = moved.get_mut(d[0] as usize) {
                *p += DVec3::new(d[1], d[2], d[3]);
            }
        }
        let net = |pts: &[DVec3]| {
            Shape::Segments(
                edges.iter().filter_map(|&(a, b)| Some([*pts.get(a as usize)?, *pts.get(b as usize)?])).collect(),
            )
        };
        vec![
            Handle::new(Role::Reference, net(&rest), "points"),
            Handle::new(Role::Deformed, net(&moved), "displacements"),
        ]
    }
}

impl KindSpec for SfdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Err(crate::kind::not_space("sfd"))
    }
    fn handles(&self) -> Vec<Handle> {
        match &self.field {
            SfdFieldSpec::Moving { tool, motion } => {
                let rest = Handle::new(Role::Reference, tool.shape(), "field.tool");
                let mut h = vec![rest.clone()];
                if let Ok(log) = motion.log() {
                    let m = log.exp();
                    h.push(Handle { role: Role::Deformed, ..rest.map(|p| m.apply(p)) });
                }
                h
            }
            SfdFieldSpec::Morph { from, to } => vec![
                Handle::new(Role::Reference, from.shape(), "field.from"),
                Handle::new(Role::Deformed, to.shape(), "field.to"),
            ],
            SfdFieldSpec::Offset { tool, .. } => vec![Handle::new(Role::Reference, tool.shape(), "field.tool")],
        }
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        match &mut self.field {
            SfdFieldSpec::Moving { tool, .. } | SfdFieldSpec::Offset { tool, .. } => tool.load_files(files),
            SfdFieldSpec::Morph { from, to } => {
                from.load_files(files)?;
                to.load_files(files)
            }
        }
    }
    fn is_surface(&self) -> bool {
        true
    }
    fn surface(&self) -> Option<Result<Box<dyn crate::SurfaceDeformation>, ParamError>> {
        Some(self.technique().map(|s| Box::new(s) as Box<dyn crate::SurfaceDeformation>))
    }
}
