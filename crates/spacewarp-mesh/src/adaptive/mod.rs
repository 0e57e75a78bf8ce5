//! The adaptive surface: a triangle mesh that refines and decimates itself
//! between the small steps of a deformation (survey §3.2; A. Angelidis,
//! G. Wyvill, M.-P. Cani, "Sweepers", 2004; after Gain and Dodgson 1999).
//!
//! Every vertex keeps two states, its position and normal before and after the
//! current step f_k. After each step, the edges with a vertex that the step
//! moved are examined:
//!
//! * **split** if its length exceeds L_max, or the angle between its normals
//!   exceeds θ_max, or its fictitious vertex lies farther than L_max/20 from its
//!   midpoint. The new vertex is made in the pre-step state, on the fictitious
//!   curve of the pre-step edge, and deformed by f_k (its normal by the co-matrix).
//!   Where the four new faces would then cross a face nearby (another sheet
//!   within the curve's bulge: a fold, or a second shape), the edge is split
//!   at its middle instead, which leaves the surface where it is; a split that
//!   would cross even there is not made. "Cross" is decided exactly for every
//!   pair ([`crate::measure::faces_meet`]): faces that share a vertex must not
//!   meet beyond it, faces that share an edge must not lie folded flat on
//!   each other. Beyond the survey: in the soak test's sessions most of the
//!   faces that crossed were made by refinement, not by the steps' moves.
//! * **split before the move**, beyond the survey: an edge of the support
//!   longer than L_max over which the step is far from affine (its middle's
//!   image more than L_max/20 from the middle of its ends' images) is split
//!   first, along Rivara's longest-edge path, so that large faces are not
//!   bent by a move they cannot follow (the soak test's coarse sessions
//!   found moves that made faces cross with no split or collapse involved).
//! * **move again**, beyond the survey: after a step's move, the pairs of
//!   faces around the moved vertices that now meet (exact predicates;
//!   candidates swept in columns, pairs that the move left alike skipped, and
//!   apart pairs whose corners' shifts differ by less than their distance
//!   before it, which cannot have met) have the move undone, their longest
//!   edges split before it (Rivara's path, the same checks as any split), and
//!   the move made again, up to ten rounds. The smooth step does not fold;
//!   its flat image does where a face whose corners the step moves alike is
//!   bent through a sheet closer than its curved image would be (the soak's
//!   two coarse sessions each came to such a move, under a rotating ball
//!   where det J is 1.000 at the vertices). The test costs about 5–10 % of
//!   the adaptive gesture benchmark.
//! * **hold back**, beyond the survey (collision handling): where faces
//!   still meet after those rounds (two sheets that a compressing step
//!   brings closer than faces at the refinement's floor can follow, or a
//!   map that does fold), the vertices of those faces and their neighbours
//!   stop part of the way (half, a quarter, … down to not moving at all,
//!   the hold widening to the faces that meet at each try) until no face
//!   meets another ([`AdaptiveStats::held`]). There the surface no longer
//!   follows the map; everywhere else it does, to the bit. Edges at held
//!   vertices are split and collapsed at their middles.
//! * **stop**: a step that leaves a vertex not finite, takes one beyond
//!   2³⁰ L_max of the origin (the grid's reach) or lengthens an edge past
//!   1024 L_max ends the refinement: from then on the surface is only moved,
//!   and [`AdaptiveMesh::stopped`] says why (the runner, the command line,
//!   Python and the modeler report it and keep the mesh).
//! * **collapse** if its length is below L_min (default L_max/2), the angle
//!   between its normals below θ_min and its fictitious vertex within L_min/20 of
//!   its midpoint — or, regardless, if it is shorter than L_min/20 (then even
//!   with both ends outside the step's support, where a split's new vertex
//!   outside the support box can make one: found by the soak test). The survivor
//!   is placed on the pre-step fictitious curve and deformed by f_k. A collapse
//!   that would break the link condition, tilt a face by more than 60°, make an
//!   edge longer than L_max, or make a face cross a neighbouring one or
//!   another moved face (exact predicates on the faces the grid finds nearby)
//!   is not made.
//! * **collapse**, regardless of the normals, the shortest edge of a
//!   degenerate face (its height over its longest edge below L_min/20: a
//!   needle, or a cap whose third vertex lies on its longest edge), with the
//!   same checks: the smooth map of the next step can turn such a face over.
//! * **flip** an edge whose two faces have an angle below 10° when the flip
//!   raises their smallest angle and changes the surface by less than
//!   L_max/20 (slivers, which compressing steps leave where the collapse
//!   criteria keep their short edges). Flips are beyond the survey, whose
//!   surface only splits and collapses. Without them and the degenerate
//!   collapses, the soak test's random sessions on the coarse sphere
//!   (`tests/soak.rs`, seeds 3–6) made faces cross after 13 to 24 gestures;
//!   with them after 41 to 58. Faces still cross in the end: see the test.
//! * **unlink** an edge below L_min/20 whose ends share a third
//!   neighbour w besides the two vertices opposite it (the link condition
//!   refuses its collapse: the edges between the three bound no face):
//!   the edge from an end to w is flipped, where the flip keeps the
//!   surface valid, and the collapse is tried again. Beyond the survey;
//!   found by the soak test (fine seed 8, gesture 77).
//! * **remove an end** of an edge below L_min/20 (or the shortest of a
//!   degenerate face) whose ends share a third neighbour, where no flip
//!   could unlink it: the vertex goes and its ring is filled with the fan
//!   of faces from one of its neighbours that leaves every vertex three
//!   neighbours or more, its new edges within [L_min/20, L_max], the
//!   removed vertex within L_max/20 of the new faces and every face clear
//!   of the others (a vertex removal keeps the link condition where the
//!   collapse cannot). Beyond the survey; found by the soak test (fine
//!   seed 8, gesture 95: a swirl had crushed a cluster of vertices nearly
//!   onto a line).
//! * **relax** an end of an edge below L_min/20 that none of these could
//!   remove: the vertex moves in the state before the step, in its tangent
//!   plane, towards the middle of its neighbours or away from the near one,
//!   and is deformed by the step again, where no face around it turns by
//!   more than 60° or meets another. A vertex of valence 3 beside
//!   a tiny edge, lying within L_max/20 of its neighbours' plane, may be
//!   removed even where its flattened face turns by up to 90°. Both beyond
//!   the survey, both found by the soak test.
//! * **collapse again** an edge below L_min/20 whose collapse was refused
//!   (almost always by the tilt check, a degenerate face beside it): after
//!   the flips have reshaped its neighbourhood, up to three more rounds of
//!   collapses and flips there alone. Beyond the survey; in the coarse soak
//!   session with seed 3 the first crossing came at gesture 85 with them and
//!   at 73 without, but the sessions diverge early, so that is one sample.
//!
//! The fictitious vertex is the middle of the cubic Hermite curve of eq. 72 with
//! the tangents of eq. 73, t_i = g − (g·n_i) n_i, g = v_1 − v_0:
//! c(½) = (v_0 + v_1)/2 + (t_0 − t_1)/8 = (v_0 + v_1 + ((g·n_1) n_1 − (g·n_0) n_0)/4)/2.
//! The survey's eq. 74 lost the normals from its last term (it adds the scalars
//! g·n_i to points); eq. 72 also prints (1 − u²) for the Hermite factors (1 − u)².
//!
//! The angle and fictitious-vertex criteria only split edges longer than
//! L_min/5, so that a sharp crease (whose normals differ by a fixed angle at
//! any scale) is refined down to that length and no further, and a new vertex
//! stays within a quarter of its edge from the middle (the curve's point, or the
//! midpoint where the curve bulges more at a crease): the halves stay near or
//! above the collapse threshold L_min/20 and the refinement terminates.
//!
//! Vertices are found through a uniform grid of cell L_max, and faces by
//! their boxes through a hierarchy of grids (`index.rs`), both kept up to
//! date under moves, splits, collapses and flips, so that a step costs what
//! it touches, a long face no more than a short one. Every change is also
//! journaled by slot ([`AdaptiveMesh::take_changes`]), so that a viewer
//! sends only what a step changed. The mesh is a corner table (three
//! vertices per face, and for every corner the opposite corner across its
//! edge); it must be closed and manifold.

use crate::Mesh;
use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};
use spacewarp::math::real::{acos, cos};
use spacewarp::{Aabb, Deformation};

mod index;
use index::{FaceIndex, Grid};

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
    /// cos θ_max and cos θ_min ([`angle_beyond`]).
    cos_angle: [f64; 2],
}

/// The slots of an [`AdaptiveMesh`] that changed since the last
/// [`AdaptiveMesh::take_changes`], each listed once, in the order of their
/// first change: what a viewer must send again to show the surface.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Changes {
    /// Vertices made or moved (position or normal).
    pub vertices: Vec<u32>,
    /// Faces made, removed, or whose corners were renamed or moved.
    pub faces: Vec<u32>,
}

impl Changes {
    /// Whether nothing changed.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty() && self.faces.is_empty()
    }
}

/// Collects [`Changes`], each slot once: a flag per slot, set while listed.
#[derive(Clone, Debug, Default)]
struct Journal {
    vertex_listed: Vec<bool>,
    face_listed: Vec<bool>,
    changes: Changes,
    /// Every vertex and face slot changed since the surface was made or
    /// compacted ([`AdaptiveMesh::changed_since_made`]).
    ever: [Vec<bool>; 2],
}

fn mark(flags: &mut Vec<bool>, i: u32) {
    let k = i as usize;
    if k >= flags.len() {
        flags.resize((k + 1).max(2 * flags.len()), false);
    }
    flags[k] = true;
}

fn list_once(listed: &mut Vec<bool>, list: &mut Vec<u32>, i: u32) {
    if !listed.get(i as usize).copied().unwrap_or(false) {
        mark(listed, i);
        list.push(i);
    }
}

impl Journal {
    fn vertex(&mut self, v: u32) {
        list_once(&mut self.vertex_listed, &mut self.changes.vertices, v);
        mark(&mut self.ever[0], v);
    }

    fn face(&mut self, f: u32) {
        list_once(&mut self.face_listed, &mut self.changes.faces, f);
        mark(&mut self.ever[1], f);
    }

    fn take(&mut self) -> Changes {
        let changes = std::mem::take(&mut self.changes);
        for &v in &changes.vertices {
            self.vertex_listed[v as usize] = false;
        }
        for &f in &changes.faces {
            self.face_listed[f as usize] = false;
        }
        changes
    }
}

/// The arrays of an [`AdaptiveMesh`] by slot, removed vertices and faces
/// included (flagged dead): a viewer mirrors these and sends again only
/// the slots [`AdaptiveMesh::take_changes`] lists. [`AdaptiveMesh::to_mesh`]
/// keeps the live slots in this order.
#[derive(Clone, Copy, Debug)]
pub struct Slots<'a> {
    /// Positions (after the last step).
    pub positions: &'a [DVec3],
    /// The deformation's normals (eq. 2).
    pub normals: &'a [DVec3],
    /// Whether each vertex slot is live.
    pub vertex_alive: &'a [bool],
    /// Faces, three vertex slots each.
    pub faces: &'a [[u32; 3]],
    /// Whether each face slot is live.
    pub face_alive: &'a [bool],
}

/// The faces of `pairs`, each once, sorted.
fn faces_of(pairs: Vec<[u32; 2]>) -> Vec<u32> {
    let mut faces: Vec<u32> = pairs.into_iter().flatten().collect();
    faces.sort_unstable();
    faces.dedup();
    faces
}

/// The middle of the edge (i, j) in one state (`pos`, `nrm`), with the
/// mean of its ends' normals.
fn middle(pos: &[DVec3], nrm: &[DVec3], i: usize, j: usize) -> (DVec3, DVec3) {
    (0.5 * (pos[i] + pos[j]), (nrm[i] + nrm[j]).try_normalize().unwrap_or(nrm[i]))
}

/// Whether the angle between the unit vectors `a` and `b`,
/// acos(a·b) (a·b clamped to [−1, 1]), exceeds `theta` (or equals it, with
/// `or_equal`), where `cos_theta` is cos θ to within 1e-15: the same answer,
/// bit for bit, without the arc cosine (a software one, for the same bits on
/// every machine, and a twentieth of a frame's time) except within 1e-12 of
/// the threshold. There the arc cosine decides as before; elsewhere the
/// cosine does: acos has a slope of at least 1 and is computed within an
/// ulp (under 5e-16 for angles up to π), so a cosine more than 1e-12 from
/// cos θ puts the computed angle on the same side of θ as the true one.
fn angle_beyond(a: DVec3, b: DVec3, theta: f64, cos_theta: f64, or_equal: bool) -> bool {
    let d = a.dot(b);
    if d.is_nan() {
        return false;
    }
    let x = d.clamp(-1.0, 1.0);
    if x < cos_theta - 1e-12 {
        true
    } else if x > cos_theta + 1e-12 {
        false
    } else if or_equal {
        acos(x) >= theta
    } else {
        acos(x) > theta
    }
}

/// For every corner 3f + k of `faces` (the edge from faces[f][k] to
/// faces[f][k+1]), the corner of the reverse edge; `None` when a directed
/// edge is in two faces or has no reverse (a boundary, or faces not
/// consistently oriented). The corners are sorted by the vertex they leave
/// (a counting sort), and each edge's reverse is looked for among those
/// leaving its end: no hashing, which made this most of the cost of
/// [`AdaptiveMesh::new`] on large meshes.
fn twins(faces: &[[u32; 3]], vertices: usize) -> Option<Vec<u32>> {
    let end = |c: u32| faces[(c / 3) as usize][(c % 3 + 1) as usize % 3];
    let mut start = vec![0u32; vertices + 1];
    for t in faces {
        for &v in t {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..vertices {
        start[v + 1] += start[v];
    }
    let mut leaving = vec![0u32; 3 * faces.len()];
    let mut fill = start.clone();
    for (f, t) in faces.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            leaving[fill[v as usize] as usize] = (3 * f + k) as u32;
            fill[v as usize] += 1;
        }
    }
    let from = |v: u32| &leaving[start[v as usize] as usize..start[v as usize + 1] as usize];
    for v in 0..vertices as u32 {
        let out = from(v);
        for (i, &c) in out.iter().enumerate() {
            if out[i + 1..].iter().any(|&d| end(d) == end(c)) {
                return None;
            }
        }
    }
    let mut twin = vec![NONE; 3 * faces.len()];
    for (f, t) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            twin[3 * f + k] = *from(b).iter().find(|&&d| end(d) == a)?;
        }
    }
    Some(twin)
}

/// Whether the faces around every vertex form one fan: walking from a face
/// across the edge before the vertex's corner (to its twin) comes back after
/// visiting every face at the vertex.
fn single_fans(faces: &[[u32; 3]], twin: &[u32], vertices: usize) -> bool {
    let mut corners = vec![0u32; vertices];
    let mut first = vec![NONE; vertices];
    for (f, t) in faces.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            corners[v as usize] += 1;
            if first[v as usize] == NONE {
                first[v as usize] = (3 * f + k) as u32;
            }
        }
    }
    (0..vertices).all(|v| {
        let start = first[v];
        if start == NONE {
            return true;
        }
        let mut c = start;
        let mut seen = 0u32;
        loop {
            seen += 1;
            if seen > corners[v] {
                return false;
            }
            // The edge into v in this face is the corner before c; its twin runs out of v in the next face.
            let (f, k) = (c / 3, c % 3);
            let into = 3 * f + (k + 2) % 3;
            c = twin[into as usize];
            if c == start {
                break;
            }
        }
        seen == corners[v]
    })
}

/// The fictitious vertex c(½) of eq. 72–74 (with the normals restored).
#[inline]
#[must_use]
pub fn fictitious_vertex(v0: DVec3, n0: DVec3, v1: DVec3, n1: DVec3) -> DVec3 {
    let g = v1 - v0;
    0.5 * (v0 + v1 + (g.dot(n1) * n1 - g.dot(n0) * n0) * 0.25)
}

/// The smallest angle of a triangle (0 for a degenerate one).
fn min_angle(t: [DVec3; 3]) -> f64 {
    (0..3)
        .map(|i| {
            let (u, v) = (t[(i + 1) % 3] - t[i], t[(i + 2) % 3] - t[i]);
            spacewarp::math::real::atan2(u.cross(v).length(), u.dot(v))
        })
        .fold(f64::INFINITY, f64::min)
}

/// The distance between the segments pq and rs.
fn segment_distance(p: DVec3, q: DVec3, r: DVec3, s: DVec3) -> f64 {
    let (d1, d2, w) = (q - p, s - r, p - r);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(w));
    let (b, c) = (d1.dot(d2), d1.dot(w));
    let denom = a * e - b * b;
    let mut t = if denom > 1e-300 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut u = if e > 0.0 { (b * t + f) / e } else { 0.0 };
    if u < 0.0 {
        u = 0.0;
        t = if a > 0.0 { (-c / a).clamp(0.0, 1.0) } else { 0.0 };
    } else if u > 1.0 {
        u = 1.0;
        t = if a > 0.0 { ((b - c) / a).clamp(0.0, 1.0) } else { 0.0 };
    }
    ((p + d1 * t) - (r + d2 * u)).length()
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

    /// Brings the face's entry in the index up to date (out of it if it
    /// is no longer alive).
    fn reindex(&mut self, face: u32) {
        self.journal.face(face);
        let f = face as usize;
        let corners = self.face_alive[f].then(|| self.faces[f].map(|v| self.pos[v as usize]));
        self.boxes.update(face, corners);
    }

    /// Brings the entries of the faces around `v` up to date.
    fn reindex_around(&mut self, v: u32) {
        let f0 = self.vertex_face[v as usize];
        if f0 == NONE {
            return;
        }
        let mut around = [0u32; 16];
        let mut more = Vec::new();
        let mut n = 0;
        self.for_each_outgoing(v, |e| {
            if n < around.len() {
                around[n] = e / 3;
                n += 1;
            } else {
                more.push(e / 3);
            }
        });
        for &face in around[..n].iter().chain(&more) {
            self.reindex(face);
        }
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

    /// The surface's arrays by slot, dead ones included.
    #[must_use]
    pub fn slots(&self) -> Slots<'_> {
        Slots {
            positions: &self.pos,
            normals: &self.nrm,
            vertex_alive: &self.vertex_alive,
            faces: &self.faces,
            face_alive: &self.face_alive,
        }
    }

    /// The slots changed since the last call (or since the surface was
    /// made), each once; the list starts afresh. A step costs what it
    /// touches, and so does this: a viewer that sends only these slots
    /// sends what a gesture changed, not the mesh.
    pub fn take_changes(&mut self) -> Changes {
        self.journal.take()
    }

    /// Flags of the vertex and face slots that any step changed since the
    /// surface was made or compacted, whatever [`Self::take_changes`] has
    /// handed out (a slot past the end of a list is unchanged): what an undo
    /// record of the whole gesture needs.
    #[must_use]
    pub fn changed_since_made(&self) -> [&[bool]; 2] {
        [&self.journal.ever[0], &self.journal.ever[1]]
    }

    /// Applies a deformation: step by step if it is stepped, else as one step.
    pub fn deform(&mut self, d: &dyn Deformation) -> AdaptiveStats {
        let mut stats = AdaptiveStats::default();
        match d.as_stepped() {
            Some(s) => {
                for k in 0..s.step_count() {
                    if let Some(step) = s.step(k) {
                        stats += self.deform(step);
                    }
                }
            }
            None => stats += self.step(d),
        }
        stats
    }

    /// One step f_k: move the vertices in its support, then split and collapse.
    pub fn step(&mut self, f: &dyn Deformation) -> AdaptiveStats {
        self.held.clear();
        self.made = 0;
        let mut touched = self.in_step_support(f);
        if self.undefined {
            self.move_vertices(f, &touched);
            return AdaptiveStats { steps: 1, moved: touched.len(), ..AdaptiveStats::default() };
        }
        let before = self.pos.len();
        let mut presplits = self.refine_before_move(f, &touched);
        touched.extend((before..self.pos.len()).map(|v| v as u32));
        // The smooth map does not fold, but flat faces that cannot follow it
        // may pass through a sheet nearby: such a move is undone, the faces
        // it made cross are split, and it is made again (a few rounds).
        let (mut redone, mut held) = (0, 0);
        loop {
            self.move_vertices(f, &touched);
            if touched.iter().any(|&v| !self.pos[v as usize].is_finite()) {
                self.undefined = true;
                return AdaptiveStats { steps: 1, moved: touched.len(), splits: presplits, ..AdaptiveStats::default() };
            }
            if let Some(why) = self.beyond_reach(&touched).or_else(|| self.first_unresolved(f, &touched)) {
                self.undefined = true;
                self.beyond = Some(why);
                return AdaptiveStats { steps: 1, moved: touched.len(), splits: presplits, ..AdaptiveStats::default() };
            }
            let crossing = self.crossing_faces(&touched);
            if crossing.is_empty() {
                break;
            }
            if redone == MOVE_ROUNDS {
                held = self.hold_back(&crossing);
                break;
            }
            self.undo_move(&touched);
            let before = self.pos.len();
            let splits = self.split_faces(f, &crossing);
            if splits == 0 {
                // The same move again: the long faces are those found after it.
                self.move_vertices(f, &touched);
                held = self.hold_back(&crossing);
                break;
            }
            presplits += splits;
            touched.extend((before..self.pos.len()).map(|v| v as u32));
            redone += 1;
        }
        let mut stats =
            AdaptiveStats { steps: 1, moved: touched.len(), redone_moves: redone, held, ..AdaptiveStats::default() };
        let before = self.pos.len();
        stats.splits = presplits + self.refine(f, &touched);
        if self.undefined {
            // Past a budget, or a motion the surface cannot follow: the step
            // is refused ([`Self::stopped`]), its surface dropped.
            return stats;
        }
        let mut around: Vec<u32> = touched.clone();
        around.extend((before..self.pos.len()).map(|v| v as u32));
        let mut refused = Vec::new();
        stats.collapses = self.decimate(f, &around, &mut refused, &mut stats.flips);
        stats.flips += self.flip_slivers(&around);
        // Edges below L_min/20 whose collapse was refused (a degenerate face
        // beside them would turn over) may go once flips have reshaped their
        // neighbourhood: a few more rounds there alone.
        for _ in 0..3 {
            refused.retain(|&v| self.vertex_alive[v as usize]);
            if refused.is_empty() {
                break;
            }
            let again = std::mem::take(&mut refused);
            let mut flips = 0;
            let collapses = self.decimate(f, &again, &mut refused, &mut flips);
            let mut near: Vec<u32> =
                again.iter().chain(&refused).copied().filter(|&v| self.vertex_alive[v as usize]).collect();
            near.sort_unstable();
            near.dedup();
            flips += self.flip_slivers(&near);
            stats.collapses += collapses;
            stats.flips += flips;
            if collapses + flips == 0 {
                break;
            }
        }
        refused.retain(|&v| self.vertex_alive[v as usize]);
        refused.sort_unstable();
        refused.dedup();
        stats.relaxed = self.relax_tiny(f, &refused);
        // Between steps the two states agree.
        around.append(&mut self.dirty);
        for &v in &around {
            let i = v as usize;
            self.prev_pos[i] = self.pos[i];
            self.prev_nrm[i] = self.nrm[i];
        }
        stats
    }

    /// Moves each end of an edge below L_min/20 among `vs` (edges whose
    /// collapse every check refused: a third common neighbour of its ends
    /// breaks the link condition, say) along the surface, towards the middle
    /// of its neighbours, half-way there or away from the near one, the first
    /// of these that keeps its edges within [L_min/20, L_max] and passes
    /// [`Self::can_move`]; the number moved. Beyond the survey (tangential relaxation, as remeshers
    /// do): the vertex moves in the state before the step, in its tangent
    /// plane there, and is deformed by `f` again, so the two states agree.
    fn relax_tiny(&mut self, f: &dyn Deformation, vs: &[u32]) -> usize {
        let tiny = self.params.edge_min / 20.0;
        let mut relaxed = 0;
        for &v in vs {
            let ring = self.ring(v);
            let i = v as usize;
            let Some(&near) = ring.iter().find(|&&w| (self.pos[w as usize] - self.pos[i]).length() < tiny) else {
                continue;
            };
            let (p, n) = (self.prev_pos[i], self.prev_nrm[i].normalize_or_zero());
            let along = |d: DVec3| d - n * d.dot(n);
            if self.is_held(i) {
                // Its place after the step is not f of a place before it.
                continue;
            }
            // Towards the middle of the ring, half-way there, or straight
            // away from the near neighbour to twice the bound.
            let centre = ring.iter().map(|&w| self.prev_pos[w as usize]).sum::<DVec3>() / ring.len() as f64;
            let away = along(p - self.prev_pos[near as usize]).normalize_or_zero() * 2.0 * tiny;
            let to = [along(centre - p), 0.5 * along(centre - p), away];
            let Some((pre, post, post_n)) = to.into_iter().find_map(|d| {
                let pre = p + d;
                let (post, post_n) = f.apply_with_normal(pre, self.prev_nrm[i]);
                let lengths_ok = ring.iter().all(|&w| {
                    let l = (self.pos[w as usize] - post).length();
                    (tiny..=self.params.edge_max).contains(&l)
                });
                (d != DVec3::ZERO && lengths_ok && self.can_move(v, post)).then_some((pre, post, post_n))
            }) else {
                continue;
            };
            self.grid.moved(v, self.pos[i], post);
            self.pos[i] = post;
            self.nrm[i] = post_n;
            self.journal.vertex(v);
            self.prev_pos[i] = pre;
            self.dirty.push(v);
            self.reindex_around(v);
            relaxed += 1;
        }
        relaxed
    }

    /// Whether vertex `v` may move to `at`: no face around it turns by more
    /// than acos([`COLLAPSE_TILT`]) or meets another face where it should not.
    fn can_move(&self, v: u32, at: DVec3) -> bool {
        let mut fan: Vec<(u32, [u32; 3], [DVec3; 3])> = Vec::new();
        let mut turned = false;
        self.for_each_outgoing(v, |e| {
            let face = e / 3;
            let t = self.faces[face as usize];
            let p = t.map(|x| if x == v { at } else { self.pos[x as usize] });
            turned |= self.turns(t.map(|x| self.pos[x as usize]), p, COLLAPSE_TILT);
            fan.push((face, t, p));
        });
        !turned && !self.faces_intersect(&fan, &[], (NONE, NONE))
    }

    /// Moves the `touched` vertices by `f`, keeping their places before it.
    fn move_vertices(&mut self, f: &dyn Deformation, touched: &[u32]) {
        let moved: Vec<(DVec3, DVec3)> =
            touched.par_iter().map(|&v| f.apply_with_normal(self.pos[v as usize], self.nrm[v as usize])).collect();
        for (&v, (p, n)) in touched.iter().zip(moved) {
            let i = v as usize;
            self.prev_pos[i] = self.pos[i];
            self.prev_nrm[i] = self.nrm[i];
            if self.pos[i] != p || self.nrm[i] != n {
                // A vertex of the support box that the map leaves in place is not listed.
                self.journal.vertex(v);
            }
            self.grid.moved(v, self.pos[i], p);
            self.pos[i] = p;
            self.nrm[i] = n;
        }
        for &v in touched {
            self.reindex_around(v);
        }
    }

    /// The first of the moved vertices (by their order in `touched`) that
    /// lies beyond [`MAX_REACH`] L_max of the origin, else the lowest-numbered
    /// end of an edge that the step lengthened beyond [`MAX_STRETCH`] L_max,
    /// if any. Such an edge's faces have boxes of a side over MAX_STRETCH/√3
    /// L_max: the face index, brought up to date by the move, lists them
    /// apart from the short ones.
    fn beyond_reach(&self, touched: &[u32]) -> Option<Stopped> {
        let (far, long) = (MAX_REACH * self.params.edge_max, MAX_STRETCH * self.params.edge_max);
        if let Some(&v) = touched.par_iter().find_first(|&&v| self.pos[v as usize].abs().max_element() >= far) {
            return Some(Stopped::TooFar { vertex: v as usize, position: self.pos[v as usize], limit: far });
        }
        let stretched = |face: u32| {
            let t = self.faces[face as usize];
            (0..3).filter_map(move |k| {
                let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                let after = (self.pos[a] - self.pos[b]).length();
                (after > long && after > (self.prev_pos[a] - self.prev_pos[b]).length()).then_some((a.min(b), after))
            })
        };
        let mut large = Vec::new();
        self.boxes.larger_than(0.5 * long, |f| large.push(f));
        let edges = large.into_iter().filter(|&f| self.face_alive[f as usize]).flat_map(stretched);
        edges.min_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1))).map(|(vertex, length)| Stopped::Stretched {
            vertex,
            length,
            limit: long,
        })
    }

    /// Why the surface stopped refining, if it did: the first vertex that
    /// a step left not finite, beyond the surface's reach or with an edge
    /// it cannot refine, numbered as in [`Self::to_mesh`].
    #[must_use]
    pub fn stopped(&self) -> Option<Stopped> {
        if !self.undefined {
            // Every non-finite position sets it (a move's, or a new vertex's).
            return None;
        }
        if let Some((vertex, position)) = self.first_non_finite() {
            return Some(Stopped::NonFinite { vertex, position });
        }
        let compact = |v: usize| self.vertex_alive[..v].iter().filter(|a| **a).count();
        self.beyond.map(|why| match why {
            Stopped::TooFar { vertex, position, limit } => Stopped::TooFar { vertex: compact(vertex), position, limit },
            Stopped::Stretched { vertex, length, limit } => {
                Stopped::Stretched { vertex: compact(vertex), length, limit }
            }
            Stopped::Unresolved { vertex, length, reach } => {
                Stopped::Unresolved { vertex: compact(vertex), length, reach }
            }
            other => other,
        })
    }

    /// The faces of the pairs that [`Self::move_crossings`] finds, each once, sorted.
    fn crossing_faces(&self, touched: &[u32]) -> Vec<u32> {
        faces_of(self.move_crossings(touched))
    }

    /// Collision handling, beyond the survey: after a move that still makes
    /// the `crossing` faces meet once the rounds of splits are spent (or no
    /// split is left to make), the vertices of those
    /// faces and their neighbours are held back on the straight way from
    /// where the step found them to where it took them: half-way, then a
    /// quarter, an eighth, a sixteenth, then not moved at all, the hold
    /// widening to the faces that meet at each try, until no face meets
    /// another. The surface before the move met nothing, so this ends (at
    /// worst with every moved vertex held where it was) and no step leaves
    /// faces crossing. Where this happens the surface no longer follows the
    /// map: two sheets that a compressing step brings closer than the
    /// refinement's floor (L_min/20) can resolve stop short of each other.
    /// The soak test's coarse session with seed 3 came to this at gesture 86
    /// (two sheets 1.2·10⁻³ apart under a translating ball). Returns the
    /// number of vertices held.
    fn hold_back(&mut self, crossing: &[u32]) -> usize {
        // Each held vertex's full move: from, to, and the normals there.
        let mut full: FxHashMap<u32, (DVec3, DVec3, DVec3, DVec3)> = FxHashMap::default();
        let hold = |am: &Self, faces: &[u32], full: &mut FxHashMap<u32, (DVec3, DVec3, DVec3, DVec3)>| {
            let mut grew = false;
            for &face in faces {
                for v in am.faces[face as usize] {
                    for w in std::iter::once(v).chain(am.ring(v)) {
                        let i = w as usize;
                        if am.pos[i] != am.prev_pos[i] && !full.contains_key(&w) {
                            full.insert(w, (am.prev_pos[i], am.pos[i], am.prev_nrm[i], am.nrm[i]));
                            grew = true;
                        }
                    }
                }
            }
            grew
        };
        hold(self, crossing, &mut full);
        for t in [0.5, 0.25, 0.125, 0.0625, 0.0] {
            loop {
                for (&v, &(from, to, from_n, to_n)) in &full {
                    let i = v as usize;
                    let at = from.lerp(to, t);
                    self.grid.moved(v, self.pos[i], at);
                    self.pos[i] = at;
                    self.nrm[i] = from_n.lerp(to_n, t).normalize_or(from_n);
                    self.journal.vertex(v);
                }
                let held: Vec<u32> = full.keys().copied().collect();
                for &v in &held {
                    self.reindex_around(v);
                }
                // Only the faces at held vertices changed since the full
                // test: a pair of the others met before the hold, and then
                // its corners would be held.
                let mut changed = Vec::new();
                for &v in full.keys() {
                    self.for_each_outgoing(v, |e| changed.push(e / 3));
                }
                let crossing = faces_of(self.crossings_of(changed));
                if crossing.is_empty() {
                    self.held.extend(held);
                    return full.len();
                }
                // Each pair that meets with every held vertex back where it
                // was has a moved corner not yet held, so the hold grows
                // until it ends.
                if !hold(self, &crossing, &mut full) || t > 0.0 {
                    break;
                }
            }
        }
        full.len()
    }

    /// Puts the `touched` vertices back where [`Self::move_vertices`] found them.
    fn undo_move(&mut self, touched: &[u32]) {
        for &v in touched {
            let i = v as usize;
            self.grid.moved(v, self.pos[i], self.prev_pos[i]);
            self.pos[i] = self.prev_pos[i];
            self.nrm[i] = self.prev_nrm[i];
            self.journal.vertex(v);
        }
        for &v in touched {
            self.reindex_around(v);
        }
    }

    /// The pairs of faces that meet where they should not (as
    /// [`Self::faces_intersect`] tests: exact predicates) after the move of
    /// the `touched` vertices, one of each pair moved. Candidates are the
    /// faces near the moved ones (through the grid, and the long faces),
    /// paired by sweeping their boxes along the region's longest side, in
    /// columns across it.
    fn move_crossings(&self, touched: &[u32]) -> Vec<[u32; 2]> {
        let shift = |v: u32| self.pos[v as usize] - self.prev_pos[v as usize];
        // The faces that the move changed: two faces that it left where they
        // were cannot have come to meet.
        let mut moved = Vec::new();
        for &v in touched {
            if self.vertex_alive[v as usize] && shift(v) != DVec3::ZERO {
                self.for_each_outgoing(v, |e| moved.push(e / 3));
            }
        }
        self.crossings_of(moved)
    }

    /// The pairs of faces that meet where they should not, one of each pair
    /// among the `moved` faces, each judged by its corners' shifts since the
    /// state before the step (as [`Self::move_crossings`] does).
    fn crossings_of(&self, mut moved: Vec<u32>) -> Vec<[u32; 2]> {
        let shift = |v: u32| self.pos[v as usize] - self.prev_pos[v as usize];
        let corners = |face: u32| self.faces[face as usize].map(|x| self.pos[x as usize]);
        let bounds = |t: [DVec3; 3]| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
        let Some(region) = Aabb::from_points(moved.iter().flat_map(|&f| corners(f))) else { return Vec::new() };
        // The faces whose boxes meet the region with a margin of L_max (the
        // margin only sets the sweep's axis and columns below).
        let reach = region.expanded(self.params.edge_max);
        let mut faces: Vec<u32> = Vec::new();
        self.boxes.query(&reach, |f| faces.push(f));
        moved.sort_unstable();
        moved.dedup();
        struct Item {
            face: u32,
            moved: bool,
            ids: [u32; 3],
            at: [DVec3; 3],
            shifts: [DVec3; 3],
            /// The box after the move, its axes ordered for the sweep.
            lo: DVec3,
            hi: DVec3,
            /// The box before the move.
            was: (DVec3, DVec3),
        }
        // The sweep runs along the region's longest side, x after the swap
        // (a cap facing x would put every face in one slab of x).
        let size = reach.max() - reach.min();
        let order = |p: DVec3| {
            if size.x >= size.y && size.x >= size.z {
                p
            } else if size.y >= size.z {
                DVec3::new(p.y, p.x, p.z)
            } else {
                DVec3::new(p.z, p.y, p.x)
            }
        };
        let mut items: Vec<Item> = faces
            .into_iter()
            .filter_map(|face| {
                let (ids, at) = (self.faces[face as usize], corners(face));
                let (lo, hi) = bounds(at);
                (lo.cmple(reach.max()).all() && reach.min().cmple(hi).all()).then(|| Item {
                    face,
                    moved: moved.binary_search(&face).is_ok(),
                    ids,
                    at,
                    shifts: ids.map(shift),
                    lo: order(lo),
                    hi: order(hi),
                    was: bounds(ids.map(|x| self.prev_pos[x as usize])),
                })
            })
            .collect();
        items.sort_unstable_by(|a, b| a.lo.x.total_cmp(&b.lo.x));
        // Shifts that differ by less than this are one translation, up to
        // round-off.
        let same = 1e-9 * self.params.edge_max;
        let meet = |a: &Item, b: &Item| {
            let relative =
                b.shifts.iter().flat_map(|&w| a.shifts.map(|u| (u - w).length_squared())).fold(0.0, f64::max).sqrt();
            if relative <= same {
                return false;
            }
            if !a.ids.iter().any(|v| b.ids.contains(v)) {
                // Apart before the move, two faces moved along straight lines
                // first touch where a point of one has caught up with a point
                // of the other: the shifts of their corners differ by at
                // least the faces' distance.
                let ((alo, ahi), (blo, bhi)) = (a.was, b.was);
                if relative < (blo - ahi).max(alo - bhi).max(DVec3::ZERO).length() {
                    return false;
                }
            }
            crate::measure::faces_meet(a.ids, a.at, b.ids, b.at)
        };
        // Columns across the sweep, of a side that most boxes span at most
        // two of; each box is listed in every column it reaches, in the
        // sweep's order, and a pair is tested in the column that holds the
        // larger of their lower corners (once).
        let side = 2.0 * self.params.edge_max;
        let column = |y: f64, z: f64| ((y / side).floor() as i64, (z / side).floor() as i64);
        let mut columns: FxHashMap<(i64, i64), Vec<usize>> = FxHashMap::default();
        for (n, i) in items.iter().enumerate() {
            let (lo, hi) = (column(i.lo.y, i.lo.z), column(i.hi.y, i.hi.z));
            for y in lo.0..=hi.0 {
                for z in lo.1..=hi.1 {
                    columns.entry((y, z)).or_default().push(n);
                }
            }
        }
        let columns: Vec<((i64, i64), Vec<usize>)> = columns.into_iter().collect();
        let items = &items;
        columns
            .par_iter()
            .flat_map_iter(|(at, list)| {
                list.iter().enumerate().flat_map(move |(k, &i)| {
                    let a = &items[i];
                    list[k + 1..]
                        .iter()
                        .map(move |&j| &items[j])
                        .take_while(move |b| b.lo.x <= a.hi.x)
                        .filter(move |b| {
                            b.lo.y <= a.hi.y
                                && a.lo.y <= b.hi.y
                                && b.lo.z <= a.hi.z
                                && a.lo.z <= b.hi.z
                                && (a.moved || b.moved)
                                && column(a.lo.y.max(b.lo.y), a.lo.z.max(b.lo.z)) == *at
                                && meet(a, b)
                        })
                        .map(move |b| [a.face, b.face])
                })
            })
            .collect()
    }

    /// Splits the longest edge of each of the `faces` (along Rivara's
    /// longest-edge path) before the move of `f`, where it is in the support,
    /// at [`Self::split_point_before_move`]; the number split.
    fn split_faces(&mut self, f: &dyn Deformation, faces: &[u32]) -> usize {
        let support = f.support();
        let mut splits = 0;
        for &face in faces {
            if !self.face_alive[face as usize] {
                continue;
            }
            let length = |c: u32| {
                let (a, b) = self.edge(c);
                (self.pos[a as usize] - self.pos[b as usize]).length_squared()
            };
            let c = (3 * face..3 * face + 3).fold(3 * face, |best, c| if length(c) > length(best) { c } else { best });
            let e = self.longest_edge_path(c);
            let (a, b) = self.edge(e);
            if self.twin[e as usize] == NONE || !self.in_support(support.as_ref(), a, b) {
                continue;
            }
            let Some((pre, pre_n)) = self.split_point_before_move(e) else { continue };
            if self.over_budget() {
                break;
            }
            let m = self.push_vertex(pre, pre_n, pre, pre_n);
            self.split(e, m);
            splits += 1;
        }
        splits
    }

    /// Where to split the edge of corner `c` before a move (the two states
    /// agree): its fictitious curve's point, or its middle where the four new
    /// faces would cross a face nearby from there (as [`Self::refine`] does
    /// after the move); none where even that would cross or make an edge
    /// below L_min/20.
    fn split_point_before_move(&self, c: u32) -> Option<(DVec3, DVec3)> {
        let (a, b) = self.edge(c);
        let (i, j) = (a as usize, b as usize);
        let (pre, pre_n) = self.curve_point(i, j);
        if self.would_be_tiny(c, pre) {
            return None;
        }
        if !self.split_intersects(c, pre) {
            return Some((pre, pre_n));
        }
        let (mid, mid_n) = middle(&self.pos, &self.nrm, i, j);
        (!self.would_be_tiny(c, mid) && !self.split_intersects(c, mid)).then_some((mid, mid_n))
    }

    /// The live vertices in the support of the step `f`, each once.
    fn in_step_support(&self, f: &dyn Deformation) -> Vec<u32> {
        let mut touched = Vec::new();
        match f.support() {
            Some(b) => {
                self.grid.query(&b, &mut touched);
                touched.retain(|&v| b.contains(self.pos[v as usize]));
                touched.sort_unstable();
                touched.dedup();
            }
            None => touched.extend((0..self.pos.len() as u32).filter(|&v| self.vertex_alive[v as usize])),
        }
        touched
    }

    /// The corners of the edges around the live vertices `vs`, each edge once.
    fn edges_around(&self, vs: &[u32]) -> Vec<u32> {
        // An edge between two of `vs` is listed from the one that comes first.
        let mut first: FxHashMap<u32, usize> = FxHashMap::default();
        first.reserve(vs.len());
        for (i, &v) in vs.iter().enumerate() {
            if self.vertex_alive[v as usize] {
                first.entry(v).or_insert(i);
            }
        }
        let mut out = Vec::new();
        for (i, &v) in vs.iter().enumerate() {
            if first.get(&v) != Some(&i) {
                continue;
            }
            self.for_each_outgoing(v, |c| {
                let b = self.edge(c).1;
                if first.get(&b).is_none_or(|&j| j >= i) {
                    out.push(c);
                }
            });
        }
        out
    }

    #[inline]
    fn edge(&self, c: u32) -> (u32, u32) {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        (self.faces[f][k], self.faces[f][(k + 1) % 3])
    }

    /// Calls `visit` with every corner whose edge leaves `v` (one per neighbour).
    fn for_each_outgoing(&self, v: u32, mut visit: impl FnMut(u32)) {
        let f0 = self.vertex_face[v as usize];
        if f0 == NONE {
            return;
        }
        let Some(k0) = self.faces[f0 as usize].iter().position(|&x| x == v) else {
            return;
        };
        let start = 3 * f0 + k0 as u32;
        let mut c = start;
        for _ in 0..10_000 {
            visit(c);
            // The previous corner of the face ends at v; its twin leaves v.
            let prev = 3 * (c / 3) + (c % 3 + 2) % 3;
            c = self.twin[prev as usize];
            if c == start || c == NONE {
                return;
            }
        }
    }

    /// The neighbours of `v`.
    fn ring(&self, v: u32) -> Vec<u32> {
        let mut r = Vec::with_capacity(8);
        self.for_each_outgoing(v, |c| r.push(self.edge(c).1));
        r
    }

    fn should_split(&self, a: usize, b: usize) -> bool {
        let p = &self.params;
        let len = (self.pos[a] - self.pos[b]).length();
        if len > p.edge_max {
            return true;
        }
        if len < p.edge_min / 5.0 {
            return false;
        }
        if angle_beyond(self.nrm[a], self.nrm[b], p.angle_max, self.cos_angle[0], false) {
            return true;
        }
        let c = fictitious_vertex(self.pos[a], self.nrm[a], self.pos[b], self.nrm[b]);
        (c - 0.5 * (self.pos[a] + self.pos[b])).length() > p.edge_max / 20.0
    }

    fn should_collapse(&self, a: usize, b: usize) -> bool {
        let p = &self.params;
        let len = (self.pos[a] - self.pos[b]).length();
        if len < p.edge_min / 20.0 {
            return true;
        }
        if len >= p.edge_min || angle_beyond(self.nrm[a], self.nrm[b], p.angle_min, self.cos_angle[1], true) {
            return false;
        }
        let c = fictitious_vertex(self.pos[a], self.nrm[a], self.pos[b], self.nrm[b]);
        (c - 0.5 * (self.pos[a] + self.pos[b])).length() < p.edge_min / 20.0
    }

    /// The new vertex of edge (a, b): on the pre-step fictitious curve, deformed by f.
    /// At an end held back by the step, the middle in both states.
    fn new_vertex(&self, f: &dyn Deformation, a: usize, b: usize) -> (DVec3, DVec3, DVec3, DVec3) {
        if self.is_held(a) || self.is_held(b) {
            let (pre, pre_n) = middle(&self.prev_pos, &self.prev_nrm, a, b);
            let (post, post_n) = middle(&self.pos, &self.nrm, a, b);
            return (pre, pre_n, post, post_n);
        }
        let (pre, pre_n) = self.curve_point(a, b);
        let (post, post_n) = f.apply_with_normal(pre, pre_n);
        (pre, pre_n, post, post_n)
    }

    fn is_held(&self, v: usize) -> bool {
        !self.held.is_empty() && self.held.contains(&(v as u32))
    }

    /// The point of edge (a, b)'s pre-step fictitious curve where it is split, and its normal.
    fn curve_point(&self, a: usize, b: usize) -> (DVec3, DVec3) {
        let (p0, n0, p1, n1) = (self.prev_pos[a], self.prev_nrm[a], self.prev_pos[b], self.prev_nrm[b]);
        let mid = 0.5 * (p0 + p1);
        let curve = fictitious_vertex(p0, n0, p1, n1);
        // Where the normals disagree strongly (a crease) the curve can bulge towards
        // an end: keep the new vertex within a quarter of the edge from its middle.
        let pre = if (curve - mid).length() <= 0.25 * (p1 - p0).length() { curve } else { mid };
        let pre_n = (n0 + n1).try_normalize().unwrap_or(n0);
        (pre, pre_n)
    }

    fn push_vertex(&mut self, pre: DVec3, pre_n: DVec3, post: DVec3, post_n: DVec3) -> u32 {
        let v = self.pos.len() as u32;
        self.pos.push(post);
        self.nrm.push(post_n);
        self.prev_pos.push(pre);
        self.prev_nrm.push(pre_n);
        self.vertex_alive.push(true);
        self.vertex_face.push(NONE);
        self.grid.insert(v, post);
        self.journal.vertex(v);
        self.live_vertices += 1;
        // The map is undefined there: the surface is only moved from now on.
        self.undefined |= !post.is_finite();
        v
    }

    /// Whether one more split would pass a budget ([`AdaptiveParams::step_faces`],
    /// [`AdaptiveParams::max_faces`]); if so the surface stops
    /// ([`Stopped::Budget`]) and the step is refused.
    fn over_budget(&mut self) -> bool {
        let over = if self.made + 2 > self.params.step_faces {
            Some(("step_faces", self.params.step_faces))
        } else if self.live_faces + 2 > self.params.max_faces {
            Some(("max_faces", self.params.max_faces))
        } else {
            None
        };
        if let Some((field, limit)) = over {
            self.undefined = true;
            self.beyond = Some(Stopped::Budget { field, limit });
        }
        over.is_some() || self.undefined
    }

    /// Whether the image `at` of the middle of the edge (a, b) lies more
    /// than twice the edge's image from one of its ends: a motion the surface
    /// cannot follow ([`Stopped::Unresolved`]). Edges shorter than L_max/20
    /// after the step are not judged (their middles' offsets are within the
    /// surface's tolerance).
    fn unresolved(&self, a: u32, b: u32, at: DVec3) -> Option<Stopped> {
        let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
        let length = (pa - pb).length();
        let reach = (at - pa).length().max((at - pb).length());
        (length > self.params.edge_max / 20.0 && reach > 2.0 * length).then_some(Stopped::Unresolved {
            vertex: a.min(b) as usize,
            length,
            reach,
        })
    }

    /// The first edge around the moved vertices that the step stretched (its
    /// image over L_max, or twice as long as before) and that the surface
    /// cannot follow ([`Self::unresolved`], with the image of the edge's
    /// middle before the step), if any: checked after the move, before the
    /// tests of crossing faces, which cost the square of the faces on a
    /// surface so scrambled.
    fn first_unresolved(&self, f: &dyn Deformation, touched: &[u32]) -> Option<Stopped> {
        let edges = self.edges_around(touched);
        edges.par_iter().find_map_first(|&c| {
            let (a, b) = self.edge(c);
            let (i, j) = (a as usize, b as usize);
            let after = (self.pos[i] - self.pos[j]).length();
            let before = (self.prev_pos[i] - self.prev_pos[j]).length();
            if !(after > self.params.edge_max || after > 2.0 * before) {
                return None;
            }
            self.unresolved(a, b, f.apply(0.5 * (self.prev_pos[i] + self.prev_pos[j])))
        })
    }

    /// Whether the edge (a, b) is in the step's support: an end lies inside it,
    /// before or after the step. Only those are split or collapsed (§3.2), so
    /// that a step's cost follows its support even on a mesh whose edges are all
    /// longer than L_max.
    fn in_support(&self, support: Option<&Aabb>, a: u32, b: u32) -> bool {
        support.is_none_or(|s| {
            [a, b].iter().any(|&v| s.contains(self.pos[v as usize]) || s.contains(self.prev_pos[v as usize]))
        })
    }

    /// Whether splitting the edge of corner `c` at `at` for its curvature would
    /// make an edge to an opposite vertex below L_min/20 (a needle split across
    /// its long side): such a split is left out. Edges longer than L_max are
    /// always split.
    fn would_be_tiny(&self, c: u32, at: DVec3) -> bool {
        let (a, b) = self.edge(c);
        if (self.pos[a as usize] - self.pos[b as usize]).length() > self.params.edge_max {
            return false;
        }
        let opposite = |c: u32| self.faces[(c / 3) as usize][((c % 3 + 2) % 3) as usize];
        let t = self.twin[c as usize];
        let near = |v: u32| (self.pos[v as usize] - at).length() < self.params.edge_min / 20.0;
        near(opposite(c)) || (t != NONE && near(opposite(t)))
    }

    /// Whether the edge (a, b), split at the image `at` of its middle, lies
    /// across a discontinuity of the map (an FFD lattice that cuts the
    /// shape): its middle lands next to one of its ends. For a continuous map each half of an edge has about half its
    /// image's length; across a jump one half keeps all of it, and splitting
    /// again would never end (the image stays long, however short the edge
    /// before the step; this step or the next ones would split it without end).
    fn straddles_a_jump(&self, a: usize, b: usize, at: DVec3) -> bool {
        let after = (self.pos[a] - self.pos[b]).length();
        let longer_half = (self.pos[a] - at).length().max((self.pos[b] - at).length());
        longer_half > 0.9 * after
    }

    /// Whether the edge of corner `c` lies on a face with a vertex in the
    /// step's support: refinement may split it. (An edge with an end in the
    /// support is not enough: a face with one vertex inside could then never
    /// have its far, longest edge split, and its other edges would be split
    /// over and over into a fan of slivers around the far vertices.)
    fn touches_support(&self, support: Option<&Aabb>, c: u32) -> bool {
        let (a, b) = self.edge(c);
        if self.in_support(support, a, b) {
            return true;
        }
        let opposite = |c: u32| self.faces[(c / 3) as usize][((c % 3 + 2) % 3) as usize];
        let x = opposite(c);
        let t = self.twin[c as usize];
        let y = if t == NONE { x } else { opposite(t) };
        self.in_support(support, x, y)
    }

    /// Splits the too-long edges around `touched`, and the edges the splits make.
    fn refine(&mut self, f: &dyn Deformation, touched: &[u32]) -> usize {
        let support = f.support();
        // Longest edge first (Rivara's longest-edge bisection: splitting a
        // triangle across its longest side keeps its angles bounded). In any
        // other order a coarse mesh grows fans of slivers around the far ends of
        // its long edges, whose valence, and the cost, explode.
        let key = |m: &Self, c: u32| {
            let (a, b) = m.edge(c);
            ((m.pos[a as usize] - m.pos[b as usize]).length().to_bits(), c)
        };
        let mut queue: std::collections::BinaryHeap<(u64, u32)> =
            self.edges_around(touched).into_iter().map(|c| key(self, c)).collect();
        let mut splits = 0;
        let limit = 64 * (queue.len() + 16);
        while let Some((_, c)) = queue.pop() {
            if !self.face_alive[(c / 3) as usize] {
                continue;
            }
            let (a, b) = self.edge(c);
            if !self.touches_support(support.as_ref(), c) || !self.should_split(a as usize, b as usize) {
                continue;
            }
            let (mut pre, mut pre_n, mut post, mut post_n) = self.new_vertex(f, a as usize, b as usize);
            if let Some(why) = self.unresolved(a, b, post) {
                self.undefined = true;
                self.beyond = Some(why);
                break;
            }
            if self.would_be_tiny(c, post) || self.straddles_a_jump(a as usize, b as usize, post) {
                continue;
            }
            if self.over_budget() {
                break;
            }
            if self.split_intersects(c, post) {
                // The image of the curve's point would cross a nearby sheet
                // (a fold narrower than the faces' sag): split at the edge's
                // middle, which leaves the surface where it is.
                let (i, j) = (a as usize, b as usize);
                (pre, pre_n) = middle(&self.prev_pos, &self.prev_nrm, i, j);
                (post, post_n) = middle(&self.pos, &self.nrm, i, j);
                if self.split_intersects(c, post) {
                    // Two faces around one vertex already overlap there (a
                    // crossing the vertex hides): halving them would show it.
                    continue;
                }
            }
            let m = self.push_vertex(pre, pre_n, post, post_n);
            if self.is_held(a as usize) || self.is_held(b as usize) {
                self.held.insert(m);
            }
            self.split(c, m);
            splits += 1;
            if splits > limit {
                break;
            }
            let mut around = Vec::new();
            self.for_each_outgoing(m, |e| around.push(e));
            for v in self.ring(m) {
                self.for_each_outgoing(v, |e| around.push(e));
            }
            queue.extend(around.into_iter().map(|c| key(self, c)));
        }
        splits
    }

    /// Before the move: splits the long edges of the support over which f is
    /// far from affine, so that the moved faces follow the image of the
    /// surface.
    ///
    /// A step moves only the vertices, and a face keeps its plane between
    /// them: where f bends the space across a large face (a coarse region
    /// under a tool that turns or swirls), the moved faces can cross one
    /// another though the smooth map folds nothing, and no split after the
    /// move can undo it. So an edge (a, b) of the support longer than L_max,
    /// which refinement would split after the move anyway, is split first,
    /// on its fictitious curve (Rivara's longest-edge path from it), when f
    /// at its middle m is farther than L_max/20 (the faces' tolerance to the
    /// surface) from the middle of the images of its ends:
    /// |f(m) − (f(a) + f(b))/2| ≈ |D²f(b − a, b − a)|/8. Its new vertex is
    /// then where the split after the move would have put it, f of the same
    /// point of the curve. Shorter edges are left to the move: splitting them
    /// would make edges below L_min that the collapses after the move undo,
    /// at every step. An affine step (a rigid tool's inside) splits nothing
    /// here. Beyond the survey, which moves the vertices first.
    fn refine_before_move(&mut self, f: &dyn Deformation, touched: &[u32]) -> usize {
        let support = f.support();
        let tolerance = self.params.edge_max / 20.0;
        let mut image: FxHashMap<u32, DVec3> = FxHashMap::default();
        let key = |m: &Self, c: u32| {
            let (a, b) = m.edge(c);
            ((m.pos[a as usize] - m.pos[b as usize]).length().to_bits(), c)
        };
        let mut queue: std::collections::BinaryHeap<(u64, u32)> =
            self.edges_around(touched).into_iter().map(|c| key(self, c)).collect();
        let limit = 16 * (queue.len() + 16);
        let mut splits = 0;
        while let Some((_, c)) = queue.pop() {
            if !self.face_alive[(c / 3) as usize] || self.twin[c as usize] == NONE {
                continue;
            }
            let (a, b) = self.edge(c);
            let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
            if (pa - pb).length() <= self.params.edge_max || !self.in_support(support.as_ref(), a, b) {
                continue;
            }
            let mut at = |v: u32, p: DVec3| *image.entry(v).or_insert_with(|| f.apply(p));
            let (fa, fb) = (at(a, pa), at(b, pb));
            let mid = 0.5 * (pa + pb);
            if (f.apply(mid) - 0.5 * (fa + fb)).length() <= tolerance {
                continue;
            }
            // Rivara's longest-edge propagation: the edge split is the longest
            // of its two faces (the first along the path of longest edges from
            // c that is), so that no face is cut across a short side into a
            // sliver, which the move could turn over.
            let e = self.longest_edge_path(c);
            // Before the move the two states agree: the curve is the current one.
            let Some((pre, pre_n)) = self.split_point_before_move(e) else { continue };
            if self.over_budget() {
                break;
            }
            let m = self.push_vertex(pre, pre_n, pre, pre_n);
            self.split(e, m);
            splits += 1;
            if splits > limit {
                break;
            }
            // The faces around m: their edges at m, and opposite it the
            // edges of the split faces (c among them if it was one).
            let mut around = Vec::new();
            self.for_each_outgoing(m, |e| around.extend([0, 1, 2].map(|k| 3 * (e / 3) + k)));
            // c itself where the path led away from its faces.
            around.push(c);
            queue.extend(around.into_iter().map(|c| key(self, c)));
        }
        splits
    }

    /// The end of the longest-edge path from the edge of corner `c`: the first
    /// edge along it that is the longest of both its faces.
    fn longest_edge_path(&self, mut c: u32) -> u32 {
        let length = |c: u32| {
            let (a, b) = self.edge(c);
            (self.pos[a as usize] - self.pos[b as usize]).length_squared()
        };
        for _ in 0..64 {
            let t = self.twin[c as usize];
            let corners = [c, t].into_iter().filter(|&x| x != NONE).flat_map(|x| {
                let face = 3 * (x / 3);
                [face, face + 1, face + 2]
            });
            let longest = corners.fold(c, |best, x| if length(x) > length(best) { x } else { best });
            if longest == c || longest == t {
                return c;
            }
            c = longest;
        }
        c
    }

    /// Whether splitting the edge of corner `c` at `at` would make one of the
    /// four new faces cross a face of the neighbourhood (exact predicates).
    fn split_intersects(&self, c: u32, at: DVec3) -> bool {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        if g == NONE {
            return false;
        }
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        let [v0, v1, v2] = [self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3]];
        let w = self.faces[f2][(k2 + 2) % 3];
        // The new vertex's id-to-be: no face holds it yet.
        let m = self.pos.len() as u32;
        let p = |v: u32| if v == m { at } else { self.pos[v as usize] };
        let new = [(f, [v0, m, v2]), (f, [m, v1, v2]), (f2, [v1, m, w]), (f2, [m, v0, w])]
            .map(|(face, ids)| (face as u32, ids, ids.map(p)));
        self.faces_intersect(&new, &[], (NONE, NONE))
    }

    /// Splits the edge of corner `c` at the new vertex `m`.
    fn split(&mut self, c: u32, m: u32) {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        let [v0, v1, v2] = [self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3]];
        let w = self.faces[f2][(k2 + 2) % 3];
        let out_v1v2 = self.twin[3 * f + (k + 1) % 3];
        let out_v2v0 = self.twin[3 * f + (k + 2) % 3];
        let out_v0w = self.twin[3 * f2 + (k2 + 1) % 3];
        let out_wv1 = self.twin[3 * f2 + (k2 + 2) % 3];
        let n1 = self.faces.len();
        let n2 = n1 + 1;
        // f = (v0, m, v2), n1 = (m, v1, v2), f2 = (v1, m, w), n2 = (m, v0, w).
        self.faces[f] = [v0, m, v2];
        self.faces[f2] = [v1, m, w];
        self.faces.push([m, v1, v2]);
        self.faces.push([m, v0, w]);
        self.live_faces += 2;
        self.made += 2;
        self.face_alive.extend([true, true]);
        self.twin.extend([NONE; 6]);
        let c3 = |face: usize, slot: usize| (3 * face + slot) as u32;
        let mut link = |a: u32, b: u32| {
            self.twin[a as usize] = b;
            self.twin[b as usize] = a;
        };
        link(c3(f, 0), c3(n2, 0));
        link(c3(f, 1), c3(n1, 2));
        link(c3(f, 2), out_v2v0);
        link(c3(n1, 0), c3(f2, 0));
        link(c3(n1, 1), out_v1v2);
        link(c3(f2, 1), c3(n2, 2));
        link(c3(f2, 2), out_wv1);
        link(c3(n2, 1), out_v0w);
        for (v, face) in [(v0, f), (v1, n1), (v2, f), (w, f2), (m, f)] {
            self.vertex_face[v as usize] = face as u32;
        }
        for face in [f, f2, n1, n2] {
            self.reindex(face as u32);
        }
    }

    /// Collapses the too-short edges around `vs`; the ends of the edges below
    /// L_min/20 whose collapse every check refused go to `refused`, for
    /// another try once flips have reshaped their neighbourhood. Adds the
    /// edges it flipped to let a tiny edge go ([`Self::unlink`]) to `flips`;
    /// the number of collapses, the vertices removed ([`Self::remove_end`])
    /// among them.
    fn decimate(&mut self, f: &dyn Deformation, vs: &[u32], refused: &mut Vec<u32>, flips: &mut usize) -> usize {
        let support = f.support();
        let mut queue = self.edges_around(vs);
        let (mut collapses, mut unlinks) = (0, 0);
        let limit = 4 * (queue.len() + 16);
        while let Some(c) = queue.pop() {
            if !self.face_alive[(c / 3) as usize] {
                continue;
            }
            let (a, b) = self.edge(c);
            let (a_, b_) = (a as usize, b as usize);
            // An edge below L_min/20, or the shortest edge of a degenerate
            // face, must go regardless, even with both ends outside the
            // step's support: a split or flip around a moved vertex can make
            // one there (found by the soak test).
            let degenerate = self.shortest_of_a_degenerate_face(c);
            let tiny = degenerate || (self.pos[a_] - self.pos[b_]).length() < self.params.edge_min / 20.0;
            let wanted = tiny || (self.in_support(support.as_ref(), a, b) && self.should_collapse(a_, b_));
            if !wanted {
                continue;
            }
            // The survivor goes on the fictitious curve; a tiny edge may
            // instead keep one of its ends (on a sharp crease the curve's
            // middle would tilt the faces around it).
            let on_curve = self.new_vertex(f, a_, b_);
            let ends = [
                (self.prev_pos[a_], self.prev_nrm[a_], self.pos[a_], self.nrm[a_]),
                (self.prev_pos[b_], self.prev_nrm[b_], self.pos[b_], self.nrm[b_]),
            ];
            let candidates = std::iter::once(on_curve).chain(ends.into_iter().filter(|_| tiny));
            let Some((pre, pre_n, post, post_n)) =
                candidates.into_iter().find(|s| self.can_collapse(c, s.2, COLLAPSE_TILT))
            else {
                // A vertex of valence 3 beside a tiny edge breaks the link
                // condition; once it is gone the edge can go.
                if tiny && self.clear_valence3(c) {
                    collapses += 1;
                    self.for_each_outgoing(a, |e| queue.push(e));
                    self.for_each_outgoing(b, |e| queue.push(e));
                } else if tiny && unlinks < limit && self.unlink(c) {
                    // A third neighbour of both ends broke the link
                    // condition; the flip took it out of one end's ring
                    // (and left the faces of c alone): the edge again.
                    unlinks += 1;
                    queue.push(c);
                } else if tiny && self.remove_end(c) {
                    // Like a collapse: one vertex fewer, its faces refilled.
                    collapses += 1;
                    self.for_each_outgoing(a, |e| queue.push(e));
                    self.for_each_outgoing(b, |e| queue.push(e));
                } else if tiny {
                    refused.extend([a, b]);
                }
                continue;
            };
            if self.is_held(a_) || self.is_held(b_) {
                self.held.insert(a);
            }
            self.collapse(c, pre, pre_n, post, post_n);
            collapses += 1;
            if collapses > limit {
                break;
            }
            self.for_each_outgoing(a, |e| queue.push(e));
        }
        *flips += unlinks;
        collapses
    }

    /// Whether the edge of corner `c` is the shortest edge of one of its two
    /// faces, and that face degenerate: its height over its longest edge
    /// below L_min/20 (a needle, or a cap whose apex lies on its longest
    /// edge). The smooth map of a step can turn such a face over; its
    /// shortest edge goes whatever the normals say (found by the soak test).
    fn shortest_of_a_degenerate_face(&self, c: u32) -> bool {
        let t = self.twin[c as usize];
        [c, t].into_iter().filter(|&e| e != NONE).any(|e| {
            let face = self.faces[(e / 3) as usize].map(|v| self.pos[v as usize]);
            let k = (e % 3) as usize;
            let len = |i: usize| (face[(i + 1) % 3] - face[i]).length();
            let l = len(k);
            l <= len((k + 1) % 3) && l <= len((k + 2) % 3) && self.degenerate(face)
        })
    }

    /// Whether a face's height over its longest edge is below L_min/20.
    fn degenerate(&self, t: [DVec3; 3]) -> bool {
        let longest = (t[1] - t[0]).length().max((t[2] - t[1]).length()).max((t[0] - t[2]).length());
        self.tri_normal(t).length() < longest * self.params.edge_min / 20.0
    }

    /// Collapses a vertex of valence 3 opposite the edge of corner `c` into
    /// one of its neighbours (which keeps its place): its three faces become
    /// one. Where the vertex lies within L_max/20 of its neighbours' plane
    /// (the tolerance of the flips and of the splits before a move), the new
    /// face may turn by up to 90°, not 60°: a low tent of three small faces
    /// beside a tiny edge tilts its flattened face steeply while the surface
    /// moves by less than that (found by the soak test). Returns whether one
    /// was removed.
    fn clear_valence3(&mut self, c: u32) -> bool {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let opposite = [self.faces[f][(k + 2) % 3], self.faces[(g / 3) as usize][(g % 3 + 2) as usize % 3]];
        for v in opposite {
            let ring = self.ring(v);
            if ring.len() != 3 {
                continue;
            }
            let [p0, p1, p2] = [ring[0], ring[1], ring[2]].map(|x| self.pos[x as usize]);
            let low = (p1 - p0)
                .cross(p2 - p0)
                .try_normalize()
                .is_some_and(|n| (self.pos[v as usize] - p0).dot(n).abs() < self.params.edge_max / 20.0);
            let tilt = if low { 0.0 } else { COLLAPSE_TILT };
            for n in ring {
                let mut corner = None;
                self.for_each_outgoing(n, |e| {
                    if self.edge(e).1 == v {
                        corner = Some(e);
                    }
                });
                let i = n as usize;
                if let Some(e) = corner.filter(|&e| self.can_collapse(e, self.pos[i], tilt)) {
                    self.collapse(e, self.prev_pos[i], self.prev_nrm[i], self.pos[i], self.nrm[i]);
                    return true;
                }
            }
        }
        false
    }

    /// Whether collapsing the edge of corner `c` into one vertex at `at` keeps
    /// the mesh manifold (link condition), turns no face's normal to a cosine
    /// of `tilt` or less and makes no edge longer than L_max.
    fn can_collapse(&self, c: u32, at: DVec3, tilt: f64) -> bool {
        let (a, b) = self.edge(c);
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let opp1 = self.faces[f][(k + 2) % 3];
        let opp2 = self.faces[(g / 3) as usize][(g % 3 + 2) as usize % 3];
        let ra = self.ring(a);
        let rb = self.ring(b);
        // Link condition: the rings share exactly the two opposite vertices.
        let shared = ra.iter().filter(|v| rb.contains(v)).count();
        if shared != 2 || !ra.contains(&opp1) || !ra.contains(&opp2) || ra.len() + rb.len() <= 6 {
            return false;
        }
        // No vertex of valence 3 next to the edge (it would become valence 2).
        if self.ring(opp1).len() <= 3 || self.ring(opp2).len() <= 3 {
            return false;
        }
        let removed = [f as u32, g / 3];
        for v in [a, b] {
            let mut ok = true;
            self.for_each_outgoing(v, |e| {
                let face = e / 3;
                if !ok || removed.contains(&face) {
                    return;
                }
                let t = self.faces[face as usize];
                let moved = t.map(|x| if x == a || x == b { at } else { self.pos[x as usize] });
                if self.turns(t.map(|x| self.pos[x as usize]), moved, tilt) {
                    ok = false;
                }
                for &x in &t {
                    if x != a && x != b && (self.pos[x as usize] - at).length() > self.params.edge_max {
                        ok = false;
                    }
                }
            });
            if !ok {
                return false;
            }
        }
        !self.collapse_intersects(a, b, removed, at)
    }

    /// Whether the faces around the collapsed vertex, placed at `at`, would
    /// meet a face of the neighbourhood or each other where they should not
    /// ([`crate::measure::faces_meet`]).
    fn collapse_intersects(&self, a: u32, b: u32, removed: [u32; 2], at: DVec3) -> bool {
        let mut moved_faces: Vec<(u32, [u32; 3], [DVec3; 3])> = Vec::new();
        for v in [a, b] {
            self.for_each_outgoing(v, |e| {
                let face = e / 3;
                if removed.contains(&face) || moved_faces.iter().any(|m| m.0 == face) {
                    return;
                }
                let t = self.faces[face as usize];
                let ids = t.map(|x| if x == b { a } else { x });
                let p = t.map(|x| if x == a || x == b { at } else { self.pos[x as usize] });
                moved_faces.push((face, ids, p));
            });
        }
        self.faces_intersect(&moved_faces, &removed, (b, a))
    }

    /// Whether any of the `new` faces (each the face it replaces, its
    /// vertices and their places) would meet a face of the neighbourhood, or
    /// another new face, where they should not ([`crate::measure::faces_meet`]:
    /// anywhere when they share no vertex, beyond the vertex or edge they
    /// share otherwise), once `rename.0` is called `rename.1` and the
    /// `removed` faces are gone (exact predicates; candidates from the grid).
    fn faces_intersect(&self, new: &[(u32, [u32; 3], [DVec3; 3])], removed: &[u32], rename: (u32, u32)) -> bool {
        let Some(bbox) = Aabb::from_points(new.iter().flat_map(|m| m.2)) else { return false };
        let boxes: Vec<(DVec3, DVec3)> =
            new.iter().map(|m| (m.2[0].min(m.2[1]).min(m.2[2]), m.2[0].max(m.2[1]).max(m.2[2]))).collect();
        for (k, (_, ids, p)) in new.iter().enumerate() {
            for (j, (_, jds, q)) in new.iter().enumerate().skip(k + 1) {
                let (lo, hi) = (boxes[k].0.max(boxes[j].0), boxes[k].1.min(boxes[j].1));
                if lo.cmple(hi).all() && crate::measure::faces_meet(*ids, *p, *jds, *q) {
                    return true;
                }
            }
        }
        // The face's box first (most faces near the box miss it), then the
        // exact tests.
        let crosses = |face: u32| {
            let t = self.faces[face as usize].map(|x| if x == rename.0 { rename.1 } else { x });
            let q = t.map(|x| self.pos[x as usize]);
            let (qlo, qhi) = (q[0].min(q[1]).min(q[2]), q[0].max(q[1]).max(q[2]));
            if !(qlo.cmple(bbox.max()).all() && bbox.min().cmple(qhi).all()) {
                return false;
            }
            new.iter().any(|(_, ids, p)| {
                let (plo, phi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
                qlo.cmple(phi).all() && plo.cmple(qhi).all() && crate::measure::faces_meet(*ids, *p, t, q)
            })
        };
        let candidate =
            |face: u32| self.face_alive[face as usize] && !removed.contains(&face) && !new.iter().any(|m| m.0 == face);
        let mut hit = false;
        self.boxes.query(&bbox, |face| {
            if !hit && candidate(face) && crosses(face) {
                hit = true;
            }
        });
        hit
    }

    /// Flips the edges around `vs` whose two faces have an angle under 10°
    /// and whose flip raises their smallest angle (slivers, which a step that compresses the surface
    /// leaves where the collapse criteria keep their short edges: two
    /// slivers of one sheet overlap under the slightest further move). A flip
    /// is made only where it changes the surface by less than L_max/20 (the
    /// distance between the two diagonals), makes its new edge no longer than
    /// L_max, no shorter than L_min/10 and, unless a face is degenerate, none
    /// that refinement would split,
    /// leaves every vertex a valence of at least 3, turns neither face over
    /// and makes no face cross another. Beyond the survey: Sweepers (2004)
    /// only splits and collapses.
    fn flip_slivers(&mut self, vs: &[u32]) -> usize {
        let mut queue = self.edges_around(vs);
        let limit = 4 * (queue.len() + 16);
        let mut flips = 0;
        while let Some(c) = queue.pop() {
            if flips >= limit {
                break;
            }
            if !self.face_alive[(c / 3) as usize] || !self.should_flip(c) {
                continue;
            }
            let g = self.twin[c as usize];
            self.flip(c);
            flips += 1;
            for face in [c / 3, g / 3] {
                for k in 0..3 {
                    let e = 3 * face + k;
                    let t = self.twin[e as usize];
                    if t != NONE {
                        queue.push(t);
                    }
                }
            }
        }
        flips
    }

    /// The quad around the edge of corner `c`: its ends a, b, the vertex x
    /// opposite in c's face and y opposite in the twin's.
    fn quad(&self, c: u32) -> Option<[u32; 4]> {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        if g == NONE {
            return None;
        }
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        Some([self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3], self.faces[f2][(k2 + 2) % 3]])
    }

    fn should_flip(&self, c: u32) -> bool {
        let Some([a, b, x, y]) = self.quad(c) else { return false };
        let p = |v: u32| self.pos[v as usize];
        let (pa, pb, px, py) = (p(a), p(b), p(x), p(y));
        let before = min_angle([pa, pb, px]).min(min_angle([pb, pa, py]));
        // Only slivers: a well-shaped pair is left as it is.
        if before > 10_f64.to_radians() {
            return false;
        }
        let after = min_angle([pa, py, px]).min(min_angle([py, pb, px]));
        let diagonal = (px - py).length();
        if after <= before * 1.05 || diagonal > self.params.edge_max || diagonal < self.params.edge_min / 10.0 || x == y
        {
            return false;
        }
        if segment_distance(pa, pb, px, py) > self.params.edge_max / 20.0 {
            return false;
        }
        // Nor an edge that refinement would split again (flips and splits
        // would undo each other), unless a face is degenerate: the flip of a
        // cap's longest edge is what removes it.
        let degenerate = self.degenerate([pa, pb, px]) || self.degenerate([pb, pa, py]);
        if !degenerate && self.should_split(x as usize, y as usize) {
            return false;
        }
        self.flip_keeps_the_surface(c, [a, b, x, y])
    }

    /// Whether the flip of the edge of corner `c`, whose quad is
    /// `[a, b, x, y]`, leaves a valid surface: a and b keep three
    /// neighbours or more, x and y are not joined yet, the two new faces
    /// turn the same way as each other and as the old pair, and they meet
    /// no face where they should not.
    fn flip_keeps_the_surface(&self, c: u32, [a, b, x, y]: [u32; 4]) -> bool {
        let p = |v: u32| self.pos[v as usize];
        let (pa, pb, px, py) = (p(a), p(b), p(x), p(y));
        let (n_ayx, n_ybx) = (self.tri_normal([pa, py, px]), self.tri_normal([py, pb, px]));
        let old = self.tri_normal([pa, pb, px]) + self.tri_normal([pb, pa, py]);
        if n_ayx.dot(n_ybx) <= 0.0 || n_ayx.dot(old) <= 0.0 || n_ybx.dot(old) <= 0.0 {
            return false;
        }
        let (ra, rb) = (self.ring(a), self.ring(b));
        if x == y || ra.len() <= 3 || rb.len() <= 3 || self.ring(x).contains(&y) {
            return false;
        }
        let (f, g) = (c / 3, self.twin[c as usize] / 3);
        let new = [(f, [a, y, x], [pa, py, px]), (g, [y, b, x], [py, pb, px])];
        !self.faces_intersect(&new, &[], (NONE, NONE))
    }

    /// For a tiny edge (a, b) whose collapse the link condition refuses
    /// because its ends share a neighbour w besides the two vertices
    /// opposite it (a–b, b–w and w–a then bound no face: the surface folds
    /// around a small cap there), flips the edge from a or b to such a w,
    /// which takes w out of that end's ring, where the flip keeps the
    /// surface valid ([`Self::flip_keeps_the_surface`]) and its new edge
    /// within [L_min/20, L_max]. Whether one was flipped. Beyond the survey
    /// (found by the soak test, fine seed 8, gesture 77: a cluster of
    /// vertices within 0.01 of each other, where no move along the surface
    /// lengthened the edge either). Where every such flip would fold the
    /// surface, an end of the edge is removed instead ([`Self::remove_end`]).
    /// Splitting the edge to w at its middle instead made collapses and
    /// splits undo each other.
    fn unlink(&mut self, c: u32) -> bool {
        let (a, b) = self.edge(c);
        let tiny = self.params.edge_min / 20.0;
        for w in self.third_neighbours(c) {
            for v in [a, b] {
                let mut corner = None;
                self.for_each_outgoing(v, |e| {
                    if self.edge(e).1 == w {
                        corner = Some(e);
                    }
                });
                let Some((e, quad)) = corner.and_then(|e| Some((e, self.quad(e)?))) else { continue };
                let diagonal = (self.pos[quad[2] as usize] - self.pos[quad[3] as usize]).length();
                if (tiny..=self.params.edge_max).contains(&diagonal) && self.flip_keeps_the_surface(e, quad) {
                    self.flip(e);
                    return true;
                }
            }
        }
        false
    }

    /// For an edge (a, b) below L_min/20, or the shortest of a degenerate
    /// face, whose ends share a neighbour besides the two vertices opposite
    /// it (the link condition refuses its collapse), where no flip takes
    /// that neighbour away ([`Self::unlink`]): removes one of its ends and
    /// fills the polygon of its neighbours with a fan of faces from one of
    /// them (a vertex removal, which keeps the link condition where the
    /// collapse cannot: the fan's apex is a vertex whose diagonals do not
    /// exist yet). A fan is made where its diagonals
    /// lie within [L_min/20, L_max], every vertex keeps three neighbours or
    /// more, no new face has no area, the removed vertex lies within
    /// L_max/20 of the new faces (the surface moves by little more) and no
    /// new face meets another where it should not (exact predicates); of
    /// the valid fans, the one whose smallest angle is largest. The faces'
    /// turning is not checked: where this is needed the faces around are
    /// degenerate and their normals mean nothing. Whether one was removed.
    /// Beyond the survey (found by the soak test, fine seed 8, gesture 95: a
    /// swirl had crushed a cluster of vertices nearly onto a line). Where
    /// the link condition holds this is not tried: where an earlier version
    /// made removals there too, vertices of valence 20 and more stood
    /// around the refused edges, and fine seed 6 failed at its gesture 71.
    fn remove_end(&mut self, c: u32) -> bool {
        let (a, b) = self.edge(c);
        !self.third_neighbours(c).is_empty() && [a, b].into_iter().any(|v| self.remove_vertex(v))
    }

    /// The neighbours that the ends of the edge of corner `c` share besides
    /// the two vertices opposite it (none where the link condition holds;
    /// none on a border edge).
    fn third_neighbours(&self, c: u32) -> Vec<u32> {
        let (a, b) = self.edge(c);
        let Some([_, _, x, y]) = self.quad(c) else { return Vec::new() };
        let rb = self.ring(b);
        self.ring(a).into_iter().filter(|w| *w != x && *w != y && rb.contains(w)).collect()
    }

    /// Removes vertex `v` and fills its ring with the best valid fan, as
    /// [`Self::remove_end`] describes; whether it did.
    fn remove_vertex(&mut self, v: u32) -> bool {
        // Around v, face i is (v, ring[i], ring[i + 1]): around[i] holds
        // ring[i], that face, and the twin of its corner from ring[i] to
        // ring[i + 1] (in the face outside the polygon).
        let mut around: Vec<(u32, u32, u32)> = Vec::new();
        self.for_each_outgoing(v, |e| {
            let next = 3 * (e / 3) + (e % 3 + 1) % 3;
            around.push((self.edge(e).1, e / 3, self.twin[next as usize]));
        });
        let n = around.len();
        if n < 4 || around.iter().any(|&(_, _, o)| o == NONE) {
            return false;
        }
        let ring: Vec<u32> = around.iter().map(|r| r.0).collect();
        let valence: Vec<usize> = ring.iter().map(|&r| self.ring(r).len()).collect();
        let (tiny, pv) = (self.params.edge_min / 20.0, self.pos[v as usize]);
        let p = |r: u32| self.pos[r as usize];
        let mut fans: Vec<(f64, Vec<[u32; 3]>)> = Vec::new();
        for j in 0..n {
            let apex = ring[j];
            let apex_ring = self.ring(apex);
            let diagonals_ok = (2..n - 1).map(|k| ring[(j + k) % n]).all(|r| {
                let l = (p(r) - p(apex)).length();
                !apex_ring.contains(&r) && (tiny..=self.params.edge_max).contains(&l)
            });
            // The apex's neighbours in the polygon lose v and gain nothing.
            let ends_ok = valence[(j + 1) % n] > 3 && valence[(j + n - 1) % n] > 3;
            if !diagonals_ok || !ends_ok {
                continue;
            }
            let tris: Vec<[u32; 3]> = (1..n - 1).map(|k| [apex, ring[(j + k) % n], ring[(j + k + 1) % n]]).collect();
            if tris.iter().any(|t| self.tri_normal(t.map(p)).length() == 0.0) {
                continue;
            }
            let near = tris
                .iter()
                .map(|t| (spacewarp::tool::mesh::closest_on_triangle(pv, t.map(p)).0 - pv).length())
                .fold(f64::INFINITY, f64::min);
            // (NaN, from a triangle of almost no area, fails too.)
            if near.is_nan() || near > self.params.edge_max / 20.0 {
                continue;
            }
            let quality = tris.iter().map(|t| min_angle(t.map(p))).fold(f64::INFINITY, f64::min);
            fans.push((quality, tris));
        }
        fans.sort_by(|x, y| y.0.total_cmp(&x.0));
        let ids: Vec<u32> = around.iter().map(|r| r.1).collect();
        let Some((_, tris)) = fans.into_iter().find(|(_, tris)| {
            let new: Vec<(u32, [u32; 3], [DVec3; 3])> =
                tris.iter().zip(&ids).map(|(t, &id)| (id, *t, t.map(|r| self.pos[r as usize]))).collect();
            !self.faces_intersect(&new, &ids[n - 2..], (NONE, NONE))
        }) else {
            return false;
        };
        for &id in &ids[n - 2..] {
            self.face_alive[id as usize] = false;
        }
        self.live_faces -= 2;
        let mut half: FxHashMap<(u32, u32), u32> = FxHashMap::default();
        for (t, &id) in tris.iter().zip(&ids) {
            self.faces[id as usize] = *t;
            for k in 0..3 {
                half.insert((t[k], t[(k + 1) % 3]), 3 * id + k as u32);
                self.vertex_face[t[k] as usize] = id;
            }
        }
        // Each new edge's twin: the other new face's corner, or, on the
        // polygon, the face outside it.
        for (&(from, to), &e) in &half {
            let t = match half.get(&(to, from)) {
                Some(&t) => t,
                None => ring.iter().position(|&r| r == from).map_or(NONE, |i| around[i].2),
            };
            self.twin[e as usize] = t;
            if t != NONE {
                self.twin[t as usize] = e;
            }
        }
        self.vertex_alive[v as usize] = false;
        self.live_vertices -= 1;
        self.vertex_face[v as usize] = NONE;
        self.grid.remove(v, pv);
        for &id in &ids {
            self.reindex(id);
        }
        true
    }

    /// Flips the edge of corner `c`: faces (a, b, x) and (b, a, y) become
    /// (a, y, x) and (y, b, x).
    fn flip(&mut self, c: u32) {
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        let (a, b, x) = (self.faces[f][k], self.faces[f][(k + 1) % 3], self.faces[f][(k + 2) % 3]);
        let y = self.faces[f2][(k2 + 2) % 3];
        let out_bx = self.twin[3 * f + (k + 1) % 3];
        let out_xa = self.twin[3 * f + (k + 2) % 3];
        let out_ay = self.twin[3 * f2 + (k2 + 1) % 3];
        let out_yb = self.twin[3 * f2 + (k2 + 2) % 3];
        self.faces[f] = [a, y, x];
        self.faces[f2] = [y, b, x];
        let c3 = |face: usize, slot: usize| (3 * face + slot) as u32;
        let mut link = |p: u32, q: u32| {
            self.twin[p as usize] = q;
            self.twin[q as usize] = p;
        };
        link(c3(f, 0), out_ay);
        link(c3(f, 1), c3(f2, 2));
        link(c3(f, 2), out_xa);
        link(c3(f2, 0), out_yb);
        link(c3(f2, 1), out_bx);
        for (v, face) in [(a, f), (b, f2), (x, f), (y, f)] {
            self.vertex_face[v as usize] = face as u32;
        }
        self.reindex(f as u32);
        self.reindex(f2 as u32);
    }

    fn tri_normal(&self, p: [DVec3; 3]) -> DVec3 {
        (p[1] - p[0]).cross(p[2] - p[0])
    }

    /// Whether a face with corners `before` turns, with corners `after`, to a
    /// normal whose cosine with its old one is `tilt` or less (or degenerates).
    fn turns(&self, before: [DVec3; 3], after: [DVec3; 3], tilt: f64) -> bool {
        let (old, new) = (self.tri_normal(before), self.tri_normal(after));
        old.dot(new) <= tilt * old.length() * new.length() || new.length() == 0.0
    }

    /// Collapses the edge of corner `c`: its first vertex survives at the new state.
    fn collapse(&mut self, c: u32, pre: DVec3, pre_n: DVec3, post: DVec3, post_n: DVec3) {
        let (a, b) = self.edge(c);
        let (f, k) = ((c / 3) as usize, (c % 3) as usize);
        let g = self.twin[c as usize];
        let (f2, k2) = ((g / 3) as usize, (g % 3) as usize);
        // Around b, every face will refer to a instead.
        let mut b_faces = Vec::new();
        self.for_each_outgoing(b, |e| b_faces.push(e / 3));
        // Stitch the outer edges of the two removed faces.
        let o1 = self.twin[3 * f + (k + 1) % 3];
        let o2 = self.twin[3 * f + (k + 2) % 3];
        let o3 = self.twin[3 * f2 + (k2 + 1) % 3];
        let o4 = self.twin[3 * f2 + (k2 + 2) % 3];
        self.twin[o1 as usize] = o2;
        self.twin[o2 as usize] = o1;
        self.twin[o3 as usize] = o4;
        self.twin[o4 as usize] = o3;
        let opp1 = self.faces[f][(k + 2) % 3];
        let opp2 = self.faces[f2][(k2 + 2) % 3];
        self.face_alive[f] = false;
        self.face_alive[f2] = false;
        self.live_faces -= 2;
        for face in b_faces {
            if self.face_alive[face as usize] {
                for x in &mut self.faces[face as usize] {
                    if *x == b {
                        *x = a;
                    }
                }
            }
        }
        self.vertex_face[a as usize] = o1 / 3;
        self.vertex_face[opp1 as usize] = o1 / 3;
        self.vertex_face[opp2 as usize] = o3 / 3;
        self.vertex_alive[b as usize] = false;
        self.vertex_face[b as usize] = NONE;
        self.grid.remove(b, self.pos[b as usize]);
        self.grid.moved(a, self.pos[a as usize], post);
        let ai = a as usize;
        self.pos[ai] = post;
        self.nrm[ai] = post_n;
        self.journal.vertex(a);
        self.live_vertices -= 1;
        self.prev_pos[ai] = pre;
        self.prev_nrm[ai] = pre_n;
        self.undefined |= !post.is_finite();
        self.dirty.push(a);
        self.reindex(f as u32);
        self.reindex(f2 as u32);
        self.reindex_around(a);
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tetrahedron(offset: f64, first: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p = vec![
            DVec3::new(offset, 0.0, 0.0),
            DVec3::new(offset + 1.0, 0.0, 0.0),
            DVec3::new(offset, 1.0, 0.0),
            DVec3::new(offset, 0.0, 1.0),
        ];
        let f = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]].map(|t: [u32; 3]| t.map(|v| v + first));
        (p, f.to_vec())
    }

    /// The identity with a support: a step that moves nothing and adapts
    /// the surface inside the box.
    #[derive(Debug)]
    struct Still(Aabb);

    impl Deformation for Still {
        fn apply(&self, p: DVec3) -> DVec3 {
            p
        }
        fn support(&self) -> Option<Aabb> {
            Some(self.0)
        }
    }

    /// A tiny edge (below L_min/20) beside a vertex of valence 3 breaks the
    /// link condition; the vertex is collapsed into a neighbour first, and
    /// then the edge goes (found by the soak test, level 4, gesture 44).
    #[test]
    fn a_tiny_edge_beside_a_valence_3_vertex_is_still_collapsed() {
        let sphere = primitives::icosphere(1.0, 2);
        let mut pos = sphere.positions().to_vec();
        let mut faces = sphere.faces().to_vec();
        let [a, b, c] = faces[0];
        pos[b as usize] = pos[a as usize] + (pos[b as usize] - pos[a as usize]) * 0.01;
        let v = pos.len() as u32;
        pos.push((pos[a as usize] + pos[b as usize] + pos[c as usize]) / 3.0);
        faces[0] = [a, b, v];
        faces.push([b, c, v]);
        faces.push([c, a, v]);
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let params = AdaptiveParams::new(0.5);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let short = |s: &AdaptiveMesh| s.edge_lengths(None).into_iter().fold(f64::INFINITY, f64::min);
        assert!(short(&surface) < params.edge_min / 20.0);
        surface.step(&Still(Aabb::cube(DVec3::ZERO, 2.0)));
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert!(short(&surface) >= params.edge_min / 20.0, "{}", short(&surface));
    }

    /// A level-2 icosphere whose first face (a, b, w) holds a cap of seven
    /// faces, its three inner vertices `up` above the face, with b moved to
    /// `gap` from a: the tiny edge a–b, whose ends share w besides the two
    /// vertices opposite it. Its surface and a, b.
    fn capped_icosphere(up: f64, gap: f64, params: AdaptiveParams) -> (AdaptiveMesh, u32, u32) {
        let sphere = primitives::icosphere(1.0, 2);
        let mut pos = sphere.positions().to_vec();
        let mut faces = sphere.faces().to_vec();
        let [a, b, w] = faces[0];
        let [pa, pb, pw] = [a, b, w].map(|v| pos[v as usize]);
        let lift = (pb - pa).cross(pw - pa).normalize() * up;
        pos[b as usize] = pa + (pb - pa).normalize() * gap;
        // The cap's vertices above the face, placed by the face before b moved.
        let at = |k: [f64; 3]| k[0] * pa + k[1] * pb + k[2] * pw + lift;
        let n = pos.len() as u32;
        let (c1, c2, c3) = (n, n + 1, n + 2);
        let inner = [at([0.4, 0.4, 0.2]), at([0.2, 0.4, 0.4]), at([0.4, 0.2, 0.4])];
        pos.extend(inner);
        faces[0] = [a, b, c1];
        faces.extend([[b, c2, c1], [b, w, c2], [w, c3, c2], [w, a, c3], [a, c1, c3], [c1, c2, c3]]);
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let shared = surface.ring(a).into_iter().filter(|v| surface.ring(b).contains(v)).count();
        assert!((surface.pos[a as usize] - surface.pos[b as usize]).length() < params.edge_min / 20.0);
        assert_eq!(shared, 3, "w besides the two opposite vertices");
        (surface, a, b)
    }

    /// Decimates around a and b with a support on the far side (only the tiny
    /// edge is wanted) and checks that the edge went and the surface is a
    /// closed manifold with no crossing and no edge below L_min/20: the
    /// collapses and flips made.
    fn decimate_the_tiny_edge(surface: &mut AdaptiveMesh, a: u32, b: u32) -> (usize, usize) {
        let far = Still(Aabb::cube(-surface.pos[a as usize], 0.2));
        let (mut refused, mut flips) = (Vec::new(), 0);
        let collapses = surface.decimate(&far, &[a, b], &mut refused, &mut flips);
        assert!(refused.is_empty());
        assert!(!(surface.vertex_alive[a as usize] && surface.vertex_alive[b as usize]));
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
        let tiny = surface.params.edge_min / 20.0;
        assert!(surface.edge_lengths(None).into_iter().all(|l| l >= tiny));
        (collapses, flips)
    }

    /// A tiny edge whose ends share a third neighbour w (the edges between
    /// the three bound no face: a small cap of seven faces inside them)
    /// breaks the link condition; an edge from an end to w is flipped, and
    /// then the tiny edge goes (found by the soak test, fine seed 8,
    /// gesture 77).
    #[test]
    fn a_tiny_edge_whose_ends_share_a_third_neighbour_is_still_collapsed() {
        let (mut surface, a, b) = capped_icosphere(0.05, 0.02, AdaptiveParams::new(1.0));
        assert_eq!(decimate_the_tiny_edge(&mut surface, a, b), (1, 1));
    }

    /// Where no flip from an end of such an edge to w passes its checks (here
    /// the cap stands 0.4 high over a face of edges near 0.3), an end of the
    /// tiny edge is removed and its ring filled with a fan of faces (found by
    /// the soak test, fine seed 8, gesture 95).
    #[test]
    fn a_tiny_edge_that_no_flip_unlinks_loses_an_end() {
        let (mut surface, a, b) = capped_icosphere(0.4, 0.005, AdaptiveParams::new(1.0));
        let mut c = None;
        surface.for_each_outgoing(a, |e| {
            if surface.edge(e).1 == b {
                c = Some(e);
            }
        });
        assert!(!surface.clone().unlink(c.unwrap()), "no unlinking flip");
        let (faces, vertices) = (surface.face_count(), surface.vertex_alive.iter().filter(|&&v| v).count());
        assert_eq!(decimate_the_tiny_edge(&mut surface, a, b), (1, 0));
        assert_eq!(surface.face_count(), faces - 2);
        assert_eq!(surface.vertex_alive.iter().filter(|&&v| v).count(), vertices - 1);
    }

    /// A tiny edge around a vertex of the step's work (a split's new vertex
    /// may lie outside the support) goes even when both its ends lie outside
    /// the step's support (found by the soak test, coarse seed 3, gesture 32).
    #[test]
    fn a_tiny_edge_outside_the_support_is_collapsed_when_it_is_reached() {
        let sphere = primitives::icosphere(1.0, 2);
        let mut pos = sphere.positions().to_vec();
        let [a, b, _] = sphere.faces()[0];
        let (mid, half) = ((pos[a as usize] + pos[b as usize]) / 2.0, (pos[b as usize] - pos[a as usize]) * 0.005);
        (pos[a as usize], pos[b as usize]) = (mid - half, mid + half);
        let mut mesh = Mesh::new(pos, sphere.faces().to_vec()).unwrap();
        mesh.recompute_normals();
        let params = AdaptiveParams::new(0.5);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let short = |s: &AdaptiveMesh| s.edge_lengths(None).into_iter().fold(f64::INFINITY, f64::min);
        assert!(short(&surface) < params.edge_min / 20.0);
        // A support on the far side of the sphere.
        let far = Still(Aabb::cube(-surface.pos[a as usize], 0.2));
        assert!(!far.support().unwrap().contains(surface.pos[a as usize]));
        let mut refused = Vec::new();
        assert_eq!(surface.decimate(&far, &[a], &mut refused, &mut 0), 1);
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert!(short(&surface) >= params.edge_min / 20.0, "{}", short(&surface));
        assert!(refused.is_empty());
    }

    /// A degenerate face, its third vertex 0.002 from its longest edge (a
    /// cap, which the next move could turn over), in the flat top of a box:
    /// a step that moves nothing removes it, by a flip or a collapse, and
    /// leaves the surface where it was (found by the soak test).
    #[test]
    fn a_cap_in_a_flat_region_is_removed_without_moving_the_surface() {
        let cube = primitives::cuboid([1.0, 1.0, 1.0], 8);
        let mut pos = cube.positions().to_vec();
        let faces = cube.faces().to_vec();
        let top = |t: &[u32; 3], pos: &[DVec3]| t.iter().all(|&v| (pos[v as usize].z - 1.0).abs() < 1e-12);
        let centroid = |t: &[u32; 3], pos: &[DVec3]| t.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / 3.0;
        let f0 = (0..faces.len())
            .filter(|&f| top(&faces[f], &pos))
            .min_by(|&f, &g| {
                let d = |f: usize| centroid(&faces[f], &pos).truncate().length();
                d(f).total_cmp(&d(g))
            })
            .unwrap();
        let t = faces[f0];
        let len = |k: usize| (pos[t[(k + 1) % 3] as usize] - pos[t[k] as usize]).length();
        let k = (0..3).max_by(|&i, &j| len(i).total_cmp(&len(j))).unwrap();
        let (a, b, x) = (t[k] as usize, t[(k + 1) % 3] as usize, t[(k + 2) % 3] as usize);
        let mid = 0.5 * (pos[a] + pos[b]);
        pos[x] = mid + (pos[x] - mid).normalize() * 0.002;
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        let params = AdaptiveParams::new(0.4);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        let worst_height = |m: &Mesh| {
            (0..m.faces().len())
                .filter(|&f| m.triangle(f).iter().all(|p| (p.z - 1.0).abs() < 1e-12))
                .map(|f| {
                    let [p, q, r] = m.triangle(f);
                    let longest = (q - p).length().max((r - q).length()).max((p - r).length());
                    (q - p).cross(r - p).length() / longest
                })
                .fold(f64::INFINITY, f64::min)
        };
        assert!(worst_height(&mesh) < 0.0021);
        let stats = surface.step(&Still(Aabb::new(DVec3::new(-0.5, -0.5, 0.9), DVec3::new(0.5, 0.5, 1.1))));
        let out = surface.to_mesh();
        assert!(stats.flips + stats.collapses > 0, "{stats:?}");
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(crate::measure::self_intersections(&out), 0);
        assert!(worst_height(&out) >= params.edge_min / 20.0, "{} {stats:?}", worst_height(&out));
        // Nothing left the box's faces: flips and collapses within the flat top keep it flat.
        for p in out.positions() {
            assert!(p.abs().max_element() > 1.0 - 1e-12, "{p} is inside the box");
        }
        assert!((crate::measure::volume(&out) - 8.0).abs() < 1e-12, "{}", crate::measure::volume(&out));
    }

    /// The new vertex of a split goes on the curve through the edge's ends,
    /// which bulges past the faces; where another sheet lies in that bulge
    /// the split is made at the edge's middle instead, and nothing crosses.
    #[test]
    fn a_split_beside_another_sheet_stays_off_it() {
        // A level-0 icosphere (edges 1.05, chords' middles at radius 0.85)
        // and a small ball straddling the unit sphere over one edge's middle,
        // clear of the faces before the step.
        let big = primitives::icosphere(1.0, 0);
        let [a, b, _] = big.faces()[0];
        let (pa, pb) = (big.positions()[a as usize], big.positions()[b as usize]);
        let dir = (0.5 * (pa + pb)).normalize();
        let ball = primitives::icosphere(0.05, 1);
        let mut pos = big.positions().to_vec();
        let first = pos.len() as u32;
        pos.extend(ball.positions().iter().map(|p| *p + dir * 0.97));
        let mut faces = big.faces().to_vec();
        faces.extend(ball.faces().iter().map(|t| t.map(|v| v + first)));
        let mut mesh = Mesh::new(pos, faces).unwrap();
        mesh.recompute_normals();
        assert_eq!(measure::self_intersections(&mesh), 0);
        let params = AdaptiveParams::new(0.8);
        let mut surface = AdaptiveMesh::new(&mesh, params).unwrap();
        // The support holds a but not the ball.
        let stats = surface.step(&Still(Aabb::cube(pa, 0.3)));
        assert!(stats.splits > 0);
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
        // Away from the ball the new vertices lie on the curves, past the
        // chords' middles.
        let curved =
            out.positions()[first as usize + ball.vertex_count()..].iter().filter(|p| p.length() > 0.95).count();
        assert!(curved > 4, "{curved}");
    }

    /// Before its move, a step that bends space across the coarse faces of a
    /// level-1 icosphere has its edges split until f is within L_max/20 of
    /// affine along each (or the edge is no longer than L_max); the surface stays
    /// where it was, valid, and its faces keep angles that longest-edge
    /// bisection bounds.
    #[test]
    fn a_bending_step_is_refined_before_its_move() {
        let sphere = primitives::icosphere(1.0, 1);
        let params = AdaptiveParams::new(0.1);
        let mut surface = AdaptiveMesh::new(&sphere, params).unwrap();
        let at = sphere.positions()[0];
        let pull = SwirlingSweeper::new(at, at * 0.4, 0.9, 8, SwirlMethod::Split, None).unwrap();
        let step = pull.as_stepped().and_then(|s| s.step(0)).unwrap();
        let touched = surface.in_step_support(step);
        let splits = surface.refine_before_move(step, &touched);
        assert!(splits > 20, "{splits}");
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
        let support = step.support();
        let mut checked = 0;
        for c in surface.edges_around(&surface.in_step_support(step)) {
            let (a, b) = surface.edge(c);
            let (pa, pb) = (surface.pos[a as usize], surface.pos[b as usize]);
            if (pa - pb).length() <= params.edge_max || !surface.in_support(support.as_ref(), a, b) {
                continue;
            }
            let bend = (step.apply(0.5 * (pa + pb)) - 0.5 * (step.apply(pa) + step.apply(pb))).length();
            assert!(bend <= params.edge_max / 20.0, "edge ({a}, {b}): f is {bend} from affine");
            checked += 1;
        }
        assert!(checked > 20, "{checked}");
        // The icosphere's faces have angles of 55° to 65°; longest-edge
        // bisection keeps them above half the smallest (the new vertices lie
        // on curves, a little off the chords).
        let smallest = (0..surface.faces.len())
            .filter(|&f| surface.face_alive[f])
            .map(|f| min_angle(surface.faces[f].map(|v| surface.pos[v as usize])))
            .fold(f64::INFINITY, f64::min);
        assert!(smallest.to_degrees() > 25.0, "{}", smallest.to_degrees());
    }

    /// A vertex of a thin pancake's bottom sheet, pushed up by a tool smaller
    /// than the faces, goes through the top sheet's face above it when that
    /// face stays flat (its corners lie where the tool barely reaches): the
    /// smooth map lifts both sheets alike and does not fold, the flat faces
    /// do. The move is undone, the crossing faces are split, and it is made
    /// again until the surface follows.
    #[test]
    fn a_move_that_makes_flat_faces_cross_is_redone_on_split_faces() {
        let ball = primitives::icosphere(1.0, 2);
        // Tilted first: the icosphere is symmetric across z = 0, which would
        // put a top vertex above every bottom one.
        let tilt = glam::DQuat::from_rotation_x(0.3);
        let flat = Mesh::new(
            ball.positions().iter().map(|p| (tilt * *p) * DVec3::new(1.0, 1.0, 0.03)).collect(),
            ball.faces().to_vec(),
        )
        .unwrap();
        let longest = measure::edge_lengths(&flat).unwrap().2;
        let params = AdaptiveParams::new(longest * 1.01);
        // The bottom vertex near the middle farthest, across, from the top's vertices.
        let ps = flat.positions();
        let across = |p: DVec3| {
            ps.iter()
                .filter(|q| q.z > 0.0)
                .map(|q| (q.truncate() - p.truncate()).length())
                .fold(f64::INFINITY, f64::min)
        };
        let bottom = ps
            .iter()
            .copied()
            .filter(|p| p.z < 0.0 && p.truncate().length() < 0.5)
            .max_by(|a, b| across(*a).total_cmp(&across(*b)))
            .unwrap();
        assert!(across(bottom) > 0.08, "{}", across(bottom));
        let field = Field::new(Tool::ball(bottom, 0.02).unwrap(), 0.04).unwrap();
        let push = Sweeper::new(field, AffineLog::translation(DVec3::new(0.0, 0.0, 0.15)), None, false).unwrap();
        // The move alone, on the flat faces: they cross.
        let moved =
            Mesh::new(flat.positions().iter().map(|p| push.apply(*p)).collect(), flat.faces().to_vec()).unwrap();
        assert!(measure::self_intersections(&moved) > 0);
        let mut surface = AdaptiveMesh::new(&flat, params).unwrap();
        let stats = surface.deform(&push);
        assert!(stats.redone_moves > 0, "{stats:?}");
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0, "{stats:?}");
    }

    /// A step that pushes one ball into another (a map that folds between
    /// them, so that no refinement can resolve it): the faces that would
    /// cross are held back short of their move, the surface stays free of
    /// crossings, and away from the contact it follows the map exactly.
    #[test]
    fn a_move_that_pushes_one_shape_into_another_is_held_back() {
        /// Translates the ball of radius 1.02 about `centre` by `by`, and
        /// nothing beyond 1.09 (a smooth step between).
        #[derive(Debug)]
        struct Push {
            centre: DVec3,
            by: DVec3,
        }
        impl Deformation for Push {
            fn apply(&self, p: DVec3) -> DVec3 {
                let s = (((p - self.centre).length() - 1.02) / 0.07).clamp(0.0, 1.0);
                p + self.by * (1.0 - s * s * (3.0 - 2.0 * s))
            }
            fn support(&self) -> Option<Aabb> {
                None
            }
        }
        let ball = primitives::icosphere(1.0, 2);
        let (left, right) = (DVec3::new(-1.05, 0.0, 0.0), DVec3::new(1.05, 0.0, 0.0));
        let mut pos: Vec<DVec3> = ball.positions().iter().map(|p| *p + left).collect();
        pos.extend(ball.positions().iter().map(|p| *p + right));
        let n = ball.vertex_count() as u32;
        let mut faces = ball.faces().to_vec();
        faces.extend(ball.faces().iter().map(|t| t.map(|v| v + n)));
        let two = Mesh::new(pos, faces).unwrap();
        let push = Push { centre: left, by: DVec3::new(0.3, 0.0, 0.0) };
        // The move alone drives the left ball 0.2 into the right one.
        let moved = Mesh::new(two.positions().iter().map(|p| push.apply(*p)).collect(), two.faces().to_vec()).unwrap();
        assert!(measure::self_intersections(&moved) > 0);
        let longest = measure::edge_lengths(&two).unwrap().2;
        let mut surface = AdaptiveMesh::new(&two, AdaptiveParams::new(longest * 1.01)).unwrap();
        let stats = surface.step(&push);
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0, "{stats:?}");
        assert!(stats.held > 0, "{stats:?}");
        // The far side of the left ball went the whole way, the right ball
        // stayed, and the left ball's front stopped short of the right one.
        let (mut far, mut stopped) = (0, 0);
        for (i, &from) in two.positions().iter().enumerate() {
            if !surface.vertex_alive[i] {
                continue;
            }
            let p = &surface.pos[i];
            if from.x < left.x - 0.5 && (from - left).length() < 1.001 {
                assert_eq!(*p, push.apply(from), "vertex {i} at {from}");
                far += 1;
            }
            if (push.apply(from) - right).length() < 0.99 {
                let r = (*p - right).length();
                assert!(r > 1.0 - longest / 20.0, "vertex {i} at {from} went {r} from the right ball's centre");
                stopped += 1;
            }
        }
        assert!(far > 10 && stopped > 0, "{far} {stopped}");
        // Edges at the held vertices, stretched between them and the moved
        // ones, are split at their middles: every edge within [L_min/20, L_max].
        let p = surface.params;
        for l in surface.edge_lengths(None) {
            assert!((p.edge_min / 20.0..=p.edge_max * (1.0 + 1e-9)).contains(&l), "an edge of {l}");
        }
        // The right ball is only remeshed: its vertices stay on its sphere,
        // to the fictitious curves' L_max/20.
        for p in (n as usize..2 * n as usize).filter(|&i| surface.vertex_alive[i]).map(|i| surface.pos[i]) {
            let r = (p - right).length();
            assert!((r - 1.0).abs() < longest / 20.0, "{p} is {r} from the right ball's centre");
        }
    }

    /// An edge from a held vertex to one the step moved is not f of an edge
    /// before it: refinement splits it at its middle. (At f of its curve
    /// point the new vertex lands by the moved end, which reads as a jump of
    /// the map, and the edge stayed long: the soak test's coarse session
    /// with seed 3, gesture 86, an edge of 1.9 L_max.)
    #[test]
    fn an_edge_stretched_by_a_held_vertex_is_split() {
        #[derive(Debug)]
        struct Shift(DVec3);
        impl Deformation for Shift {
            fn apply(&self, p: DVec3) -> DVec3 {
                p + self.0
            }
            fn support(&self) -> Option<Aabb> {
                None
            }
        }
        let ball = primitives::icosphere(1.0, 2);
        let longest = measure::edge_lengths(&ball).unwrap().2;
        let mut surface = AdaptiveMesh::new(&ball, AdaptiveParams::new(longest * 1.01)).unwrap();
        let shift = Shift(DVec3::new(0.5, 0.2, 0.0));
        // The step's move, with vertex 0 held where it was.
        let all: Vec<u32> = (0..ball.vertex_count() as u32).collect();
        surface.move_vertices(&shift, &all);
        let i = 0;
        surface.grid.moved(0, surface.pos[i], surface.prev_pos[i]);
        (surface.pos[i], surface.nrm[i]) = (surface.prev_pos[i], surface.prev_nrm[i]);
        surface.held.insert(0);
        assert!(surface.edge_lengths(None).iter().any(|&l| l > 1.5 * surface.params.edge_max));
        assert!(surface.refine(&shift, &all) > 0);
        let most = surface.edge_lengths(None).into_iter().fold(0.0, f64::max);
        assert!(most <= surface.params.edge_max, "an edge of {most} is left");
    }

    /// A vertex brought within L_min/200 of a neighbour, whose collapse is
    /// left aside, moves along the surface away from it: every edge at it is
    /// within [L_min/20, L_max] again and the surface stays where it was.
    #[test]
    fn a_tiny_edge_is_lengthened_by_moving_its_end_along_the_surface() {
        let sphere = primitives::icosphere(1.0, 3);
        let mut surface = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.3)).unwrap();
        let v = 0u32;
        let w = surface.ring(v)[0];
        let (pv, pw) = (surface.pos[v as usize], surface.pos[w as usize]);
        let squeezed = pw + (pv - pw).normalize() * surface.params.edge_min / 200.0;
        for p in [&mut surface.pos, &mut surface.prev_pos] {
            p[v as usize] = squeezed;
        }
        surface.grid.moved(v, pv, squeezed);
        assert_eq!(surface.relax_tiny(&spacewarp::Identity, &[v]), 1);
        let p = surface.pos[v as usize];
        assert_eq!(p, surface.prev_pos[v as usize]);
        let tiny = surface.params.edge_min / 20.0;
        for x in surface.ring(v) {
            let l = (surface.pos[x as usize] - p).length();
            assert!((tiny..=surface.params.edge_max).contains(&l), "{l}");
        }
        // In the tangent plane of a unit sphere: off it by about d²/2.
        assert!((p.length() - 1.0).abs() < 0.01, "{}", p.length());
        let out = surface.to_mesh();
        assert!(out.topology().is_closed() && out.topology().is_manifold(&out));
        assert_eq!(measure::self_intersections(&out), 0);
    }

    /// A step that moves every vertex rigidly (inside a large tool) splits
    /// nothing before its move.
    #[test]
    fn a_rigid_step_splits_nothing_before_its_move() {
        let sphere = primitives::icosphere(1.0, 1);
        let mut surface = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.1)).unwrap();
        let field = Field::new(Tool::ball(DVec3::ZERO, 2.0).unwrap(), 1.0).unwrap();
        let turn = Sweeper::new(field, AffineLog::rotation(DVec3::ZERO, DVec3::Z, 1.0), None, false).unwrap();
        let step = turn.as_stepped().and_then(|s| s.step(0)).unwrap();
        let touched = surface.in_step_support(step);
        assert_eq!(touched.len(), sphere.vertex_count());
        assert_eq!(surface.refine_before_move(step, &touched), 0);
    }

    /// Only closed, manifold, consistently oriented meshes are taken; the
    /// half-edge checks agree with the mesh's topology.
    #[test]
    fn open_bowtie_and_misoriented_meshes_are_refused() {
        let params = AdaptiveParams::new(0.5);
        let (p, f) = tetrahedron(0.0, 0);
        let tet = Mesh::new(p.clone(), f.clone()).unwrap();
        assert!(AdaptiveMesh::new(&tet, params).is_ok());
        let open = Mesh::new(p.clone(), f[..3].to_vec()).unwrap();
        assert!(
            matches!(AdaptiveMesh::new(&open, params), Err(AdaptiveError::NotClosed(m)) if m.contains("closed: false"))
        );
        let mut flipped = f.clone();
        flipped[3] = [1, 3, 2];
        let flipped = Mesh::new(p.clone(), flipped).unwrap();
        assert!(AdaptiveMesh::new(&flipped, params).is_err());
        // Two tetrahedra sharing one vertex: closed, every edge in two faces, but the vertex has two fans.
        // The second is the first's point reflection through vertex 0 (at the origin), faces reversed.
        let mut all = p.clone();
        all.extend(p[1..].iter().map(|v| -*v));
        let mut faces = f.clone();
        faces.extend(f.iter().map(|t| {
            let m = t.map(|v| if v == 0 { 0 } else { v + 3 });
            [m[0], m[2], m[1]]
        }));
        let bowtie = Mesh::new(all, faces).unwrap();
        assert!(bowtie.topology().is_closed() && !bowtie.topology().is_manifold(&bowtie));
        assert!(
            matches!(AdaptiveMesh::new(&bowtie, params), Err(AdaptiveError::NotClosed(m)) if m.contains("manifold: false"))
        );
    }
    use crate::{measure, primitives};
    use proptest::prelude::*;
    use spacewarp::blend::Sweeper;
    use spacewarp::blend::{SwirlMethod, SwirlingSweeper};
    use spacewarp::math::screw::AffineLog;
    use spacewarp::tool::{Field, Tool};

    fn invariants(am: &AdaptiveMesh, support: Option<&Aabb>) -> Result<(), String> {
        let m = am.to_mesh();
        let t = m.topology();
        if !t.is_closed() || !t.is_manifold(&m) {
            return Err(format!("closed {} manifold {}", t.is_closed(), t.is_manifold(&m)));
        }
        let euler = m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64;
        if euler != 2 {
            return Err(format!("Euler characteristic {euler}"));
        }
        if measure::volume(&m) <= 0.0 {
            return Err("orientation flipped".into());
        }
        // Twins are consistent.
        for (f, tri) in am.faces.iter().enumerate() {
            if !am.face_alive[f] {
                continue;
            }
            for k in 0..3 {
                let c = am.twin[3 * f + k];
                let (a, b) = am.edge(c);
                if (a, b) != (tri[(k + 1) % 3], tri[k]) || !am.face_alive[(c / 3) as usize] {
                    return Err(format!("bad twin at face {f} slot {k}"));
                }
            }
        }
        let p = am.params;
        let all = am.edge_lengths(None);
        let shortest = all.iter().copied().fold(f64::INFINITY, f64::min);
        if shortest < p.edge_min / 20.0 * (1.0 - 1e-9) {
            return Err(format!("an edge of {shortest} is below L_min/20 = {}", p.edge_min / 20.0));
        }
        if let Some(b) = support {
            let longest = am.edge_lengths(Some(b)).iter().copied().fold(0.0, f64::max);
            if longest > p.edge_max * (1.0 + 1e-9) {
                return Err(format!("an edge of {longest} in the support exceeds L_max = {}", p.edge_max));
            }
        }
        let x = measure::self_intersections(&m);
        if x != 0 {
            return Err(format!("{x} self-intersections"));
        }
        Ok(())
    }

    pub(super) fn gesture(kind: u8, h: DVec3, d: DVec3, r: f64) -> Box<dyn Deformation> {
        match kind % 3 {
            0 => Box::new(SwirlingSweeper::new(h, d, r, 8, SwirlMethod::Split, None).unwrap()),
            1 => {
                let field = Field::new(Tool::ball(h, r * 0.5).unwrap(), r).unwrap();
                Box::new(Sweeper::new(field, AffineLog::translation(d), None, false).unwrap())
            }
            _ => {
                let field = Field::new(Tool::ball(h, r * 0.5).unwrap(), r).unwrap();
                let axis = d.normalize_or(DVec3::Z);
                Box::new(
                    Sweeper::new(field, AffineLog::rotation(h * 0.5, axis, d.length() * 2.0), None, false).unwrap(),
                )
            }
        }
    }

    /// Replays gestures (kind, h, length) on a level-3 icosphere, checking the
    /// invariants after every step.
    fn replay(gestures: &[(u8, f64, f64, f64, f64)]) -> Result<(), String> {
        let sphere = primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.15)).map_err(|e| e.to_string())?;
        for &(kind, x, y, z, len) in gestures {
            let h = DVec3::new(x, y, z).normalize_or(DVec3::Z);
            let d = (h + DVec3::new(z, x, y) * 0.5).normalize() * len;
            let f = gesture(kind, h, d, 0.35);
            let stepped = f.as_stepped().ok_or("not stepped")?;
            for k in 0..stepped.step_count() {
                let step = stepped.step(k).ok_or("no step")?;
                am.step(step);
                invariants(&am, step.support().as_ref())
                    .map_err(|e| format!("gesture of kind {kind}, step {k}: {e}"))?;
            }
        }
        Ok(())
    }

    proptest! {
        // A fixed seed: the same cases on every run (CI must not depend on luck);
        // change it locally to explore.
        #![proptest_config(ProptestConfig { cases: 12, rng_seed: proptest::test_runner::RngSeed::Fixed(20261213), ..ProptestConfig::default() })]
        #[test]
        fn every_step_keeps_the_surface_valid(g in proptest::collection::vec((0u8..3, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.1f64..0.6), 3)) {
            replay(&g).map_err(TestCaseError::fail)?;
        }
    }

    /// A case a random seed found: with a vertex listed twice among a step's
    /// touched vertices, its pre-step state was overwritten by the post-step one
    /// and splits made coincident vertices. The touched list is now a set.
    #[test]
    fn no_coincident_vertices_after_an_extreme_pull() {
        replay(&[
            (0u8, 0.0, 0.6925023755945908, 0.0, 0.1),
            (1, 0.0034976114566365843, -0.6362393051519769, 0.9120738750433833, 0.47699666511128946),
        ])
        .unwrap();
    }

    /// A case a wider random search found: after the first step of a sweeper pull
    /// of 0.55, a collapse that tilted a neighbouring face by almost 80° made one
    /// pair of faces intersect. Collapses now tilt no face by more than 60°.
    #[test]
    fn no_self_intersection_after_a_long_sweeper_pull() {
        replay(&[
            (0u8, 0.7838757269982183, 0.28016062081755777, 0.0, 0.1),
            (1, 0.2883276729417561, -0.7123222893496356, 0.8476558777504845, 0.552146117342175),
        ])
        .unwrap();
    }

    /// A case a wider random search found (seed 28 of 24 cases): a collapse after
    /// a swirl then a sweeper pull made two faces intersect. Collapses are now
    /// checked against the faces around them with exact predicates.
    #[test]
    fn no_self_intersection_after_a_swirl_then_a_pull() {
        replay(&[
            (0u8, 0.0, -0.12362116987014155, -0.9529359172328064, 0.43592691697051317),
            (1, 0.7236378207778323, -0.4180645724577284, -0.4058955532860316, 0.1692898202450767),
        ])
        .unwrap();
    }

    #[test]
    fn a_long_pull_is_refined_and_stays_manifold() {
        let sphere = primitives::icosphere(1.0, 3);
        let before = sphere.faces().len();
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.15)).unwrap();
        let f = SwirlingSweeper::new(DVec3::Z, DVec3::new(0.0, 0.0, 1.5), 0.4, 8, SwirlMethod::Split, None).unwrap();
        let stats = am.deform(&f);
        assert!(stats.splits > 100, "{stats:?}");
        assert!(am.face_count() > before);
        invariants(&am, None).unwrap();
        let longest = am.edge_lengths(None).into_iter().fold(0.0, f64::max);
        assert!(longest <= 0.15 + 1e-9 || longest <= sphere_edge_max(&sphere), "longest edge {longest}");
    }

    /// Survey §3.2, figure 36: a small punch leaves fine triangles in its dent; a
    /// wide punch pressed onto the same place flattens the dent against its tool,
    /// and the decimation that comes with it coarsens those triangles again.
    #[test]
    fn a_second_punch_coarsens_the_first_ones_fine_triangles() {
        let sphere = primitives::icosphere(1.0, 5);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.08)).unwrap();
        let punch = |center: f64, radius: f64, lambda: f64, depth: f64| {
            let field = Field::new(Tool::ball(DVec3::new(0.0, 0.0, center), radius).unwrap(), lambda).unwrap();
            Sweeper::new(field, AffineLog::translation(DVec3::new(0.0, 0.0, -depth)), None, false).unwrap()
        };
        // The faces over the first dent: within 0.25 of the z axis, upper half.
        let dent = |am: &AdaptiveMesh| {
            let m = am.to_mesh();
            let p = m.positions();
            let inside = |f: &[u32; 3]| {
                let c = (p[f[0] as usize] + p[f[1] as usize] + p[f[2] as usize]) / 3.0;
                c.truncate().length() < 0.25 && c.z > 0.0
            };
            let faces: Vec<_> = m.faces().iter().filter(|f| inside(f)).collect();
            let shortest = faces
                .iter()
                .flat_map(|f| (0..3).map(move |k| p[f[k] as usize].distance(p[f[(k + 1) % 3] as usize])))
                .fold(f64::INFINITY, f64::min);
            (faces.len(), shortest)
        };
        let (faces0, _) = dent(&am);
        am.deform(&punch(1.13, 0.1, 0.15, 0.3));
        let (faces1, shortest1) = dent(&am);
        invariants(&am, None).unwrap();
        am.deform(&punch(1.55, 0.5, 0.3, 0.45));
        let (faces2, shortest2) = dent(&am);
        invariants(&am, None).unwrap();
        assert!(faces1 > faces0 * 3 / 2, "the first punch refines its dent: {faces0} → {faces1} faces");
        assert!(faces2 * 2 < faces1, "the second punch coarsens it: {faces1} → {faces2} faces");
        assert!(shortest2 > shortest1 * 2.0, "shortest edge {shortest1} → {shortest2}");
    }

    /// An FFD lattice narrower than the sphere moves the part inside and leaves
    /// the rest: the map jumps at the lattice's sides. An edge across the jump
    /// whose middle lands at one of its ends is left long (no refinement can
    /// close a gap) instead of being split without end (36 865 splits, the
    /// step's cap, and 8 GB before).
    #[test]
    fn a_lattice_that_cuts_the_sphere_refines_a_little_and_stops() {
        let recipe =
            spacewarp::recipe::Recipe::from_toml(include_str!("../../../../examples/recipes/ffd.toml")).unwrap();
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.2)).unwrap();
        let stats = am.deform(&recipe.build().unwrap());
        // The surface stays closed and of genus 0; it may cross itself, as the
        // jump makes it do without the adaptive surface too.
        let m = am.to_mesh();
        let t = m.topology();
        assert!(t.is_closed() && t.is_manifold(&m));
        assert_eq!(m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64, 2);
        let n = m.vertex_count();
        assert!(stats.splits > 0, "the lattice's inside is refined");
        assert!(
            n < 4 * sphere.vertex_count(),
            "{} → {n} vertices after {} splits",
            sphere.vertex_count(),
            stats.splits
        );
    }

    /// The skeleton example (13 frames, the upper bone swinging 70°) on a
    /// sphere larger than its lattice: each frame's step inverts the frame
    /// before by Newton, which stalled near the lattice's top and gave NaN,
    /// and the surface then split without end (20 GB). The steps now find
    /// their rest points, and the surface stays finite, closed and of genus 0
    /// with a bounded number of faces. (It may cross itself where the
    /// lattice's extrapolation folds, as it does without the adaptive surface.)
    #[test]
    fn the_skeleton_example_on_a_sphere_larger_than_its_lattice_stays_finite() {
        let recipe =
            spacewarp::recipe::Recipe::from_toml(include_str!("../../../../examples/recipes/skeleton.toml")).unwrap();
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.24)).unwrap();
        let stats = am.deform(&recipe.build().unwrap());
        assert_eq!(stats.steps, 13);
        assert_eq!(am.first_non_finite(), None);
        let m = am.to_mesh();
        assert!(m.positions().iter().all(|p| p.is_finite()));
        let t = m.topology();
        assert!(t.is_closed() && t.is_manifold(&m));
        assert_eq!(m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64, 2);
        assert!(m.faces().len() < 4 * sphere.faces().len(), "{} faces", m.faces().len());
    }

    /// A step whose map is undefined (NaN) at some vertices: the surface is
    /// only moved from then on, never refined on positions that mean nothing,
    /// so the steps end at once and the caller can name the vertex.
    /// A step that stretches the surface a million-fold, or takes it
    /// beyond the grid's reach, stops the refinement at once (it took
    /// minutes, every vertex in one cell of the grid), and the runner names
    /// the vertex: the mesh is kept.
    #[test]
    fn a_step_beyond_the_surfaces_reach_stops_its_refinement() {
        #[derive(Debug)]
        struct Affine(glam::DAffine3);
        impl Deformation for Affine {
            fn apply(&self, p: DVec3) -> DVec3 {
                self.0.transform_point3(p)
            }
        }
        let sphere = crate::primitives::icosphere(1.0, 2);
        let params = AdaptiveParams::new(0.3);
        let scale = Affine(glam::DAffine3::from_scale(DVec3::splat(1e6)));
        let far = Affine(glam::DAffine3::from_translation(DVec3::new(0.0, 1e12, 0.0)));
        // A rigid move far away stretches nothing but leaves the grid's reach.
        for (map, stretched) in [(&scale, true), (&far, false)] {
            let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
            let stats = am.step(map);
            assert_eq!(stats.splits, 0, "{stats:?}");
            let why = am.stopped().unwrap();
            match why {
                Stopped::Stretched { vertex, length, limit } => {
                    assert!(stretched && limit == MAX_STRETCH * 0.3 && length > limit);
                    assert!(vertex < sphere.vertex_count());
                }
                Stopped::TooFar { position, limit, .. } => {
                    assert!(!stretched && limit == MAX_REACH * 0.3 && position.y > limit);
                }
                Stopped::NonFinite { .. } | Stopped::Unresolved { .. } | Stopped::Budget { .. } => panic!("{why:?}"),
            }
            // Later steps only move it.
            assert_eq!(am.step(&Affine(glam::DAffine3::from_scale(DVec3::splat(0.5)))).splits, 0);
            let mut runner = crate::run::Runner::new(sphere.clone(), Some(params));
            let err = runner.space(map).unwrap_err();
            assert!(
                matches!(err, crate::run::RunError::Stretched { .. } | crate::run::RunError::TooFar { .. }),
                "{err}"
            );
            assert_eq!(runner.mesh().positions(), sphere.positions(), "the mesh is kept");
        }
        // A large rigid move within reach, and a scale by 3, are followed.
        for map in [
            Affine(glam::DAffine3::from_translation(DVec3::new(0.0, 1e6, 0.0))),
            Affine(glam::DAffine3::from_scale(DVec3::splat(3.0))),
        ] {
            let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
            am.step(&map);
            assert_eq!(am.stopped(), None);
        }
    }

    #[test]
    fn a_map_undefined_at_some_vertices_ends_its_steps_at_once() {
        #[derive(Debug)]
        struct Undefined;
        impl Deformation for Undefined {
            fn apply(&self, p: DVec3) -> DVec3 {
                if p.x > 0.5 {
                    DVec3::NAN
                } else {
                    p + DVec3::new(0.0, 0.0, 0.3 * p.x)
                }
            }
        }
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.24)).unwrap();
        let mut splits = 0;
        for _ in 0..20 {
            splits += am.step(&Undefined).splits;
        }
        let (v, p) = am.first_non_finite().unwrap();
        // The mesh keeps every face, and the vertex where it was taken.
        let out = am.to_mesh();
        assert!(!p.is_finite() && !out.positions()[v].is_finite());
        assert_eq!(out.faces().len(), am.face_count());
        assert!(splits <= sphere.faces().len(), "{splits} splits");
        assert!(am.face_count() <= 2 * sphere.faces().len(), "{} faces", am.face_count());
        // Through the runner: an error that names the vertex, not an empty mesh.
        let mut runner = crate::run::Runner::new(sphere.clone(), Some(AdaptiveParams::new(0.24)));
        let err = runner.space(&Undefined).unwrap_err();
        assert!(matches!(err, crate::run::RunError::NonFiniteVertex { .. }), "{err}");
    }

    /// Survey §3.2, figure 35: the U-shape twisted in 18 steps of 10° keeps a
    /// valid surface, and the edges along its sharp creases, which must collapse
    /// once below L_min/20, do (they keep one end when the fictitious curve's
    /// middle would tilt the faces).
    #[test]
    fn the_twisted_u_shape_stays_valid_with_no_edge_below_the_bound() {
        let recipe =
            spacewarp::recipe::Recipe::from_toml(include_str!("../../../../examples/recipes/adaptive_twist.toml"))
                .unwrap();
        let params = AdaptiveParams::from_spec(recipe.adaptive.as_ref().unwrap());
        let mut am = AdaptiveMesh::new(&primitives::u_shape(32), params).unwrap();
        let before = am.face_count();
        am.deform(&recipe.build().unwrap());
        invariants(&am, None).unwrap();
        assert!(am.face_count() > before * 2, "{before} → {} faces", am.face_count());
    }

    fn sphere_edge_max(m: &Mesh) -> f64 {
        measure::edge_lengths(m).map_or(0.0, |e| e.2)
    }

    #[test]
    fn fictitious_vertex_lies_on_the_circle_for_sphere_normals() {
        // Two points of the unit circle with their radial normals: c(½) is much
        // closer to the arc than the chord's midpoint.
        for deg in [10.0f64, 30.0, 60.0] {
            let (a, b) = (DVec3::X, DVec3::new(deg.to_radians().cos(), deg.to_radians().sin(), 0.0));
            let c = fictitious_vertex(a, a, b, b);
            let chord = 1.0 - (0.5 * (a + b)).length();
            assert!((c.length() - 1.0).abs() < 0.3 * chord, "{deg}: {c:?}");
        }
        // Coplanar normals on a flat edge: the midpoint.
        let c = fictitious_vertex(DVec3::ZERO, DVec3::Z, DVec3::X, DVec3::Z);
        assert!((c - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-15);
    }

    #[test]
    fn open_meshes_and_bad_parameters_are_refused() {
        assert!(AdaptiveMesh::new(&primitives::grid_plane(1.0, 4), AdaptiveParams::new(0.1)).is_err());
        assert!(AdaptiveMesh::new(&primitives::icosphere(1.0, 1), AdaptiveParams::new(-1.0)).is_err());
        let mut p = AdaptiveParams::new(0.1);
        p.edge_min = 0.2;
        assert!(AdaptiveMesh::new(&primitives::icosphere(1.0, 1), p).is_err());
    }
}
#[cfg(test)]
mod budget_tests {
    use super::*;

    fn twist(angle_deg: f64) -> spacewarp::combine::Compose {
        let recipe =
            format!("[[deform]]\nkind = \"twist\"\naxis = \"y\"\nrange = [-1.0, 1.0]\nangle_deg = {angle_deg}\n");
        spacewarp::recipe::Recipe::from_toml(&recipe).unwrap().build().unwrap()
    }

    /// A twist of 1.43·10¹⁰ degrees in one step scrambles every edge (its
    /// ends turned by random angles): no refinement follows it, and it is
    /// refused after the move, before any test of crossing faces (whose
    /// cost on such a surface is the square of its faces: it ran for ever).
    /// A twist of 720° in one step is followed.
    #[test]
    fn a_motion_no_surface_follows_is_refused_and_one_it_can_is_followed() {
        let sphere = crate::primitives::icosphere(1.0, 3);
        let params = AdaptiveParams::new(0.1);
        let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
        // (Its long edges are split before the move; nothing after it.)
        let stats = am.step(&twist(1.43e10));
        assert_eq!((stats.collapses, stats.flips), (0, 0), "{stats:?}");
        match am.stopped() {
            Some(Stopped::Unresolved { vertex, length, reach }) => {
                assert!(vertex < sphere.vertex_count() && length > 0.005 && reach > 2.0 * length);
            }
            other => panic!("{other:?}"),
        }
        let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
        let stats = am.step(&twist(720.0));
        assert_eq!(am.stopped(), None, "{stats:?}");
        assert!(stats.splits > 1000, "{stats:?}");
        let lengths = am.edge_lengths(None);
        assert!(lengths.iter().all(|&l| l <= 0.1 * 1.000_001), "the twisted surface is refined to L_max");
    }

    /// A step past `step_faces` or `max_faces` is refused, naming the
    /// budget, and the faces it made stay within it; the same step within
    /// the budgets is followed.
    #[test]
    fn a_step_past_a_budget_is_refused() {
        let sphere = crate::primitives::icosphere(1.0, 2);
        let base = AdaptiveParams::new(0.2);
        let full = {
            let mut am = AdaptiveMesh::new(&sphere, base).unwrap();
            let stats = am.step(&twist(360.0));
            assert_eq!(am.stopped(), None);
            assert_eq!(am.check_indices(), Ok(()));
            (stats.splits, am.face_count())
        };
        assert!(full.0 > 100, "{full:?}");
        let faces = sphere.faces().len();
        for (params, field, limit) in [
            (AdaptiveParams { step_faces: 64, ..base }, "step_faces", 64),
            (AdaptiveParams { max_faces: faces + 50, ..base }, "max_faces", faces + 50),
        ] {
            let mut am = AdaptiveMesh::new(&sphere, params).unwrap();
            am.step(&twist(360.0));
            assert_eq!(am.stopped(), Some(Stopped::Budget { field, limit }));
            assert!(am.face_count() <= faces + 64, "{}", am.face_count());
            let mut runner = crate::run::Runner::new(sphere.clone(), Some(params));
            let err = runner.space(&twist(360.0)).unwrap_err();
            assert!(err.to_string().contains(&format!("`adaptive.{field}` = {limit}")), "{err}");
            assert_eq!(runner.mesh().positions(), sphere.positions(), "the mesh is kept");
        }
        // (Its faces peak before the collapses: at most two a split.)
        let roomy = AdaptiveParams { step_faces: 2 * full.0, max_faces: faces + 2 * full.0, ..base };
        let mut am = AdaptiveMesh::new(&sphere, roomy).unwrap();
        am.step(&twist(360.0));
        assert_eq!(am.stopped(), None);
        assert_eq!(am.face_count(), full.1);
    }

    /// Budgets below two faces are refused when the parameters are checked,
    /// and a recipe's `[adaptive]` table sets both.
    #[test]
    fn budgets_are_validated_and_read_from_the_recipe() {
        for params in [
            AdaptiveParams { max_faces: 1, ..AdaptiveParams::new(0.1) },
            AdaptiveParams { step_faces: 0, ..AdaptiveParams::new(0.1) },
        ] {
            assert!(matches!(params.validate(), Err(AdaptiveError::Param { .. })), "{params:?}");
        }
        let recipe = spacewarp::recipe::Recipe::from_toml(
            "[adaptive]\nedge_max = 0.1\nmax_faces = 5000\nstep_faces = 300\n\n[[deform]]\nkind = \"twist\"\nangle_deg = 1.0\n",
        )
        .unwrap();
        let params = AdaptiveParams::from_spec(recipe.adaptive.as_ref().unwrap());
        assert_eq!((params.max_faces, params.step_faces), (5000, 300));
        let defaults = AdaptiveParams::new(0.1);
        assert_eq!((defaults.max_faces, defaults.step_faces), (DEFAULT_MAX_FACES, DEFAULT_STEP_FACES));
    }
}

#[cfg(test)]
mod grid_tests {
    use super::*;
    #[test]
    fn indices_agree_with_the_geometry_after_every_step() {
        use spacewarp::blend::Sweeper;
        use spacewarp::math::screw::AffineLog;
        use spacewarp::tool::{Field, Tool};
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.15)).unwrap();
        assert_eq!(am.check_indices(), Ok(()));
        let h = DVec3::new(0.0035, -0.636, 0.912).normalize();
        let field = Field::new(Tool::ball(h, 0.175).unwrap(), 0.35).unwrap();
        let f = Sweeper::new(field, AffineLog::translation(h * 0.48), None, false).unwrap();
        for k in 0..f.steps().len() {
            let stats = am.step(&f.steps()[k]);
            assert_eq!(am.check_indices(), Ok(()), "step {k}: {stats:?}");
        }
        // A twist in one step: long faces, splits, collapses and flips.
        let recipe = "[[deform]]\nkind = \"twist\"\naxis = \"y\"\nrange = [-1.0, 1.0]\nangle_deg = 180.0\n";
        let twist = spacewarp::recipe::Recipe::from_toml(recipe).unwrap().build().unwrap();
        let stats = am.step(&twist);
        assert!(stats.splits > 0 && stats.collapses > 0, "{stats:?}");
        assert_eq!(am.check_indices(), Ok(()), "{stats:?}");
    }

    /// A mirror of the slots that copies only what [`AdaptiveMesh::take_changes`]
    /// lists after each step equals the surface after every step (so a viewer
    /// that sends only those slots shows the surface), each slot is listed
    /// once, and a small tool's steps list a small part of the mesh.
    #[test]
    fn the_changes_a_step_lists_are_all_that_changed() {
        use spacewarp::blend::Sweeper;
        use spacewarp::math::screw::AffineLog;
        use spacewarp::tool::{Field, Tool};
        let sphere = crate::primitives::icosphere(1.0, 4);
        let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.06)).unwrap();
        assert!(am.take_changes().is_empty(), "a new surface lists nothing");
        let s = am.slots();
        let (mut pos, mut nrm, mut faces, mut alive) =
            (s.positions.to_vec(), s.normals.to_vec(), s.faces.to_vec(), s.face_alive.to_vec());
        let h = DVec3::new(0.3, -0.5, 0.8).normalize();
        let field = Field::new(Tool::ball(h, 0.05).unwrap(), 0.1).unwrap();
        let f = Sweeper::new(field, AffineLog::translation(h * 0.2), None, false).unwrap();
        let (mut listed, mut collapses) = (0, 0);
        for (k, step) in f.steps().iter().enumerate() {
            collapses += am.step(step).collapses;
            let changes = am.take_changes();
            let mut once = changes.vertices.clone();
            once.sort_unstable();
            once.dedup();
            assert_eq!(once.len(), changes.vertices.len(), "step {k}: a vertex listed twice");
            let s = am.slots();
            pos.resize(s.positions.len(), DVec3::NAN);
            nrm.resize(s.positions.len(), DVec3::NAN);
            faces.resize(s.faces.len(), [NONE; 3]);
            alive.resize(s.faces.len(), false);
            for &v in &changes.vertices {
                pos[v as usize] = s.positions[v as usize];
                nrm[v as usize] = s.normals[v as usize];
            }
            for &g in &changes.faces {
                faces[g as usize] = s.faces[g as usize];
                alive[g as usize] = s.face_alive[g as usize];
            }
            assert_eq!(alive, s.face_alive, "step {k}");
            for (g, t) in s.faces.iter().enumerate() {
                if s.face_alive[g] {
                    assert_eq!(faces[g], *t, "step {k}: face {g}");
                }
            }
            for (v, p) in s.positions.iter().enumerate() {
                if s.vertex_alive[v] {
                    assert_eq!((pos[v], nrm[v]), (*p, s.normals[v]), "step {k}: vertex {v}");
                }
            }
            listed += changes.vertices.len();
            let live = s.vertex_alive.iter().filter(|a| **a).count();
            assert_eq!(am.vertex_count(), live, "step {k}");
        }
        assert!(collapses > 0 && am.slots().positions.len() > sphere.vertex_count(), "the pull refines and decimates");
        // The tool's reach (0.15 about a path of 0.2) holds a few per cent of the vertices.
        let per_step = listed / f.steps().len();
        assert!(per_step * 10 < am.vertex_count(), "{per_step} vertices listed a step of {}", am.vertex_count());
    }

    /// The corners' twins, found by sorting, are those a map of the directed
    /// edges gives; a repeated or unmatched edge is refused.
    #[test]
    fn twins_are_the_reverse_edges() {
        let m = crate::primitives::icosphere(1.0, 3);
        let faces = m.faces();
        let twin = twins(faces, m.vertex_count()).unwrap();
        let mut of: FxHashMap<(u32, u32), u32> = FxHashMap::default();
        for (f, t) in faces.iter().enumerate() {
            for k in 0..3 {
                of.insert((t[k], t[(k + 1) % 3]), (3 * f + k) as u32);
            }
        }
        for (f, t) in faces.iter().enumerate() {
            for k in 0..3 {
                assert_eq!(twin[3 * f + k], of[&(t[(k + 1) % 3], t[k])]);
            }
        }
        let mut open = faces.to_vec();
        open.pop();
        assert!(twins(&open, m.vertex_count()).is_none(), "a hole");
        let mut twice = faces.to_vec();
        twice.push(faces[0]);
        assert!(twins(&twice, m.vertex_count()).is_none(), "a face twice");
    }

    /// A compacted surface is, field for field, the surface that its mesh
    /// makes ([`AdaptiveMesh::new`] of [`AdaptiveMesh::to_mesh`]), and a chain
    /// of gestures continued on the compacted surface gives, bit for bit,
    /// the meshes of a chain that makes a new surface for each gesture.
    #[test]
    fn a_compacted_surface_is_the_one_its_mesh_makes() {
        let state = |m: &AdaptiveMesh| {
            format!(
                "{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?} {} {} {}\n{}",
                m.pos,
                m.nrm,
                m.prev_pos,
                m.prev_nrm,
                m.vertex_alive,
                m.vertex_face,
                m.faces,
                m.face_alive,
                m.twin,
                m.dirty,
                m.live_faces,
                m.live_vertices,
                m.made,
                index::canonical(&m.grid, &m.boxes)
            )
        };
        let params = AdaptiveParams::new(0.15);
        let sphere = crate::primitives::icosphere(1.0, 3);
        let mut kept = AdaptiveMesh::new(&sphere, params).unwrap();
        let mut rebuilt = kept.clone();
        let gestures =
            [(0u8, 0.3, 0.5, 0.8, 0.4), (1, 0.31, 0.52, 0.79, 0.5), (2, -0.6, 0.1, 0.7, 0.3), (1, 0.9, 0.1, 0.1, 0.5)];
        let (mut collapses, mut splits) = (0, 0);
        for (g, &(kind, x, y, z, len)) in gestures.iter().enumerate() {
            let h = DVec3::new(x, y, z).normalize();
            let d = (h + DVec3::new(z, x, y) * 0.5).normalize() * len;
            let f = super::tests::gesture(kind, h, d, 0.35);
            let stats = kept.deform(f.as_ref());
            (collapses, splits) = (collapses + stats.collapses, splits + stats.splits);
            rebuilt.deform(f.as_ref());
            assert!(kept.stopped().is_none());
            let mesh = kept.to_mesh();
            let fresh = AdaptiveMesh::new(&mesh, params).unwrap();
            kept.compact();
            assert_eq!(state(&kept), state(&fresh), "gesture {g}");
            assert_eq!(kept.to_mesh().positions(), mesh.positions(), "gesture {g}");
            assert_eq!(kept.check_indices(), Ok(()));
            rebuilt = AdaptiveMesh::new(&rebuilt.to_mesh(), params).unwrap();
            let (a, b) = (kept.to_mesh(), rebuilt.to_mesh());
            assert!(
                a.positions() == b.positions() && a.faces() == b.faces() && a.normals() == b.normals(),
                "gesture {g}"
            );
        }
        assert!(collapses > 0 && splits > 0, "the gestures refine and decimate");
    }
}
