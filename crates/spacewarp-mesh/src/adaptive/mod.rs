//! The adaptive surface: a triangle mesh that refines and decimates itself
//! between the small steps of a deformation (survey §3.2; A. Angelidis,
//! G. Wyvill, M.-P. Cani, "Sweepers", 2004; after Gain and Dodgson 1999).
//!
//! # What it guarantees
//! Made from a closed, manifold, consistently oriented mesh (anything else
//! is refused), after every step:
//! * the surface is closed, manifold and consistently oriented;
//! * no two of its faces meet where they should not: faces that share a
//!   vertex meet only there, faces that share an edge do not lie folded
//!   flat on each other, other faces do not meet at all. Every split,
//!   collapse, flip, vertex removal and move is tested against the faces
//!   nearby with exact predicates ([`crate::measure::faces_meet`]) and is not
//!   made, or is redone, where it would make two meet;
//! * every vertex a step moved lies where the step's map takes it, to the
//!   bit, except the vertices held back where following the map would make
//!   faces meet ([`AdaptiveStats::held`]: collision handling, beyond the
//!   survey);
//! * the edges the step touched lie within [L_min/20, L_max], except where
//!   no collapse, flip, removal or relaxation can take a tiny edge away
//!   without breaking one of the guarantees above (the soak test counts
//!   those, `SOAK_KEEP_GOING`);
//! * a step the surface cannot follow — a map not finite at a vertex, a
//!   vertex beyond 2³⁰ L_max of the origin ([`MAX_REACH`]), an edge stretched
//!   past 1024 L_max ([`MAX_STRETCH`]), a motion no split shortens, or a
//!   refinement past a budget ([`AdaptiveParams::max_faces`],
//!   [`AdaptiveParams::step_faces`]) — ends the refinement: the surface is
//!   from then on only moved, and [`AdaptiveMesh::stopped`] says why, naming
//!   the vertex or the budget (the runner, the command line, Python and the
//!   modeler report it and keep the mesh);
//! * a step costs what it touches: vertices are found through a grid of
//!   cell L_max, faces by their boxes through a hierarchy of grids
//!   (`index.rs`), both kept up to date by every change, so that a long face
//!   costs no more than a short one and no pass walks the whole mesh; and
//!   every change is journaled by slot ([`AdaptiveMesh::take_changes`]), so
//!   that a viewer sends only what a step changed.
//!
//! # The algorithm
//! Every vertex keeps two states, its position and normal before and after
//! the current step f_k. [`AdaptiveMesh::step`] (`step.rs`) reads as the
//! survey's algorithm, with the passes beyond it that the soak test
//! (`tests/soak.rs`, whose doc tells what its sessions found) showed were
//! needed:
//! 1. find the vertices in the step's support;
//! 2. split, before the move, the long edges over which f_k is far from
//!    affine (`refine.rs`);
//! 3. move, and where the move makes faces meet, undo it, split those faces
//!    and move again, up to ten rounds, then hold vertices back
//!    (`collide.rs`);
//! 4. stop, where the surface cannot follow the step (`step.rs`);
//! 5. refine: split the edges too long, too bent or too far from their
//!    fictitious curve (`refine.rs`; the curve and the criteria in
//!    `geometry.rs`);
//! 6. decimate and flip: collapse the edges too short and flat, and tiny
//!    ones regardless (`decimate.rs`), flip slivers (`flip.rs`), and a few
//!    more rounds of both at the tiny edges left;
//! 7. relax the ends of the tiny edges nothing could remove (`relax.rs`);
//! 8. commit: the two states agree again.
//!
//! # The modules
//! * `topology.rs`: the corner table (three vertices per face, and for
//!   every corner the opposite corner across its edge) and its operations —
//!   split, collapse, flip — each keeping the indices and the journal up to
//!   date for the faces it changed;
//! * `geometry.rs`: the fictitious vertex of eq. 72–74 and the split and
//!   collapse criteria of §3.2;
//! * `index.rs`: the vertex grid and the face index;
//! * `journal.rs`: the slots changed, for a viewer and for undo;
//! * `refine.rs`, `collide.rs`, `decimate.rs`, `flip.rs`, `relax.rs`: one
//!   pass each, its rules and its tests;
//! * `step.rs`: the driver, and the conditions that stop the refinement;
//! * `tests.rs`: the invariants after every step of whole sessions.

use crate::Mesh;
use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};
use spacewarp::math::real::{acos, cos};
use spacewarp::{Aabb, Deformation};

mod collide;
mod decimate;
mod flip;
mod geometry;
mod index;
mod journal;
mod refine;
mod relax;
mod step;
mod topology;

#[cfg(test)]
mod fixtures;
#[cfg(test)]
mod tests;

pub use geometry::fictitious_vertex;
use geometry::{angles_clearly_above_10_degrees, middle, min_angle, segment_distance};
use index::{FaceIndex, Grid};
use journal::Journal;
pub use journal::{Changes, Slots};
use topology::{single_fans, twins};

const NONE: u32 = u32::MAX;

/// How many times a step's move may be undone and made again after splitting
/// the faces that it made cross another face.
const MOVE_ROUNDS: usize = 10;

/// A collapse may turn no remaining face by more than acos(COLLAPSE_TILT).
const COLLAPSE_TILT: f64 = 0.5;

/// The grid's cells are numbered by i32: a step that takes a vertex
/// beyond 2³⁰ L_max of the origin stops the refinement (every vertex there
/// would share one cell, and every test would walk them all).
pub const MAX_REACH: f64 = (1u64 << 30) as f64;

/// A step that lengthens an edge beyond 1024 L_max stops the refinement:
/// following it would take about a million faces for each face there.
pub const MAX_STRETCH: f64 = 1024.0;

/// Why the adaptive surface stopped refining ([`AdaptiveMesh::stopped`]):
/// from that step on it is only moved. Vertices are numbered as in
/// [`AdaptiveMesh::to_mesh`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stopped {
    /// A step left the vertex's position not finite (its map undefined there).
    NonFinite {
        /// The vertex.
        vertex: usize,
        /// Where it went.
        position: DVec3,
    },
    /// A step took the vertex farther than `limit` ([`MAX_REACH`] L_max)
    /// from the origin along an axis.
    TooFar {
        /// The vertex.
        vertex: usize,
        /// Where it went.
        position: DVec3,
        /// The reach.
        limit: f64,
    },
    /// A step stretched an edge at the vertex to `length`, over `limit`
    /// ([`MAX_STRETCH`] L_max).
    Stretched {
        /// The vertex.
        vertex: usize,
        /// The edge's length.
        length: f64,
        /// The longest edge the surface refines.
        limit: f64,
    },
    /// A motion the surface cannot follow: the step took the middle of an
    /// edge at the vertex `reach` from one of the edge's ends, more than
    /// twice the `length` of the edge's image. Splitting the edge would not
    /// shorten it (a smooth map takes the middle near the middle of the
    /// image: a half is longer than the whole only where the step turns the
    /// edge's ends by more than 240° about each other, as a twist of 10¹⁰
    /// degrees does to every edge).
    Unresolved {
        /// The vertex.
        vertex: usize,
        /// The length of the edge's image.
        length: f64,
        /// The distance from the middle's image to the farther end.
        reach: f64,
    },
    /// The refinement of one step would pass a budget of the surface's
    /// ([`AdaptiveParams::step_faces`] or [`AdaptiveParams::max_faces`]).
    Budget {
        /// The `[adaptive]` field of the budget: `step_faces` or `max_faces`.
        field: &'static str,
        /// Its value.
        limit: usize,
    },
}

/// The default of [`AdaptiveParams::max_faces`]: about 2 GB of surface.
pub const DEFAULT_MAX_FACES: usize = 10_000_000;

/// The default of [`AdaptiveParams::step_faces`].
pub const DEFAULT_STEP_FACES: usize = 1_000_000;

/// The default [`AdaptiveParams::travel_max`], in L_max. Measured on a 360°
/// and a 720° twist of an icosphere of level 5 (L_max = 0.05): the cost of a
/// step grows fast with its travel (the 720° in one step took 22 s, in 4 to
/// 16 substeps 5 to 7 s), while each step costs at least one pass over the
/// vertices it moves (the 360° took 2.8 s in 1 to 8 substeps, 7 s in 32).
pub const DEFAULT_TRAVEL: f64 = 32.0;

/// The most substeps one step is split into; a deformation that would need
/// more is applied as one step, which the budgets then judge.
pub const MAX_SUBSTEPS: usize = 1024;

/// Parameters of the adaptive surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveParams {
    /// L_max: the longest edge allowed, and the grid's cell.
    pub edge_max: f64,
    /// L_min: below it edges may be collapsed (default L_max/2).
    pub edge_min: f64,
    /// θ_max in radians: split when the normals differ by more (default 20°).
    pub angle_max: f64,
    /// θ_min in radians: collapse only when the normals differ by less (default 5°).
    pub angle_min: f64,
    /// The most faces the surface may have ([`DEFAULT_MAX_FACES`]): a step
    /// whose refinement would pass it is refused ([`Stopped::Budget`]).
    pub max_faces: usize,
    /// The most faces one step's refinement may make ([`DEFAULT_STEP_FACES`];
    /// two a split): past it the step is refused ([`Stopped::Budget`]).
    pub step_faces: usize,
    /// The farthest one step may carry a point along its path
    /// ([`DEFAULT_TRAVEL`] L_max): a deformation that can be split into
    /// substeps ([`Deformation::substeps`], a twist) and carries points
    /// farther is applied as that many equal substeps, the surface updated
    /// after each (§3.2).
    pub travel_max: f64,
}

impl AdaptiveParams {
    /// The defaults for a longest edge `edge_max`.
    #[must_use]
    pub fn new(edge_max: f64) -> Self {
        Self {
            edge_max,
            edge_min: edge_max / 2.0,
            angle_max: 20f64.to_radians(),
            angle_min: 5f64.to_radians(),
            max_faces: DEFAULT_MAX_FACES,
            step_faces: DEFAULT_STEP_FACES,
            travel_max: DEFAULT_TRAVEL * edge_max,
        }
    }

    /// The parameters of a recipe's `[adaptive]` table.
    #[must_use]
    pub fn from_spec(s: &spacewarp::recipe::AdaptiveSpec) -> Self {
        Self {
            edge_max: s.edge_max,
            edge_min: s.edge_min.unwrap_or(s.edge_max / 2.0),
            angle_max: s.angle_max_deg.to_radians(),
            angle_min: s.angle_min_deg.to_radians(),
            max_faces: s.max_faces.unwrap_or(DEFAULT_MAX_FACES),
            step_faces: s.step_faces.unwrap_or(DEFAULT_STEP_FACES),
            travel_max: s.travel_max.unwrap_or(DEFAULT_TRAVEL * s.edge_max),
        }
    }

    /// Checks the parameters.
    ///
    /// # Errors
    /// A value that is not positive and finite, or L_min ≥ L_max, or θ_min > θ_max.
    pub fn validate(&self) -> Result<(), AdaptiveError> {
        let bad = |field: &'static str, v: f64| Err(AdaptiveError::Param { field, value: v });
        if !(self.edge_max.is_finite() && self.edge_max > 0.0) {
            return bad("edge_max", self.edge_max);
        }
        if !(self.edge_min.is_finite() && self.edge_min > 0.0 && self.edge_min < self.edge_max) {
            return bad("edge_min", self.edge_min);
        }
        if !(self.angle_max.is_finite() && self.angle_max > 0.0) {
            return bad("angle_max_deg", self.angle_max.to_degrees());
        }
        if !(self.angle_min.is_finite() && self.angle_min >= 0.0 && self.angle_min <= self.angle_max) {
            return bad("angle_min_deg", self.angle_min.to_degrees());
        }
        // (Two faces a split: a budget below two allows none.)
        if self.max_faces < 2 {
            return bad("max_faces", self.max_faces as f64);
        }
        if self.step_faces < 2 {
            return bad("step_faces", self.step_faces as f64);
        }
        if !(self.travel_max.is_finite() && self.travel_max > 0.0) {
            return bad("travel_max", self.travel_max);
        }
        Ok(())
    }
}

/// Why a mesh cannot be made adaptive.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AdaptiveError {
    /// A parameter out of range.
    #[error("`{field}` = {value} is out of range: lengths must be positive with edge_min < edge_max, angles positive with angle_min <= angle_max, budgets of faces at least 2")]
    Param {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter of a recipe's `[adaptive]` table out of range.
    #[error("`adaptive.{field}` = {value} is out of range: lengths must be positive with edge_min < edge_max, angles positive with angle_min_deg <= angle_max_deg, budgets of faces at least 2")]
    RecipeParam {
        /// The field of the `[adaptive]` table.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// The mesh has a boundary or is not manifold.
    #[error("the adaptive surface needs a closed, manifold, consistently oriented mesh: {0}")]
    NotClosed(String),
}

impl AdaptiveError {
    /// The error of a parameter given by a recipe's `[adaptive]` table, named as such.
    #[must_use]
    pub fn in_recipe(self) -> Self {
        match self {
            Self::Param { field, value } => Self::RecipeParam { field, value },
            e => e,
        }
    }
}

/// What a step or a deformation did to the surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AdaptiveStats {
    /// Steps applied.
    pub steps: usize,
    /// Vertices moved, summed over the steps.
    pub moved: usize,
    /// Edges split.
    pub splits: usize,
    /// Edges collapsed (and the ends of tiny edges removed, a vertex each,
    /// where no collapse could be made).
    pub collapses: usize,
    /// Edges flipped to remove slivers.
    pub flips: usize,
    /// Moves undone and made again, after splitting the faces that they had
    /// made cross another face.
    pub redone_moves: usize,
    /// Vertices moved along the surface to lengthen an edge below L_min/20
    /// that could not be collapsed.
    pub relaxed: usize,
    /// Vertices held back short of where the step took them, so that no
    /// faces cross (collision handling: the surface there no longer follows
    /// the map).
    pub held: usize,
}

impl std::ops::AddAssign for AdaptiveStats {
    fn add_assign(&mut self, o: Self) {
        self.steps += o.steps;
        self.moved += o.moved;
        self.splits += o.splits;
        self.collapses += o.collapses;
        self.flips += o.flips;
        self.redone_moves += o.redone_moves;
        self.relaxed += o.relaxed;
        self.held += o.held;
    }
}

/// A closed triangle mesh that refines and decimates itself under deformation.
#[derive(Clone, Debug)]
pub struct AdaptiveMesh {
    params: AdaptiveParams,
    pos: Vec<DVec3>,
    nrm: Vec<DVec3>,
    /// The state before the current step (equal to the current one between steps).
    prev_pos: Vec<DVec3>,
    prev_nrm: Vec<DVec3>,
    vertex_alive: Vec<bool>,
    /// One face around each vertex.
    vertex_face: Vec<u32>,
    faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    /// For corner 3f + k (the edge from faces[f][k] to faces[f][k+1]), the
    /// corner of the same edge in the neighbouring face.
    twin: Vec<u32>,
    grid: Grid,
    /// Vertices whose two states differ during the current step.
    dirty: Vec<u32>,
    /// The live faces by their boxes, kept up to date by every change of
    /// a face's corners: the intersection tests' broad phase.
    boxes: FaceIndex,
    /// The number of live faces.
    live_faces: usize,
    /// Faces made by the current step's splits (against
    /// [`AdaptiveParams::step_faces`]).
    made: usize,
    /// Whether a step gave a vertex a position that is not finite (a map
    /// undefined there), or one the surface cannot refine around
    /// ([`Stopped`]). The surface is then only moved, not refined: the
    /// tests of splits and collapses mean nothing on such positions, and
    /// the caller reports the vertex ([`Self::stopped`]).
    undefined: bool,
    /// Why, for a vertex the surface cannot refine around (by its index
    /// here, not yet compacted).
    beyond: Option<Stopped>,
    /// The vertices that the current step holds back short of its map
    /// ([`Self::hold_back`]), and those made from them: their state after
    /// the step is not f of their state before it, so edges at them are
    /// split, and collapsed, at their middle in both states.
    held: FxHashSet<u32>,
    /// The slots changed since the last [`AdaptiveMesh::take_changes`].
    journal: Journal,
    /// The number of live vertices.
    live_vertices: usize,
    /// For each vertex slot, its first position in the list that
    /// [`Self::edges_around`] is walking; [`NONE`] between its calls.
    first_at: Vec<u32>,
    /// cos θ_max and cos θ_min ([`angle_beyond`]).
    cos_angle: [f64; 2],
}

impl AdaptiveMesh {
    /// The adaptive version of a closed, manifold, oriented mesh (normals are
    /// computed from the faces if it has none).
    ///
    /// # Errors
    /// Invalid parameters, or a mesh with a boundary or non-manifold edges.
    pub fn new(mesh: &Mesh, params: AdaptiveParams) -> Result<Self, AdaptiveError> {
        params.validate()?;
        let not_closed = || {
            let topo = mesh.topology();
            let (closed, manifold) = (topo.is_closed(), topo.is_manifold(mesh));
            if closed && manifold && !mesh.faces().is_empty() {
                AdaptiveError::NotClosed("faces are not consistently oriented".into())
            } else {
                AdaptiveError::NotClosed(format!(
                    "{} faces, closed: {closed}, manifold: {manifold}",
                    mesh.faces().len()
                ))
            }
        };
        if mesh.faces().is_empty() {
            return Err(not_closed());
        }
        let with_normals;
        let m = if mesh.normals().is_some() {
            mesh
        } else {
            let mut m = mesh.clone();
            m.recompute_normals();
            with_normals = m;
            &with_normals
        };
        let pos = m.positions().to_vec();
        let nrm = m.normals().map(<[DVec3]>::to_vec).unwrap_or_default();
        let faces = m.faces().to_vec();
        let live_faces = faces.len();
        // Closed, manifold and consistently oriented, checked on the half-edges
        // (one pass, no per-edge lists): every directed edge once, each with
        // its reverse, and the faces around every vertex one fan.
        let twin = twins(&faces, pos.len()).ok_or_else(not_closed)?;
        if !single_fans(&faces, &twin, pos.len()) {
            return Err(not_closed());
        }
        let mut vertex_face = vec![NONE; pos.len()];
        for (f, t) in faces.iter().enumerate() {
            for &v in t {
                vertex_face[v as usize] = f as u32;
            }
        }
        let mut grid = Grid::new(params.edge_max);
        for (i, p) in pos.iter().enumerate() {
            grid.insert(i as u32, *p);
        }
        Ok(Self {
            params,
            prev_pos: pos.clone(),
            prev_nrm: nrm.clone(),
            pos,
            nrm,
            vertex_alive: vertex_face.iter().map(|&f| f != NONE).collect(),
            vertex_face,
            face_alive: vec![true; faces.len()],
            faces,
            twin,
            grid,
            dirty: Vec::new(),
            boxes: FaceIndex::new(params.edge_max),
            live_faces,
            made: 0,
            undefined: false,
            beyond: None,
            held: FxHashSet::default(),
            journal: Journal::default(),
            live_vertices: 0,
            cos_angle: [cos(params.angle_max), cos(params.angle_min)],
            first_at: Vec::new(),
        }
        .indexed())
    }

    /// The mesh with its faces indexed by their boxes.
    fn indexed(mut self) -> Self {
        for f in 0..self.faces.len() as u32 {
            self.reindex(f);
        }
        self.journal = Journal::default();
        self.live_vertices = self.vertex_alive.iter().filter(|a| **a).count();
        self
    }

    /// Whether the vertex grid holds each live vertex once, in its cell,
    /// and the face index each live face once, where its box says, and
    /// nothing else: the surface's indices agree with its geometry. For
    /// tests; it costs a pass over the mesh.
    ///
    /// # Errors
    /// The first vertex or face out of place.
    #[doc(hidden)]
    pub fn check_indices(&self) -> Result<(), String> {
        let mut count = vec![0u32; self.pos.len()];
        for (k, c) in &self.grid.cells {
            for &v in c {
                count[v as usize] += 1;
                if !self.vertex_alive[v as usize] {
                    return Err(format!("vertex {v} is not alive but in the grid"));
                }
                let at = (self.pos[v as usize] / self.grid.cell).floor();
                if (at.x as i32, at.y as i32, at.z as i32) != *k {
                    return Err(format!("vertex {v} at {:?} is in the grid's cell {k:?}", self.pos[v as usize]));
                }
            }
        }
        if let Some(v) = (0..self.pos.len()).find(|&v| count[v] != u32::from(self.vertex_alive[v])) {
            return Err(format!("vertex {v} (alive: {}) is {} times in the grid", self.vertex_alive[v], count[v]));
        }
        for f in 0..self.faces.len() {
            let corners = self.face_alive[f].then(|| self.faces[f].map(|v| self.pos[v as usize]));
            if !self.boxes.holds(f as u32, corners) {
                return Err(format!("face {f} (alive: {}) is not where its box says", self.face_alive[f]));
            }
        }
        let alive = self.face_alive.iter().filter(|a| **a).count();
        if self.boxes.len() != alive {
            return Err(format!("the face index lists {} faces, {alive} are alive", self.boxes.len()));
        }
        Ok(())
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &AdaptiveParams {
        &self.params
    }

    /// The first vertex whose position is not finite (a step's map was
    /// undefined there), numbered as in [`Self::to_mesh`], with its position.
    #[must_use]
    pub fn first_non_finite(&self) -> Option<(usize, DVec3)> {
        let alive = self.vertex_alive.iter().enumerate().filter(|(_, a)| **a).map(|(i, _)| self.pos[i]);
        alive.enumerate().find(|(_, p)| !p.is_finite())
    }

    /// The current surface as a compact mesh. A vertex that is not finite
    /// (which [`Self::first_non_finite`] names) is kept as it is, with its
    /// normal, as [`Mesh::deform`] keeps one.
    #[must_use]
    pub fn to_mesh(&self) -> Mesh {
        let mut remap = vec![NONE; self.pos.len()];
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for (i, alive) in self.vertex_alive.iter().enumerate() {
            if *alive {
                remap[i] = positions.len() as u32;
                positions.push(self.pos[i]);
                normals.push(self.nrm[i]);
            }
        }
        let faces = self
            .faces
            .iter()
            .zip(&self.face_alive)
            .filter(|(_, a)| **a)
            .map(|(f, _)| f.map(|v| remap[v as usize]))
            .collect();
        if positions.iter().chain(&normals).all(|p| p.is_finite()) {
            // Live faces name live vertices: nothing here can fail.
            Mesh::new(positions, faces).and_then(|m| m.with_normals(normals)).unwrap_or_default()
        } else {
            Mesh::from_deformed_parts(positions, normals, faces)
        }
    }

    /// Renumbers the surface in place as [`Self::to_mesh`] numbers it (the
    /// live vertices and faces in order), between steps: the state that
    /// [`Self::new`] makes from that mesh, field for field (a test checks
    /// it), so that the next entry can start from it at once. Passes over
    /// the arrays and the indices' lists, without the hashing that a new
    /// surface costs (most of a modeler gesture's press on a large mesh).
    pub fn compact(&mut self) {
        let ranks = |alive: &[bool]| {
            let mut r = 0u32;
            alive
                .iter()
                .map(|&a| {
                    let x = if a { r } else { NONE };
                    r += u32::from(a);
                    x
                })
                .collect::<Vec<u32>>()
        };
        let (vmap, fmap) = (ranks(&self.vertex_alive), ranks(&self.face_alive));
        let keep = |v: &mut Vec<DVec3>, alive: &[bool]| {
            let mut i = 0;
            v.retain(|_| {
                i += 1;
                alive[i - 1]
            });
        };
        keep(&mut self.pos, &self.vertex_alive);
        keep(&mut self.nrm, &self.vertex_alive);
        self.prev_pos.clone_from(&self.pos);
        self.prev_nrm.clone_from(&self.nrm);
        let mut faces = Vec::with_capacity(self.live_faces);
        let mut twin = Vec::with_capacity(3 * self.live_faces);
        for (f, t) in self.faces.iter().enumerate() {
            if self.face_alive[f] {
                faces.push(t.map(|v| vmap[v as usize]));
                for k in 0..3 {
                    let c = self.twin[3 * f + k];
                    twin.push(3 * fmap[(c / 3) as usize] + c % 3);
                }
            }
        }
        let mut vertex_face = vec![NONE; self.pos.len()];
        for (f, t) in faces.iter().enumerate() {
            for &v in t {
                vertex_face[v as usize] = f as u32;
            }
        }
        self.vertex_alive = vertex_face.iter().map(|&f| f != NONE).collect();
        self.vertex_face = vertex_face;
        self.face_alive = vec![true; faces.len()];
        self.faces = faces;
        self.twin = twin;
        self.grid.renumber(&vmap);
        self.boxes.renumber(&fmap, self.faces.len());
        self.live_vertices = self.vertex_alive.iter().filter(|a| **a).count();
        self.dirty.clear();
        self.held.clear();
        self.made = 0;
        self.journal = Journal::default();
    }

    /// Number of live faces.
    #[must_use]
    pub fn face_count(&self) -> usize {
        self.live_faces
    }

    /// Number of live vertices.
    #[must_use]
    pub fn vertex_count(&self) -> usize {
        self.live_vertices
    }

    /// The lengths of the live edges with both ends in `b` (all edges for `None`).
    #[must_use]
    pub fn edge_lengths(&self, b: Option<&Aabb>) -> Vec<f64> {
        let mut out = Vec::new();
        for (f, t) in self.faces.iter().enumerate() {
            if !self.face_alive[f] {
                continue;
            }
            for k in 0..3 {
                let (x, y) = (t[k], t[(k + 1) % 3]);
                if x < y {
                    let (p, q) = (self.pos[x as usize], self.pos[y as usize]);
                    if b.is_none_or(|b| b.contains(p) && b.contains(q)) {
                        out.push((p - q).length());
                    }
                }
            }
        }
        out
    }
}
