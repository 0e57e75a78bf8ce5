//! A session's gestures replayed frame by frame without a window: the
//! modeler's own code path (the session's drag, the adaptive surface, the
//! normals, the vertex buffer), timed for the benchmark; and scripted
//! sessions to benchmark and test with.

use crate::gesture::{Brush, FrameMotion, ToolKind};
use crate::session::{Session, SessionError};
use glam::DVec3;
use serde::Serialize;
use spacewarp::math::real::{cos, sin};
use spacewarp::recipe::{Recipe, Spec};
use std::path::Path;

/// Frame times of a replay, in milliseconds.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The session replayed.
    pub session: String,
    /// Frames timed (one per child of a gesture, one per other entry).
    pub frames: usize,
    /// Vertices at the start and at the end.
    pub vertices: [usize; 2],
    /// Median frame time.
    pub p50_ms: f64,
    /// 95th percentile.
    pub p95_ms: f64,
    /// Slowest frame.
    pub max_ms: f64,
    /// Pressing the button: the adaptive surface made from the mesh (median, max).
    pub press_ms: [f64; 2],
    /// Releasing it: the gesture recorded, the undo step computed (median, max).
    pub release_ms: [f64; 2],
    /// What a frame sends the GPU, in bytes (median, max): the display's
    /// written slots (vertices and triangles, [`crate::display::Dirty`]).
    pub upload_bytes: [f64; 2],
    /// The adaptive surface's work per frame (median over the frames):
    /// vertices moved, summed over the frame's steps, and edges split,
    /// collapsed or flipped.
    pub moved_per_frame: f64,
    /// Edges split, collapsed or flipped per frame (median).
    pub ops_per_frame: f64,
    /// A frame's time over its vertices moved plus its edge operations, in
    /// microseconds (median over the frames that did any): the cost of one
    /// such unit of work, the validity and collision tests included.
    pub us_per_unit: f64,
    /// The whole display's bytes at the end, to compare.
    pub display_bytes: usize,
    /// The undo history's memory per step, in bytes (mean).
    pub undo_bytes_per_step: usize,
    /// Threads the deformations ran on.
    pub threads: usize,
}

fn median_max(mut v: Vec<f64>) -> [f64; 2] {
    v.sort_by(f64::total_cmp);
    [percentile(&v, 0.5), v.last().copied().unwrap_or(0.0)]
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Replays a session file, frame by frame; `each` is called after every
/// gesture with the session (the command line autosaves there).
///
/// # Errors
/// The file is not a session, or an entry cannot be applied.
pub fn replay(path: &Path, mut each: impl FnMut(&Session)) -> Result<(Session, Report), SessionError> {
    let recipe = spacewarp_mesh::run::read_recipe(path).map_err(SessionError::File)?;
    let Some(start) = recipe.start.clone() else {
        return Err(SessionError::File(format!("{}: no [start] table: not a session", path.display())));
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut session = Session::new(start, dir, recipe.adaptive.clone())?;
    let first = session.mesh().vertex_count();
    let mut times = Vec::new();
    let (mut press, mut release) = (Vec::new(), Vec::new());
    let mut uploads = Vec::new();
    let (mut moved, mut edge_ops, mut per_unit) = (Vec::new(), Vec::new(), Vec::new());
    let _ = session.display_mut().take_dirty();
    for (i, spec) in recipe.deform.iter().enumerate() {
        match spec {
            Spec::Compose(c) => {
                let t0 = web_time::Instant::now();
                session.set_mask(&c.mask).map_err(|e| SessionError::Run(format!("deform[{i}]: {e}")))?;
                session.begin_entry(c.label.as_deref().unwrap_or("gesture"), c.edge_max)?;
                press.push(t0.elapsed().as_secs_f64() * 1e3);
                for child in &c.children {
                    let t0 = web_time::Instant::now();
                    session.frame(vec![child.clone()]).map_err(|e| SessionError::Run(format!("deform[{i}]: {e}")))?;
                    uploads.push(sent(&mut session));
                    let ms = t0.elapsed().as_secs_f64() * 1e3;
                    times.push(ms);
                    let st = session.frame_stats();
                    let ops = st.splits + st.collapses + st.flips;
                    moved.push(st.moved as f64);
                    edge_ops.push(ops as f64);
                    if st.moved + ops > 0 {
                        per_unit.push(ms * 1e3 / (st.moved + ops) as f64);
                    }
                }
                let t0 = web_time::Instant::now();
                session.end();
                release.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            other => {
                let t0 = web_time::Instant::now();
                let one = Recipe { deform: vec![other.clone()], ..Recipe::default() };
                session.apply_recipe(&one).map_err(|e| SessionError::Run(format!("deform[{i}]: {e}")))?;
                uploads.push(sent(&mut session));
                times.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        each(&session);
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let report = Report {
        session: path.display().to_string(),
        frames: times.len(),
        vertices: [first, session.mesh().vertex_count()],
        p50_ms: percentile(&sorted, 0.5),
        p95_ms: percentile(&sorted, 0.95),
        max_ms: sorted.last().copied().unwrap_or(0.0),
        press_ms: median_max(press),
        release_ms: median_max(release),
        upload_bytes: median_max(uploads),
        moved_per_frame: median_max(moved)[0],
        ops_per_frame: median_max(edge_ops)[0],
        us_per_unit: median_max(per_unit)[0],
        display_bytes: std::mem::size_of_val(session.display().vertices())
            + std::mem::size_of_val(session.display().triangles()),
        undo_bytes_per_step: session.history_bytes() / session.history().0.max(1),
        threads: rayon::current_num_threads(),
    };
    Ok((session, report))
}

/// What the display would send the GPU now (its written slots), in bytes.
fn sent(session: &mut Session) -> f64 {
    let d = session.display_mut().take_dirty();
    d.bytes(session.display()) as f64
}

/// A small deterministic generator (SplitMix64), so that scripted sessions
/// are the same on every machine.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// Seeded.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A unit vector, uniform on the sphere.
    pub fn direction(&mut self) -> DVec3 {
        let z = 2.0 * self.uniform() - 1.0;
        let a = std::f64::consts::TAU * self.uniform();
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * cos(a), r * sin(a), z)
    }
}

/// A scripted session on a unit icosphere at `level`: `gestures` drags of
/// `frames` frames each, with the tools in turn (only `pull` when
/// `pull_only`), the tool's influence covering about 5 % of the sphere.
///
/// # Errors
/// A gesture the library refuses (a bug).
pub fn scripted(
    level: u32,
    gestures: usize,
    frames: usize,
    pull_only: bool,
    seed: u64,
) -> Result<Session, SessionError> {
    scripted_on(Session::sphere(level, true)?, gestures, frames, pull_only, seed, 0.2)
}

/// [`scripted`] gestures on a given session's shape (a unit sphere of any
/// sampling), with a tool of `radius`: its influence reaches 2.25 times
/// that (for 0.2, the cap of (1 − cos 0.45)/2 ≈ 5 % of the sphere), and each
/// frame's motion is in proportion to it.
///
/// # Errors
/// A gesture the library refuses (a bug).
pub fn scripted_on(
    mut session: Session,
    gestures: usize,
    frames: usize,
    pull_only: bool,
    seed: u64,
    radius: f64,
) -> Result<Session, SessionError> {
    let mut rng = Rng::new(seed);
    let mut brush = Brush { radius, strength: 1.25, ..Brush::default() };
    let k = radius / 0.2;
    for g in 0..gestures {
        brush.kind = if pull_only { ToolKind::Pull } else { ToolKind::SWEEPERS[g % 4] };
        let dir = rng.direction();
        // The surface point in that direction (the shape is star-shaped about the origin for these small gestures).
        let center = session
            .mesh()
            .positions()
            .iter()
            .copied()
            .max_by(|a, b| a.normalize_or_zero().dot(dir).total_cmp(&b.normalize_or_zero().dot(dir)))
            .unwrap_or(dir);
        let tangent = dir.any_orthonormal_vector();
        session.begin(&brush, center)?;
        for _ in 0..frames {
            let motion = match brush.kind {
                ToolKind::Grab => FrameMotion::Translate((tangent * 0.6 + dir * 0.8) * (0.012 * k)),
                ToolKind::Pull => FrameMotion::Translate((dir * 0.012 + tangent * 0.006) * k),
                ToolKind::Rotate => FrameMotion::Rotate { axis: dir, angle_deg: 3.0 },
                ToolKind::Scale => FrameMotion::Scale(1.01),
                ToolKind::Inflate => FrameMotion::Inflate(0.02),
                ToolKind::Twister => FrameMotion::Rotate { axis: dir, angle_deg: 2.0 },
                ToolKind::Pins | ToolKind::Wires | ToolKind::Smooth | ToolKind::Mask => {
                    FrameMotion::Translate(dir * (0.01 * k))
                }
            };
            session.drag(&brush, motion)?;
        }
        session.end();
    }
    Ok(session)
}
