//! Free-form deformation with lattices of arbitrary topology (SFFD, survey
//! §2.4.4; MacCracken and Joy 1996).
//!
//! The control lattice is a set of vertices and *cells* — closed polyhedra
//! given by their outward-oriented faces (hexahedra, prisms, pyramids, any
//! closed polyhedron), glued along shared faces. It is refined by the
//! volumetric Catmull–Clark rules, `levels` times:
//!
//! * cell point: the centroid of the cell's vertices, C;
//! * face point of an interior face: (C₀ + 2A + C₁)/4, A the face's centroid
//!   and C₀, C₁ the new points of its two cells;
//! * edge point of an interior edge: (C̄ + 2Ā + (n − 3)M)/n, with n faces around
//!   the edge, C̄ the mean of its cells' new points, Ā the mean of its faces'
//!   centroids and M its midpoint;
//! * vertex point of an interior vertex: (C̄ + 3Ā + 3M̄ + P)/8, means over the
//!   cells, faces and edges that hold it;
//! * on the lattice's boundary surface, the Catmull–Clark surface rules (face
//!   point A, edge point (A₀ + A₁ + 2M)/4, vertex point (Q + 2R + (n − 3)P)/n),
//!   so that the boundary refines as a subdivision surface of its own.
//!
//! These weights are reconstructed (the survey gives none); the test
//! `regular_lattices_refine_like_tricubic_bsplines` checks that on regular
//! hexahedral grids they are exactly the masks of tricubic B-spline
//! refinement, as MacCracken and Joy's rules are. Every new cell is the corner
//! of an old cell at one of its vertices: a polyhedron with 2n quadrilateral
//! faces, n the number of the cell's edges at that vertex — a *type-n* cell
//! (type 3 is a hexahedron).
//!
//! **Locating points.** A point is found in a cell of the finest rest lattice
//! (an R-tree of the cells' boxes gives the candidates): in a type-3 cell by
//! its trilinear coordinates, in a type-n cell by coordinates in one of the 2n
//! pyramids from the cell's centroid over its quadrilaterals. The survey cuts
//! each quadrilateral in two (4n tetrahedra); we keep each pyramid's base
//! bilinear instead, so that it meets the trilinear cell on the other side of
//! the face exactly — with flat triangles the two sides differ wherever a face
//! is not planar, leaving gaps and overlaps. Subdivision is linear in the
//! control points, so tracing a point through the levels amounts to this: the
//! deformed lattice is refined by the same rules, and the point goes to the
//! same coordinates in the same cell of it. Points outside the finest
//! lattice's cells (the deformable space, which the refinement shrinks inside
//! the control lattice) do not move.

use crate::error::{finite3, index, points};
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};
use rstar::{RTree, RTreeObject, AABB};
use rustc_hash::FxHashMap as HashMap;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A lattice of polyhedral cells (topology and positions).
#[derive(Clone, Debug, PartialEq)]
struct Lattice {
    points: Vec<DVec3>,
    /// Per cell, its faces as vertex loops oriented outward.
    cells: Vec<Vec<Vec<u32>>>,
}

/// One refinement: each new point as a weighted sum of old points.
#[derive(Clone, Debug, PartialEq)]
struct Stencil {
    rows: Vec<Vec<(u32, f64)>>,
}

impl Stencil {
    fn apply(&self, x: &[DVec3]) -> Vec<DVec3> {
        self.rows.iter().map(|r| r.iter().map(|&(i, w)| x[i as usize] * w).sum()).collect()
    }
}

fn edge_key(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

fn face_key(f: &[u32]) -> Vec<u32> {
    let mut k = f.to_vec();
    k.sort_unstable();
    k
}

/// Accumulates a weighted sum of old points as a stencil row.
#[derive(Default)]
struct Row(HashMap<u32, f64>);

impl Row {
    fn add(&mut self, i: u32, w: f64) {
        *self.0.entry(i).or_insert(0.0) += w;
    }
    fn add_row(&mut self, r: &Row, w: f64) {
        for (&i, &v) in &r.0 {
            self.add(i, v * w);
        }
    }
    fn mean<'a>(rows: impl Iterator<Item = &'a Row>) -> Row {
        let mut out = Row::default();
        let rows: Vec<&Row> = rows.collect();
        let n = rows.len().max(1) as f64;
        for r in rows {
            out.add_row(r, 1.0 / n);
        }
        out
    }
    fn finish(self) -> Vec<(u32, f64)> {
        let mut v: Vec<(u32, f64)> = self.0.into_iter().filter(|e| e.1 != 0.0).collect();
        v.sort_unstable_by_key(|e| e.0);
        v
    }
}

impl Lattice {
    /// Checks that every cell is closed and oriented and that faces join at most two cells, oppositely.
    fn validate(&self) -> Result<(), ParamError> {
        let n = self.points.len() as u32;
        let mut owners: HashMap<Vec<u32>, Vec<(usize, Vec<u32>)>> = HashMap::default();
        for (c, cell) in self.cells.iter().enumerate() {
            let field = format!("cells[{c}]");
            if cell.len() < 4 {
                return Err(ParamError::invalid(&field, "a cell needs at least 4 faces"));
            }
            let mut half: HashMap<(u32, u32), usize> = HashMap::default();
            for (f, face) in cell.iter().enumerate() {
                if face.len() < 3 {
                    return Err(ParamError::invalid(&format!("{field}[{f}]"), "a face needs at least 3 vertices"));
                }
                if let Some(&bad) = face.iter().find(|&&v| v >= n) {
                    return Err(ParamError::out_of_range(
                        &format!("{field}[{f}]"),
                        f64::from(bad),
                        format!("a vertex index below {n}"),
                    ));
                }
                for k in 0..face.len() {
                    *half.entry((face[k], face[(k + 1) % face.len()])).or_insert(0) += 1;
                }
                owners.entry(face_key(face)).or_default().push((c, face.clone()));
            }
            for (&(a, b), &count) in &half {
                if count != 1 || half.get(&(b, a)) != Some(&1) {
                    return Err(ParamError::invalid(
                        &field,
                        format!("the cell is not closed and consistently oriented at edge ({a}, {b})"),
                    ));
                }
            }
            let volume = self.cell_volume(c);
            if volume.is_nan() || volume <= 0.0 {
                return Err(ParamError::invalid(
                    &field,
                    format!("the cell's volume is {volume:.3e}: orient its faces outward"),
                ));
            }
        }
        for (key, list) in &owners {
            if list.len() > 2 {
                return Err(ParamError::invalid(
                    &format!("cells[{}]", list[2].0),
                    format!("the face {key:?} belongs to more than two cells"),
                ));
            }
        }
        Ok(())
    }

    /// Signed volume by the divergence theorem over fan-triangulated faces.
    fn cell_volume(&self, c: usize) -> f64 {
        let mut v = 0.0;
        for face in &self.cells[c] {
            let p0 = self.points[face[0] as usize];
            for k in 1..face.len() - 1 {
                let (p1, p2) = (self.points[face[k] as usize], self.points[face[k + 1] as usize]);
                v += p0.dot(p1.cross(p2)) / 6.0;
            }
        }
        v
    }

    /// One volumetric Catmull–Clark refinement: the new lattice and the stencil.
    fn refine(&self) -> (Lattice, Stencil) {
        // Topology: faces (by key) with their cells, edges with their faces and cells.
        let mut faces: HashMap<Vec<u32>, usize> = HashMap::default();
        let mut face_list: Vec<Vec<u32>> = Vec::new();
        let mut face_cells: Vec<Vec<usize>> = Vec::new();
        let mut cell_faces: Vec<Vec<usize>> = Vec::new();
        for (c, cell) in self.cells.iter().enumerate() {
            let mut ids = Vec::new();
            for face in cell {
                let id = *faces.entry(face_key(face)).or_insert_with(|| {
                    face_list.push(face.clone());
                    face_cells.push(Vec::new());
                    face_list.len() - 1
                });
                face_cells[id].push(c);
                ids.push(id);
            }
            cell_faces.push(ids);
        }
        let mut edges: HashMap<(u32, u32), usize> = HashMap::default();
        let mut edge_list: Vec<(u32, u32)> = Vec::new();
        let mut edge_faces: Vec<Vec<usize>> = Vec::new();
        for (f, face) in face_list.iter().enumerate() {
            for k in 0..face.len() {
                let key = edge_key(face[k], face[(k + 1) % face.len()]);
                let id = *edges.entry(key).or_insert_with(|| {
                    edge_list.push(key);
                    edge_faces.push(Vec::new());
                    edge_list.len() - 1
                });
                edge_faces[id].push(f);
            }
        }
        let boundary_face: Vec<bool> = face_cells.iter().map(|c| c.len() == 1).collect();
        let n_points = self.points.len();
        let mut vertex_cells: Vec<Vec<usize>> = vec![Vec::new(); n_points];
        for (c, cell) in self.cells.iter().enumerate() {
            let mut vs: Vec<u32> = cell.iter().flatten().copied().collect();
            vs.sort_unstable();
            vs.dedup();
            for v in vs {
                vertex_cells[v as usize].push(c);
            }
        }
        let mut vertex_faces: Vec<Vec<usize>> = vec![Vec::new(); n_points];
        for (f, face) in face_list.iter().enumerate() {
            for &v in face {
                vertex_faces[v as usize].push(f);
            }
        }
        let mut vertex_edges: Vec<Vec<usize>> = vec![Vec::new(); n_points];
        for (e, &(a, b)) in edge_list.iter().enumerate() {
            vertex_edges[a as usize].push(e);
            vertex_edges[b as usize].push(e);
        }
        let single = |i: u32| {
            let mut r = Row::default();
            r.add(i, 1.0);
            r
        };
        let centroid = |vs: &[u32]| {
            let mut r = Row::default();
            for &v in vs {
                r.add(v, 1.0 / vs.len() as f64);
            }
            r
        };
        // Cell points.
        let cell_rows: Vec<Row> = self
            .cells
            .iter()
            .map(|cell| {
                let mut vs: Vec<u32> = cell.iter().flatten().copied().collect();
                vs.sort_unstable();
                vs.dedup();
                centroid(&vs)
            })
            .collect();
        let face_centroids: Vec<Row> = face_list.iter().map(|f| centroid(f)).collect();
        let face_rows: Vec<Row> = (0..face_list.len())
            .map(|f| {
                if boundary_face[f] {
                    Row::mean(std::iter::once(&face_centroids[f]))
                } else {
                    let mut r = Row::default();
                    r.add_row(&cell_rows[face_cells[f][0]], 0.25);
                    r.add_row(&face_centroids[f], 0.5);
                    r.add_row(&cell_rows[face_cells[f][1]], 0.25);
                    r
                }
            })
            .collect();
        let midpoint = |&(a, b): &(u32, u32)| {
            let mut r = Row::default();
            r.add(a, 0.5);
            r.add(b, 0.5);
            r
        };
        let edge_boundary: Vec<Vec<usize>> =
            edge_faces.iter().map(|fs| fs.iter().copied().filter(|&f| boundary_face[f]).collect()).collect();
        let edge_rows: Vec<Row> = (0..edge_list.len())
            .map(|e| {
                let m = midpoint(&edge_list[e]);
                let bf = &edge_boundary[e];
                if bf.len() == 2 {
                    // Catmull–Clark on the boundary surface.
                    let mut r = Row::default();
                    r.add_row(&face_centroids[bf[0]], 0.25);
                    r.add_row(&face_centroids[bf[1]], 0.25);
                    r.add_row(&m, 0.5);
                    r
                } else {
                    let n = edge_faces[e].len() as f64;
                    let mut cells: Vec<usize> = edge_faces[e].iter().flat_map(|&f| face_cells[f].clone()).collect();
                    cells.sort_unstable();
                    cells.dedup();
                    let c = Row::mean(cells.iter().map(|&c| &cell_rows[c]));
                    let a = Row::mean(edge_faces[e].iter().map(|&f| &face_centroids[f]));
                    let mut r = Row::default();
                    r.add_row(&c, 1.0 / n);
                    r.add_row(&a, 2.0 / n);
                    r.add_row(&m, (n - 3.0) / n);
                    r
                }
            })
            .collect();
        let vertex_rows: Vec<Row> = (0..n_points)
            .map(|v| {
                let bfaces: Vec<usize> = vertex_faces[v].iter().copied().filter(|&f| boundary_face[f]).collect();
                if bfaces.is_empty() {
                    let c = Row::mean(vertex_cells[v].iter().map(|&c| &cell_rows[c]));
                    let a = Row::mean(vertex_faces[v].iter().map(|&f| &face_centroids[f]));
                    let m =
                        Row::mean(vertex_edges[v].iter().map(|e| midpoint(&edge_list[*e])).collect::<Vec<_>>().iter());
                    let mut r = Row::default();
                    r.add_row(&c, 0.125);
                    r.add_row(&a, 0.375);
                    r.add_row(&m, 0.375);
                    r.add(v as u32, 0.125);
                    r
                } else {
                    let bedges: Vec<usize> =
                        vertex_edges[v].iter().copied().filter(|&e| edge_boundary[e].len() == 2).collect();
                    let n = bedges.len() as f64;
                    let q = Row::mean(bfaces.iter().map(|&f| &face_centroids[f]));
                    let r_mid = Row::mean(bedges.iter().map(|e| midpoint(&edge_list[*e])).collect::<Vec<_>>().iter());
                    let mut r = Row::default();
                    r.add_row(&q, 1.0 / n);
                    r.add_row(&r_mid, 2.0 / n);
                    r.add_row(&single(v as u32), (n - 3.0) / n);
                    r
                }
            })
            .collect();
        // New point numbering: vertices, edges, faces, cells.
        let (ve, vf, vc) = (n_points, n_points + edge_list.len(), n_points + edge_list.len() + face_list.len());
        let rows: Vec<Vec<(u32, f64)>> = vertex_rows
            .into_iter()
            .chain(edge_rows)
            .chain(face_rows)
            .chain(cell_rows.iter().map(|r| Row::mean(std::iter::once(r))))
            .map(Row::finish)
            .collect();
        let edge_point = |a: u32, b: u32| (ve + edges[&edge_key(a, b)]) as u32;
        let mut new_cells = Vec::new();
        for (c, cell) in self.cells.iter().enumerate() {
            let cp = (vc + c) as u32;
            let mut vs: Vec<u32> = cell.iter().flatten().copied().collect();
            vs.sort_unstable();
            vs.dedup();
            for v in vs {
                let mut sub: Vec<Vec<u32>> = Vec::new();
                // Quads on the cell's faces around v, in each face's orientation.
                for (fi, face) in cell.iter().enumerate() {
                    let Some(k) = face.iter().position(|&x| x == v) else { continue };
                    let (prev, next) = (face[(k + face.len() - 1) % face.len()], face[(k + 1) % face.len()]);
                    let fp = (vf + cell_faces[c][fi]) as u32;
                    sub.push(vec![v, edge_point(v, next), fp, edge_point(prev, v)]);
                }
                // Inner quads, one per edge (v, w) of the cell: (e', f'(w→v face), c', f'(v→w face)).
                for face in cell {
                    let Some(k) = face.iter().position(|&x| x == v) else { continue };
                    let w = face[(k + 1) % face.len()];
                    // This face goes v→w; the other face of the edge goes w→v.
                    let other = cell
                        .iter()
                        .position(|g| g.iter().enumerate().any(|(j, &x)| x == w && g[(j + 1) % g.len()] == v));
                    let (Some(this_i), Some(other_i)) = (cell.iter().position(|g| std::ptr::eq(g, face)), other) else {
                        continue;
                    };
                    let f_vw = (vf + cell_faces[c][this_i]) as u32;
                    let f_wv = (vf + cell_faces[c][other_i]) as u32;
                    sub.push(vec![edge_point(v, w), f_wv, cp, f_vw]);
                }
                new_cells.push(sub);
            }
        }
        let stencil = Stencil { rows };
        let points = stencil.apply(&self.points);
        (Lattice { points, cells: new_cells }, stencil)
    }
}

/// How a finest cell is parametrized.
#[derive(Clone, Debug, PartialEq)]
enum Param {
    /// A hexahedron: corners (i, j, k) at index i + 2j + 4k.
    Trilinear([u32; 8]),
    /// A type-n cell: its quadrilaterals, with apex at the centroid of its vertices.
    Pyramids { quads: Vec<[u32; 4]>, vertices: Vec<u32> },
}

fn trilinear(c: &[DVec3; 8], s: DVec3) -> (DVec3, DMat3) {
    let (u, v, w) = (s.x, s.y, s.z);
    let lerp = |a: DVec3, b: DVec3, t: f64| a + (b - a) * t;
    let x =
        lerp(lerp(lerp(c[0], c[1], u), lerp(c[2], c[3], u), v), lerp(lerp(c[4], c[5], u), lerp(c[6], c[7], u), v), w);
    let du = lerp(lerp(c[1] - c[0], c[3] - c[2], v), lerp(c[5] - c[4], c[7] - c[6], v), w);
    let dv = lerp(lerp(c[2] - c[0], c[3] - c[1], u), lerp(c[6] - c[4], c[7] - c[5], u), w);
    let dw = lerp(lerp(c[4] - c[0], c[5] - c[1], u), lerp(c[6] - c[2], c[7] - c[3], u), v);
    (x, DMat3::from_cols(du, dv, dw))
}

/// X(a, b, s) = C + s (B(a, b) − C), B bilinear on the quad q0 q1 q2 q3.
fn pyramid(apex: DVec3, q: &[DVec3; 4], s: DVec3) -> (DVec3, DMat3) {
    let (a, b, t) = (s.x, s.y, s.z);
    let bil = q[0] * ((1.0 - a) * (1.0 - b)) + q[1] * (a * (1.0 - b)) + q[2] * (a * b) + q[3] * ((1.0 - a) * b);
    let da = (q[1] - q[0]) * (1.0 - b) + (q[2] - q[3]) * b;
    let db = (q[3] - q[0]) * (1.0 - a) + (q[2] - q[1]) * a;
    (apex + (bil - apex) * t, DMat3::from_cols(da * t, db * t, bil - apex))
}

/// Newton's iteration for X(s) = p from the middle of the domain; the
/// converged s, or `None`.
fn invert(map: impl Fn(DVec3) -> (DVec3, DMat3), p: DVec3, tol: f64) -> Option<DVec3> {
    let (s, r) = crate::math::solve::newton3(map, p, DVec3::splat(0.5), DVec3::splat(-1.0), DVec3::splat(2.0), tol, 40);
    (r <= tol * 10.0).then_some(s)
}

struct CellBox {
    cell: u32,
    envelope: AABB<[f64; 3]>,
}

impl RTreeObject for CellBox {
    type Envelope = AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        self.envelope
    }
}

/// A validated SFFD: the control lattice, its refinement and the finest
/// lattice's vectors.
pub struct Sffd {
    control: Lattice,
    stencils: Vec<Stencil>,
    finest: Vec<DVec3>,
    params: Vec<Param>,
    tree: RTree<CellBox>,
    /// The finest lattice's vectors.
    vectors: Vec<DVec3>,
    control_vectors: Vec<DVec3>,
    support: Option<Aabb>,
    tolerance: f64,
    types: Vec<usize>,
}

impl std::fmt::Debug for Sffd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sffd")
            .field("control_points", &self.control.points.len())
            .field("control_cells", &self.control.cells.len())
            .field("levels", &self.stencils.len())
            .field("cells", &self.params.len())
            .finish_non_exhaustive()
    }
}

/// The most refinements allowed (each multiplies the cells by about 8).
pub const MAX_LEVELS: usize = 5;

/// The most cells the finest lattice may have: 65 536 (a 40³ grid of
/// hexahedra). Building costs about 12 µs and 1.4 KB per finest cell here (the
/// refinement's topology and stencils), so at most about 1 s and 90 MB; the
/// bound was 2²¹ cells, which a 4 kB recipe could claim for 25 s and 2.6 GB
/// (found by fuzzing).
pub const MAX_CELLS: usize = 1 << 16;

impl Sffd {
    /// A lattice of `points` and `cells` (each a list of outward-oriented faces,
    /// each a loop of point indices), refined `levels` times (1 to
    /// [`MAX_LEVELS`]).
    ///
    /// # Errors
    /// Non-finite points, bad indices, cells that are not closed or are
    /// inverted, faces shared by more than two cells, or `levels` out of range.
    pub fn new(points: Vec<DVec3>, cells: Vec<Vec<Vec<u32>>>, levels: usize) -> Result<Self, ParamError> {
        if !(1..=MAX_LEVELS).contains(&levels) {
            return Err(ParamError::out_of_range("levels", levels as f64, format!("1 to {MAX_LEVELS}")));
        }
        if cells.is_empty() {
            return Err(ParamError::invalid("cells", "an SFFD lattice needs at least one cell"));
        }
        for (i, p) in points.iter().enumerate() {
            crate::error::finite3(&format!("points[{i}]"), p.to_array())?;
        }
        let control = Lattice { points, cells };
        control.validate()?;
        // Each refinement makes one cell per vertex of each cell.
        let mut estimate: f64 = control.cells.iter().map(|c| c.iter().flatten().count() as f64 / 3.0).sum();
        for _ in 1..levels {
            estimate *= 8.0;
        }
        if estimate > MAX_CELLS as f64 {
            return Err(ParamError::out_of_range(
                "levels",
                levels as f64,
                format!("fewer refinements: this lattice would reach about {estimate:.0} cells (at most {MAX_CELLS})"),
            ));
        }
        let mut stencils = Vec::with_capacity(levels);
        let mut current = control.clone();
        for _ in 0..levels {
            let (next, s) = current.refine();
            stencils.push(s);
            current = next;
        }
        let size = Aabb::from_points(control.points.iter().copied()).map_or(1.0, |b| b.size().max_element());
        let mut params = Vec::with_capacity(current.cells.len());
        let mut types = Vec::with_capacity(current.cells.len());
        for cell in &current.cells {
            let n = cell.len() / 2;
            types.push(n);
            let quads: Vec<[u32; 4]> = cell.iter().filter_map(|f| <[u32; 4]>::try_from(f.as_slice()).ok()).collect();
            let mut vertices: Vec<u32> = cell.iter().flatten().copied().collect();
            vertices.sort_unstable();
            vertices.dedup();
            let hex = (n == 3 && vertices.len() == 8 && quads.len() == 6).then(|| hex_corners(&quads)).flatten();
            params.push(match hex {
                Some(c) => Param::Trilinear(c),
                None => Param::Pyramids { quads, vertices },
            });
        }
        let finest = current.points;
        let tree = RTree::bulk_load(
            current
                .cells
                .iter()
                .enumerate()
                .filter_map(|(c, cell)| {
                    let b =
                        Aabb::from_points(cell.iter().flatten().map(|&v| finest[v as usize]))?.expanded(1e-9 * size);
                    Some(CellBox {
                        cell: c as u32,
                        envelope: AABB::from_corners(b.min().to_array(), b.max().to_array()),
                    })
                })
                .collect(),
        );
        let n_control = control.points.len();
        let n_finest = finest.len();
        Ok(Self {
            control,
            stencils,
            finest,
            params,
            tree,
            vectors: vec![DVec3::ZERO; n_finest],
            control_vectors: vec![DVec3::ZERO; n_control],
            support: None,
            tolerance: 1e-12 * size,
            types,
        })
    }

    /// Hexahedral cells by their 8 corners, corner n at (i, j, k) =
    /// (n & 1, (n >> 1) & 1, n >> 2), right-handed.
    ///
    /// # Errors
    /// As [`Sffd::new`].
    pub fn from_hexahedra(points: Vec<DVec3>, hexahedra: &[[u32; 8]], levels: usize) -> Result<Self, ParamError> {
        Self::new(points, hexahedra.iter().map(hexahedron_faces).collect(), levels)
    }

    /// The control points.
    #[must_use]
    pub fn control_points(&self) -> &[DVec3] {
        &self.control.points
    }

    /// The control vectors.
    #[must_use]
    pub fn control_vectors(&self) -> &[DVec3] {
        &self.control_vectors
    }

    /// The refined rest lattice's points.
    #[must_use]
    pub fn finest_points(&self) -> &[DVec3] {
        &self.finest
    }

    /// How many cells of the finest lattice have each type n (index n).
    #[must_use]
    pub fn cell_types(&self) -> Vec<usize> {
        let mut out = vec![0; self.types.iter().copied().max().unwrap_or(0) + 1];
        for &t in &self.types {
            out[t] += 1;
        }
        out
    }

    /// Sets every control vector (one per control point) and refines them.
    ///
    /// # Errors
    /// A wrong count or a non-finite vector (`vectors[i]`).
    pub fn set_vectors(&mut self, vectors: Vec<DVec3>) -> Result<(), ParamError> {
        if vectors.len() != self.control.points.len() {
            return Err(ParamError::invalid(
                "vectors",
                format!("{} vectors for {} control points", vectors.len(), self.control.points.len()),
            ));
        }
        for (i, v) in vectors.iter().enumerate() {
            crate::error::finite3(&format!("vectors[{i}]"), v.to_array())?;
        }
        let mut v = vectors.clone();
        for s in &self.stencils {
            v = s.apply(&v);
        }
        self.support = self
            .tree
            .iter()
            .filter(|b| self.cell_moves(b.cell as usize, &v))
            .map(|b| Aabb::new(DVec3::from_array(b.envelope.lower()), DVec3::from_array(b.envelope.upper())))
            .reduce(|a, b| a.union(&b));
        self.vectors = v;
        self.control_vectors = vectors;
        Ok(())
    }

    fn cell_moves(&self, c: usize, v: &[DVec3]) -> bool {
        match &self.params[c] {
            Param::Trilinear(k) => k.iter().any(|&i| v[i as usize] != DVec3::ZERO),
            Param::Pyramids { vertices, .. } => vertices.iter().any(|&i| v[i as usize] != DVec3::ZERO),
        }
    }

    /// The cell of the finest lattice that holds `p`, with a closure giving
    /// the interpolation of any per-point field there; `None` outside.
    fn locate(&self, p: DVec3) -> Option<(usize, Vec<(u32, f64)>)> {
        let q = AABB::from_point(p.to_array());
        for b in self.tree.locate_in_envelope_intersecting(&q) {
            let c = b.cell as usize;
            if let Some(w) = self.weights_in(c, p) {
                return Some((c, w));
            }
        }
        None
    }

    /// The interpolation weights of `p` in cell `c`, if it lies inside.
    fn weights_in(&self, c: usize, p: DVec3) -> Option<Vec<(u32, f64)>> {
        const SLACK: f64 = 1e-9;
        let inside = |s: DVec3| s.cmpge(DVec3::splat(-SLACK)).all() && s.cmple(DVec3::splat(1.0 + SLACK)).all();
        let x = &self.finest;
        match &self.params[c] {
            Param::Trilinear(k) => {
                let corners = k.map(|i| x[i as usize]);
                let s = invert(|s| trilinear(&corners, s), p, self.tolerance).filter(|s| inside(*s))?;
                let s = s.clamp(DVec3::ZERO, DVec3::ONE);
                Some(
                    (0..8)
                        .map(|n| {
                            let pick = |bit: usize, t: f64| if n & bit == 0 { 1.0 - t } else { t };
                            (k[n], pick(1, s.x) * pick(2, s.y) * pick(4, s.z))
                        })
                        .collect(),
                )
            }
            Param::Pyramids { quads, vertices } => {
                let apex = vertices.iter().map(|&i| x[i as usize]).sum::<DVec3>() / vertices.len() as f64;
                for quad in quads {
                    let q = quad.map(|i| x[i as usize]);
                    let Some(s) = invert(|s| pyramid(apex, &q, s), p, self.tolerance).filter(|s| inside(*s)) else {
                        continue;
                    };
                    let s = s.clamp(DVec3::ZERO, DVec3::ONE);
                    let (a, b, t) = (s.x, s.y, s.z);
                    let mut w: Vec<(u32, f64)> =
                        vertices.iter().map(|&i| (i, (1.0 - t) / vertices.len() as f64)).collect();
                    let bil = [(1.0 - a) * (1.0 - b), a * (1.0 - b), a * b, (1.0 - a) * b];
                    for (k, &i) in quad.iter().enumerate() {
                        w.push((i, t * bil[k]));
                    }
                    return Some(w);
                }
                None
            }
        }
    }
}

/// The 6 outward faces of a hexahedron with corner n at (n & 1, n >> 1 & 1, n >> 2).
#[must_use]
pub fn hexahedron_faces(h: &[u32; 8]) -> Vec<Vec<u32>> {
    [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        .iter()
        .map(|f| f.iter().map(|&k| h[k]).collect())
        .collect()
}

/// Trilinear corner order of a hexahedron given by 6 outward quads.
fn hex_corners(quads: &[[u32; 4]]) -> Option<[u32; 8]> {
    let bottom = quads[0];
    // Reversed, the bottom (outward) face runs i then j in a right-handed frame.
    let [a, b, c, d] = bottom;
    let base = [a, d, b, c]; // (0,0), (1,0), (0,1), (1,1)
    let up = |v: u32| -> Option<u32> {
        // The neighbour of v along an edge not on the bottom face.
        quads.iter().skip(1).find_map(|q| {
            let k = q.iter().position(|&x| x == v)?;
            [q[(k + 1) % 4], q[(k + 3) % 4]].into_iter().find(|w| !bottom.contains(w))
        })
    };
    Some([base[0], base[1], base[2], base[3], up(base[0])?, up(base[1])?, up(base[2])?, up(base[3])?])
}

impl Deformation for Sffd {
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.is_some_and(|b| b.contains(p)) {
            return p;
        }
        match self.locate(p) {
            Some((_, w)) => p + w.iter().map(|&(i, x)| self.vectors[i as usize] * x).sum::<DVec3>(),
            None => p,
        }
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support.unwrap_or(Aabb::new(self.control.points[0], self.control.points[0])))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> (Vec<DVec3>, Vec<[u32; 8]>) {
        let id = |i: usize, j: usize, k: usize| ((k * (n + 1) + j) * (n + 1) + i) as u32;
        let mut points = Vec::new();
        for k in 0..=n {
            for j in 0..=n {
                for i in 0..=n {
                    points.push(DVec3::new(i as f64, j as f64, k as f64));
                }
            }
        }
        let mut hexes = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let mut h = [0u32; 8];
                    for (c, slot) in h.iter_mut().enumerate() {
                        *slot = id(i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2));
                    }
                    hexes.push(h);
                }
            }
        }
        (points, hexes)
    }

    /// Interior rules on a regular grid are the tensor-product masks of cubic
    /// B-spline refinement: vertex (1, 6, 1)/8 and edge (1, 1)/2 along each axis.
    #[test]
    fn regular_lattices_refine_like_tricubic_bsplines() {
        let (points, hexes) = grid(4);
        let lattice = Lattice { points, cells: hexes.iter().map(hexahedron_faces).collect() };
        let (_, s) = lattice.refine();
        let id = |i: usize, j: usize, k: usize| ((k * 5 + j) * 5 + i) as u32;
        let vertex = [(0, 1.0 / 8.0), (1, 6.0 / 8.0), (2, 1.0 / 8.0)];
        // The vertex point of the centre (2, 2, 2).
        let row: HashMap<u32, f64> = s.rows[id(2, 2, 2) as usize].iter().copied().collect();
        for &(a, wa) in &vertex {
            for &(b, wb) in &vertex {
                for &(c, wc) in &vertex {
                    let got = row.get(&id(1 + a, 1 + b, 1 + c)).copied().unwrap_or(0.0);
                    assert!((got - wa * wb * wc).abs() < 1e-14, "({a},{b},{c}): {got}");
                }
            }
        }
        assert!((row.values().sum::<f64>() - 1.0).abs() < 1e-14);
        assert_eq!(row.len(), 27);
        // The edge point of (2,2,2)–(3,2,2): (1,1)/2 along x, (1,6,1)/8 across.
        let at_rest = s.apply(&lattice.points);
        let target = DVec3::new(2.5, 2.0, 2.0);
        let row: HashMap<u32, f64> = s
            .rows
            .iter()
            .zip(&at_rest)
            .find(|(_, p)| (**p - target).length() < 1e-12)
            .map(|(r, _)| r.iter().copied().collect())
            .unwrap_or_default();
        assert_eq!(row.len(), 18);
        for a in 0..2 {
            for &(b, wb) in &vertex {
                for &(c, wc) in &vertex {
                    let got = row.get(&id(2 + a, 1 + b, 1 + c)).copied().unwrap_or(0.0);
                    assert!((got - 0.5 * wb * wc).abs() < 1e-14, "edge ({a},{b},{c}): {got}");
                }
            }
        }
    }

    /// A hexahedron with a pyramid on its top face: the pyramid's apex has 4
    /// edges, so the refined lattice has type-4 cells beside hexahedra.
    fn hex_and_pyramid(levels: usize) -> Sffd {
        let mut points: Vec<DVec3> =
            (0..8).map(|n| DVec3::new(f64::from(n & 1), f64::from((n >> 1) & 1), f64::from(n >> 2))).collect();
        points.push(DVec3::new(0.5, 0.5, 1.8));
        let hex = hexahedron_faces(&[0, 1, 2, 3, 4, 5, 6, 7]);
        // The pyramid over the hex's top face (4, 5, 7, 6 outward up): its base is that face reversed.
        let pyramid = vec![vec![4, 6, 7, 5], vec![4, 5, 8], vec![5, 7, 8], vec![7, 6, 8], vec![6, 4, 8]];
        Sffd::new(points, vec![hex, pyramid], levels).unwrap()
    }

    #[test]
    fn non_hexahedral_cells_refine_into_type_n_cells() {
        let f = hex_and_pyramid(2);
        let types = f.cell_types();
        assert!(types[3] > 0 && types.get(4).copied().unwrap_or(0) > 0, "{types:?}");
    }

    #[test]
    fn zero_vectors_are_the_identity_and_a_uniform_vector_translates() {
        let mut f = hex_and_pyramid(2);
        for p in crate::testing::cloud(200, DVec3::new(0.5, 0.5, 0.9), 0.5) {
            assert_eq!(f.apply(p), p);
        }
        let t = DVec3::new(0.1, -0.2, 0.05);
        f.set_vectors(vec![t; 9]).unwrap();
        let mut located = 0;
        for p in crate::testing::cloud(2000, DVec3::new(0.5, 0.5, 0.9), 0.5) {
            let q = f.apply(p);
            if q != p {
                located += 1;
                assert!((q - (p + t)).length() < 1e-12);
            }
        }
        assert!(located > 500, "{located}");
    }

    /// No gaps or overlaps between cells, the pyramid's type-4 cells included:
    /// f has no jumps inside the deformable space.
    #[test]
    fn the_deformation_is_continuous_across_cells() {
        let mut f = hex_and_pyramid(2);
        let vectors: Vec<DVec3> = (0..9)
            .map(|i| {
                let t = f64::from(i);
                DVec3::new((t * 1.7).sin(), (t * 0.6).cos(), (t * 2.3).sin()) * 0.2
            })
            .collect();
        f.set_vectors(vectors).unwrap();
        let h = 1e-7;
        let mut worst: f64 = 0.0;
        let mut samples = 0;
        for p in crate::testing::cloud(20_000, DVec3::new(0.5, 0.5, 0.9), 0.45) {
            if f.locate(p).is_none() {
                continue;
            }
            for e in [DVec3::X, DVec3::Y, DVec3::Z] {
                let q = p + e * h;
                if f.locate(q).is_none() {
                    continue;
                }
                samples += 1;
                let jump = ((f.apply(q) - q) - (f.apply(p) - p)).length();
                worst = worst.max(jump);
            }
        }
        assert!(samples > 20_000, "{samples}");
        // The vectors' gradient is O(1): a jump of more than 1e-4 over 1e-7 is a gap.
        assert!(worst < 1e-4, "largest change of the displacement over {h}: {worst}");
        // Points well inside the control lattice are in the deformable space.
        for p in crate::testing::cloud(500, DVec3::new(0.5, 0.5, 0.6), 0.2) {
            assert!(f.locate(p).is_some(), "{p:?} not located");
        }
    }

    #[test]
    fn bad_lattices_are_refused() {
        let points: Vec<DVec3> =
            (0..8).map(|n| DVec3::new(f64::from(n & 1), f64::from((n >> 1) & 1), f64::from(n >> 2))).collect();
        let mut open = hexahedron_faces(&[0, 1, 2, 3, 4, 5, 6, 7]);
        open.pop();
        assert_eq!(Sffd::new(points.clone(), vec![open], 1).unwrap_err().field(), "cells[0]");
        let inverted: Vec<Vec<u32>> =
            hexahedron_faces(&[0, 1, 2, 3, 4, 5, 6, 7]).into_iter().map(|f| f.into_iter().rev().collect()).collect();
        assert_eq!(Sffd::new(points.clone(), vec![inverted], 1).unwrap_err().field(), "cells[0]");
        assert_eq!(
            Sffd::from_hexahedra(points.clone(), &[[0, 1, 2, 3, 4, 5, 6, 8]], 1).unwrap_err().field(),
            "cells[0][1]"
        );
        assert_eq!(Sffd::from_hexahedra(points.clone(), &[[0, 1, 2, 3, 4, 5, 6, 7]], 0).unwrap_err().field(), "levels");
        let (grid_points, hexes) = grid(10);
        assert_eq!(Sffd::from_hexahedra(grid_points, &hexes, 5).unwrap_err().field(), "levels");
        // 64 hexahedra refined 4 times would be 64 · 8⁴ = 262 144 cells.
        let (grid_points, hexes) = grid(4);
        let e = Sffd::from_hexahedra(grid_points, &hexes, 4).unwrap_err();
        assert!(e.field() == "levels" && e.to_string().contains("262144"), "{e}");
        let mut f = Sffd::from_hexahedra(points, &[[0, 1, 2, 3, 4, 5, 6, 7]], 1).unwrap();
        assert!(f.set_vectors(vec![DVec3::ZERO; 7]).is_err());
    }
}
