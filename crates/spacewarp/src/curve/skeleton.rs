//! Skeleton-driven dynamic deformation (survey §2.2.4; Capell, Green,
//! Curless, Duchamp and Popović 2002).
//!
//! An FFD lattice is laid over a skeleton: a regular grid of nodes (cubic
//! cells of side h) over a box holding the shape, the shape's points located
//! in it by trilinear coordinates. Nodes within `bind_radius` of a bone are
//! bound to it and follow its pose rigidly; the others obey linear elasticity
//! on the lattice cells (8-node hexahedral finite elements, Young's modulus E,
//! Poisson's ratio ν, 2×2×2 Gauss points), with lumped masses of density ρ and
//! Rayleigh damping C = α M + β K. As Capell et al. do with their per-bone
//! frames, each cell's stiffness is expressed in the frame of its nearest
//! bone — its elastic force is −R K_e (Rᵀ x_e − X_e) with R the bone's
//! rotation — so a posed skeleton moving every node rigidly with its bone
//! costs no energy, and the linear model stays valid under large rotations of
//! the bones.
//!
//! Time integration is backward Euler on the velocities,
//! (M + h C + h² K) v⁺ = M v + h f(x), x⁺ = x + h v⁺, with the bound nodes'
//! velocities prescribed by the poses; the system is solved by Jacobi
//! preconditioned conjugate gradients, matrix-free. Backward Euler is stable
//! at any time step (the documented default is 1/30 s with 4 substeps) and
//! dissipates energy; with damping, energy decays faster. A pose sequence in,
//! the lattice's nodes per frame out; the deformation of frame k maps the
//! rest shape to that frame, and as a [`Stepped`] deformation it is the
//! sequence of frame-to-frame maps (each inverting the previous frame's
//! lattice map by Newton's iteration), so an adaptive surface can follow the
//! animation frame by frame. The secondary motion (the flesh lagging and
//! jiggling after the bones) is what the dynamics adds to a purely kinematic
//! skinning, and [`SkeletonLattice::equilibrium`] gives the static pose the
//! motion settles to.

use crate::error::{finite, finite3};
use crate::handle::{samples, Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::screw::Affine;
use crate::{Aabb, Deformation, ParamError, Stepped};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The most lattice nodes.
pub const MAX_NODES: usize = 100_000;

/// The most node positions an [`Animation`] keeps, nodes × (frames + 1):
/// 2^24, 400 MB. Longer animations of large lattices are refused rather than
/// exhausting memory.
pub const MAX_KEPT_POSITIONS: usize = 1 << 24;

/// The most node substeps a simulation makes, nodes × frames × substeps:
/// 2^27. Each is a share of one conjugate-gradient solve: the 1 300 nodes of
/// `examples/recipes/skeleton.toml` take about 5 µs per node substep on one
/// core, so the bound is about ten minutes there.
pub const MAX_NODE_SUBSTEPS: usize = 1 << 27;

/// A bone of the rest skeleton: a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bone {
    /// The joint it starts at.
    pub head: DVec3,
    /// Where it ends.
    pub tail: DVec3,
}

/// The material of the lattice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Young's modulus E (> 0).
    pub young: f64,
    /// Poisson's ratio ν ∈ [0, 0.5).
    pub poisson: f64,
    /// Density ρ (> 0).
    pub density: f64,
    /// Mass-proportional damping α (≥ 0).
    pub mass_damping: f64,
    /// Stiffness-proportional damping β (≥ 0).
    pub stiffness_damping: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self { young: 500.0, poisson: 0.3, density: 1.0, mass_damping: 0.5, stiffness_damping: 0.01 }
    }
}

/// The lattice over a skeleton, with its bindings and element stiffness.
#[derive(Clone, Debug)]
pub struct SkeletonLattice {
    origin: DVec3,
    cell: f64,
    counts: [usize; 3],
    rest: Vec<DVec3>,
    bones: Vec<Bone>,
    /// The bone each node is bound to.
    bound: Vec<Option<usize>>,
    /// Per cell, its nodes and the bone whose frame its stiffness uses.
    cells: Vec<([usize; 8], usize)>,
    stiffness: Box<[[f64; 24]; 24]>,
    mass: Vec<f64>,
    material: Material,
}

/// The distance from p to the segment ab.
fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - p).length()
}

impl SkeletonLattice {
    /// The lattice of cubic cells of side `cell` covering `bounds`, over `bones`.
    ///
    /// # Errors
    /// Bad material values, a cell ≤ 0, too many nodes (`cell`), no bone or a
    /// degenerate one (`bones[i]`), no node bound to any bone (`bind_radius`).
    pub fn new(
        bones: &[Bone],
        bounds: Aabb,
        cell: f64,
        bind_radius: f64,
        material: Material,
    ) -> Result<Self, ParamError> {
        let cell = crate::error::positive("cell", cell)?;
        let bind = crate::error::positive("bind_radius", bind_radius)?;
        crate::error::positive("young", material.young)?;
        crate::error::positive("density", material.density)?;
        let nu = crate::error::finite("poisson", material.poisson)?;
        if !(0.0..0.5).contains(&nu) {
            return Err(ParamError::out_of_range("poisson", nu, "in [0, 0.5)"));
        }
        for (field, v) in [("mass_damping", material.mass_damping), ("stiffness_damping", material.stiffness_damping)] {
            if crate::error::finite(field, v)? < 0.0 {
                return Err(ParamError::out_of_range(field, v, "at least 0"));
            }
        }
        if bones.is_empty() {
            return Err(ParamError::invalid("bones", "a skeleton needs at least one bone"));
        }
        for (i, b) in bones.iter().enumerate() {
            crate::error::finite3(&format!("bones[{i}]"), b.head.to_array())?;
            crate::error::finite3(&format!("bones[{i}]"), b.tail.to_array())?;
            if b.head == b.tail {
                return Err(ParamError::invalid(&format!("bones[{i}]"), "head and tail coincide"));
            }
        }
        let size = bounds.size();
        if !size.is_finite() {
            return Err(ParamError::invalid("bounds", "must be finite"));
        }
        let cells_along = |l: f64| (((l / cell) - 1e-9).ceil() as usize).max(1);
        let counts = [cells_along(size.x) + 1, cells_along(size.y) + 1, cells_along(size.z) + 1];
        let total = counts[0].saturating_mul(counts[1]).saturating_mul(counts[2]);
        if total > MAX_NODES {
            return Err(ParamError::out_of_range(
                "cell",
                cell,
                format!("a cell giving at most {MAX_NODES} nodes ({total} here)"),
            ));
        }
        // Centre the grid on the box.
        let span = DVec3::new((counts[0] - 1) as f64, (counts[1] - 1) as f64, (counts[2] - 1) as f64) * cell;
        let origin = bounds.center() - span / 2.0;
        let index = |i: usize, j: usize, k: usize| (k * counts[1] + j) * counts[0] + i;
        let mut rest = vec![DVec3::ZERO; total];
        for k in 0..counts[2] {
            for j in 0..counts[1] {
                for i in 0..counts[0] {
                    rest[index(i, j, k)] = origin + DVec3::new(i as f64, j as f64, k as f64) * cell;
                }
            }
        }
        let nearest = |p: DVec3| {
            bones
                .iter()
                .enumerate()
                .map(|(b, bone)| (segment_distance(p, bone.head, bone.tail), b))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or((f64::INFINITY, 0), |e| e)
        };
        let bound: Vec<Option<usize>> = rest
            .iter()
            .map(|p| {
                let (d, b) = nearest(*p);
                (d <= bind).then_some(b)
            })
            .collect();
        if bound.iter().all(Option::is_none) {
            return Err(ParamError::invalid("bind_radius", "no lattice node lies this close to a bone"));
        }
        let mut cells = Vec::new();
        let mut mass = vec![0.0; total];
        let node_mass = material.density * cell * cell * cell / 8.0;
        for k in 0..counts[2] - 1 {
            for j in 0..counts[1] - 1 {
                for i in 0..counts[0] - 1 {
                    let nodes: [usize; 8] =
                        std::array::from_fn(|n| index(i + (n & 1), j + ((n >> 1) & 1), k + ((n >> 2) & 1)));
                    let centre = rest[nodes[0]] + DVec3::splat(cell / 2.0);
                    cells.push((nodes, nearest(centre).1));
                    for n in nodes {
                        mass[n] += node_mass;
                    }
                }
            }
        }
        Ok(Self {
            origin,
            cell,
            counts,
            rest,
            bones: bones.to_vec(),
            bound,
            cells,
            stiffness: crate::math::fem::cube_stiffness(cell, material.young, nu),
            mass,
            material,
        })
    }

    /// The nodes at rest.
    #[must_use]
    pub fn rest(&self) -> &[DVec3] {
        &self.rest
    }

    /// Whether node i is bound to a bone.
    #[must_use]
    pub fn is_bound(&self, i: usize) -> bool {
        self.bound.get(i).is_some_and(Option::is_some)
    }

    /// The bound nodes' positions under `pose` (one rigid map per bone); free nodes keep `x`.
    fn apply_pose(&self, pose: &[Affine], x: &mut [DVec3]) {
        for (i, b) in self.bound.iter().enumerate() {
            if let Some(b) = b {
                x[i] = pose[*b].apply(self.rest[i]);
            }
        }
    }

    /// y = K̃ v (the warped stiffness), per cell.
    fn stiffness_times(&self, pose: &[Affine], v: &[DVec3], y: &mut [DVec3]) {
        y.iter_mut().for_each(|e| *e = DVec3::ZERO);
        for (nodes, bone) in &self.cells {
            let r = pose[*bone].linear;
            let local: [DVec3; 8] = std::array::from_fn(|n| r.transpose() * v[nodes[n]]);
            for m in 0..8 {
                let mut f = DVec3::ZERO;
                for (n, l) in local.iter().enumerate() {
                    for a in 0..3 {
                        f[a] += (0..3).map(|b| self.stiffness[3 * m + a][3 * n + b] * l[b]).sum::<f64>();
                    }
                }
                y[nodes[m]] += r * f;
            }
        }
    }

    /// The elastic force f(x) = −Σ R K_e (Rᵀ x_e − X_e).
    fn force(&self, pose: &[Affine], x: &[DVec3], out: &mut [DVec3]) {
        out.iter_mut().for_each(|e| *e = DVec3::ZERO);
        for (nodes, bone) in &self.cells {
            let r = pose[*bone].linear;
            let local: [DVec3; 8] = std::array::from_fn(|n| r.transpose() * x[nodes[n]] - self.rest[nodes[n]]);
            for m in 0..8 {
                let mut f = DVec3::ZERO;
                for (n, l) in local.iter().enumerate() {
                    for a in 0..3 {
                        f[a] += (0..3).map(|b| self.stiffness[3 * m + a][3 * n + b] * l[b]).sum::<f64>();
                    }
                }
                out[nodes[m]] -= r * f;
            }
        }
    }

    /// Solves (a M + b K̃) v = rhs on the free nodes (bound ones keep `v`), by
    /// Jacobi-preconditioned conjugate gradients.
    fn solve(&self, pose: &[Affine], a: f64, b: f64, rhs: &[DVec3], v: &mut [DVec3]) {
        let n = self.rest.len();
        let free = |i: usize| self.bound[i].is_none();
        let apply = |x: &[DVec3], y: &mut [DVec3], tmp: &mut [DVec3]| {
            self.stiffness_times(pose, x, tmp);
            for i in 0..n {
                y[i] = x[i] * (a * self.mass[i]) + tmp[i] * b;
            }
        };
        // The diagonal, for the preconditioner: a m_i + b K̃_ii (K̃'s diagonal blocks, per axis).
        let mut diag = vec![DVec3::splat(0.0); n];
        for (nodes, bone) in &self.cells {
            let r = pose[*bone].linear;
            for (m, &node) in nodes.iter().enumerate() {
                let block = DMat3::from_cols_array_2d(&std::array::from_fn(|c| {
                    std::array::from_fn(|rr| self.stiffness[3 * m + rr][3 * m + c])
                }));
                let w = r * block * r.transpose();
                diag[node] += DVec3::new(w.x_axis.x, w.y_axis.y, w.z_axis.z);
            }
        }
        for (d, m) in diag.iter_mut().zip(&self.mass) {
            *d = DVec3::splat(a * m) + *d * b;
        }
        let mut tmp = vec![DVec3::ZERO; n];
        let apply = |x: &[DVec3], y: &mut [DVec3]| apply(x, y, &mut tmp);
        crate::math::fem::conjugate_gradients(apply, &diag, free, rhs, v);
    }

    /// The static equilibrium under `pose`: the free nodes where the elastic forces vanish.
    ///
    /// # Errors
    /// A pose with another number of maps than bones (`pose`).
    pub fn equilibrium(&self, pose: &[Affine]) -> Result<Vec<DVec3>, ParamError> {
        self.check_pose(pose, "pose")?;
        // K̃ x = Σ R K_e X_e with the bound nodes fixed: solve K̃ δ = f(x₀) from x₀ = posed bound nodes, free at rest.
        let mut x = self.rest.clone();
        self.apply_pose(pose, &mut x);
        let mut f = vec![DVec3::ZERO; x.len()];
        self.force(pose, &x, &mut f);
        let mut delta = vec![DVec3::ZERO; x.len()];
        self.solve(pose, 0.0, 1.0, &f, &mut delta);
        for (xi, d) in x.iter_mut().zip(&delta) {
            *xi += *d;
        }
        Ok(x)
    }

    fn check_pose(&self, pose: &[Affine], field: &str) -> Result<(), ParamError> {
        if pose.len() != self.bones.len() {
            return Err(ParamError::invalid(field, format!("{} bone maps for {} bones", pose.len(), self.bones.len())));
        }
        for (i, m) in pose.iter().enumerate() {
            if !crate::math::rotation::is_rotation(m.linear, 1e-9) || !m.translation.is_finite() {
                return Err(ParamError::invalid(
                    &format!("{field}[{i}]"),
                    "a bone moves rigidly: a rotation and a finite translation",
                ));
            }
        }
        Ok(())
    }

    /// Simulates the poses, one per frame of duration `dt` split into
    /// `substeps`, from rest; the bound nodes move linearly between poses.
    ///
    /// # Errors
    /// dt ≤ 0 (`time_step`), no substep (`substeps`), a bad pose (`poses[k]…`),
    /// more frames than [`MAX_KEPT_POSITIONS`] allows for this lattice
    /// (`frame`), or more work than [`MAX_NODE_SUBSTEPS`] (`substeps`): both
    /// are checked before any work is done.
    pub fn simulate(self, poses: &[Vec<Affine>], dt: f64, substeps: usize) -> Result<Animation, ParamError> {
        let dt = crate::error::positive("time_step", dt)?;
        if substeps == 0 {
            return Err(ParamError::out_of_range("substeps", 0.0, "at least 1"));
        }
        let (nodes, frames) = (self.rest.len(), poses.len());
        if nodes.saturating_mul(frames + 1) > MAX_KEPT_POSITIONS {
            return Err(ParamError::out_of_range(
                "frame",
                frames as f64,
                format!(
                    "at most {} frames for a lattice of {nodes} nodes (an animation keeps at most \
                     {MAX_KEPT_POSITIONS} node positions: use a larger cell or fewer frames)",
                    MAX_KEPT_POSITIONS / nodes.max(1) - 1
                ),
            ));
        }
        if nodes.saturating_mul(frames).saturating_mul(substeps) > MAX_NODE_SUBSTEPS {
            return Err(ParamError::out_of_range(
                "substeps",
                substeps as f64,
                format!(
                    "at most {} substeps for {frames} frames of {nodes} nodes (a simulation makes at most \
                     {MAX_NODE_SUBSTEPS} node substeps: use fewer substeps or frames, or a larger cell)",
                    MAX_NODE_SUBSTEPS / nodes.saturating_mul(frames).max(1)
                ),
            ));
        }
        for (k, p) in poses.iter().enumerate() {
            self.check_pose(p, &format!("poses[{k}]"))?;
        }
        let n = self.rest.len();
        let h = dt / substeps as f64;
        let (alpha, beta) = (self.material.mass_damping, self.material.stiffness_damping);
        let mut x = self.rest.clone();
        let mut v = vec![DVec3::ZERO; n];
        let mut frames = vec![x.clone()];
        let mut energies = vec![0.0];
        let rest_pose = vec![Affine::IDENTITY; self.bones.len()];
        let mut previous = rest_pose;
        let mut f = vec![DVec3::ZERO; n];
        for pose in poses {
            for s in 1..=substeps {
                // The bones' maps interpolated between poses by the screw between them (a half turn jumps halfway).
                let w = s as f64 / substeps as f64;
                let now: Vec<Affine> = previous
                    .iter()
                    .zip(pose)
                    .map(|(a, b)| a.screw_toward(b, w).unwrap_or(if w < 0.5 { *a } else { *b }))
                    .collect();
                let mut target = x.clone();
                self.apply_pose(&now, &mut target);
                for i in 0..n {
                    if self.bound[i].is_some() {
                        v[i] = (target[i] - x[i]) / h;
                    }
                }
                // (M + hC + h²K) v⁺ = M v + h f(x), C = αM + βK.
                self.force(&now, &x, &mut f);
                let rhs: Vec<DVec3> = (0..n).map(|i| v[i] * self.mass[i] + f[i] * h).collect();
                self.solve(&now, 1.0 + h * alpha, h * beta + h * h, &rhs, &mut v);
                for i in 0..n {
                    x[i] = if self.bound[i].is_some() { target[i] } else { x[i] + v[i] * h };
                }
            }
            // Energy: kinetic plus elastic.
            self.force(pose, &x, &mut f);
            let kinetic: f64 = (0..n).map(|i| 0.5 * self.mass[i] * v[i].length_squared()).sum();
            let elastic = self.elastic_energy(pose, &x);
            energies.push(kinetic + elastic);
            frames.push(x.clone());
            previous.clone_from(pose);
        }
        Ok(Animation { lattice: Arc::new(self), frames, energies })
    }

    /// ½ Σ (Rᵀ x_e − X_e)ᵀ K_e (Rᵀ x_e − X_e).
    #[must_use]
    pub fn elastic_energy(&self, pose: &[Affine], x: &[DVec3]) -> f64 {
        self.cells
            .iter()
            .map(|(nodes, bone)| {
                let r = pose[*bone].linear;
                let local: [DVec3; 8] = std::array::from_fn(|n| r.transpose() * x[nodes[n]] - self.rest[nodes[n]]);
                let mut e = 0.0;
                for (m, lm) in local.iter().enumerate() {
                    for (n, l) in local.iter().enumerate() {
                        for a in 0..3 {
                            for b in 0..3 {
                                e += lm[a] * self.stiffness[3 * m + a][3 * n + b] * l[b];
                            }
                        }
                    }
                }
                0.5 * e
            })
            .sum()
    }

    /// The trilinear map of the lattice with nodes `x`, at a rest point p
    /// (cells extended beyond the lattice), and its Jacobian.
    fn map(&self, x: &[DVec3], p: DVec3) -> (DVec3, DMat3) {
        let s = (p - self.origin) / self.cell;
        let cell_of = |v: f64, n: usize| (v.floor().max(0.0) as usize).min(n - 2);
        let (i, j, k) = (cell_of(s.x, self.counts[0]), cell_of(s.y, self.counts[1]), cell_of(s.z, self.counts[2]));
        let (u, v, w) = (s.x - i as f64, s.y - j as f64, s.z - k as f64);
        let index = |a: usize, b: usize, c: usize| ((k + c) * self.counts[1] + (j + b)) * self.counts[0] + (i + a);
        let mut q = DVec3::ZERO;
        let mut jac = DMat3::ZERO;
        for n in 0..8 {
            let (a, b, c) = (n & 1, (n >> 1) & 1, (n >> 2) & 1);
            let fa = if a == 1 { u } else { 1.0 - u };
            let fb = if b == 1 { v } else { 1.0 - v };
            let fc = if c == 1 { w } else { 1.0 - w };
            let sa = if a == 1 { 1.0 } else { -1.0 };
            let sb = if b == 1 { 1.0 } else { -1.0 };
            let sc = if c == 1 { 1.0 } else { -1.0 };
            let node = x[index(a, b, c)];
            q += node * (fa * fb * fc);
            jac += DMat3::from_cols(node * (sa * fb * fc), node * (fa * sb * fc), node * (fa * fb * sc))
                * (1.0 / self.cell);
        }
        (q, jac)
    }
}

/// A simulated pose sequence: the lattice's nodes at rest and after every frame.
#[derive(Clone, Debug)]
pub struct Animation {
    lattice: Arc<SkeletonLattice>,
    frames: Vec<Vec<DVec3>>,
    energies: Vec<f64>,
}

impl Animation {
    /// The number of frames after the rest one.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.frames.len() - 1
    }

    /// The nodes after frame k (0: rest).
    #[must_use]
    pub fn nodes(&self, k: usize) -> Option<&[DVec3]> {
        self.frames.get(k).map(Vec::as_slice)
    }

    /// Kinetic plus elastic energy after each frame (0: rest).
    #[must_use]
    pub fn energies(&self) -> &[f64] {
        &self.energies
    }

    /// The lattice.
    #[must_use]
    pub fn lattice(&self) -> &SkeletonLattice {
        &self.lattice
    }

    /// The deformation from rest to frame k, as the sequence of frame-to-frame steps.
    ///
    /// # Errors
    /// k beyond the last frame (`frame`).
    pub fn deformation(&self, k: usize) -> Result<SkeletonFrames, ParamError> {
        if k >= self.frames.len() {
            return Err(ParamError::out_of_range("frame", k as f64, format!("0 to {}", self.frames.len() - 1)));
        }
        let steps = (1..=k)
            .map(|j| FrameStep {
                lattice: Arc::clone(&self.lattice),
                posed_cells: posed_cells(&self.lattice, &self.frames[j - 1]),
                from: Arc::new(self.frames[j - 1].clone()),
                to: Arc::new(self.frames[j].clone()),
            })
            .collect();
        Ok(SkeletonFrames { lattice: Arc::clone(&self.lattice), nodes: self.frames[k].clone(), steps })
    }
}

/// Rest → frame k.
#[derive(Clone, Debug)]
pub struct SkeletonFrames {
    lattice: Arc<SkeletonLattice>,
    nodes: Vec<DVec3>,
    steps: Vec<FrameStep>,
}

/// Frame j − 1 → frame j: the lattice map of frame j after the inverse of frame j − 1's.
///
/// The steps compose to [`SkeletonFrames`]'s direct map wherever frame j − 1's
/// map is one-to-one. Where it is not — the trilinear extrapolation outside
/// the lattice can fold under a large swing — the rest point found may be
/// another of q's preimages: with the example recipe at frame 13, 15 of 1 920
/// sampled points outside the lattice (none of 1 080 inside) end elsewhere
/// than the direct map sends them.
#[derive(Clone, Debug)]
struct FrameStep {
    lattice: Arc<SkeletonLattice>,
    /// Each cell's box and centre in frame j − 1, with its rest centre.
    posed_cells: Vec<PosedCell>,
    from: Arc<Vec<DVec3>>,
    to: Arc<Vec<DVec3>>,
}

impl Deformation for SkeletonFrames {
    fn apply(&self, p: DVec3) -> DVec3 {
        self.lattice.map(&self.nodes, p).0
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        self.lattice.map(&self.nodes, p).1
    }

    fn as_stepped(&self) -> Option<&dyn Stepped> {
        Some(self)
    }
}

impl Stepped for SkeletonFrames {
    fn step_count(&self) -> usize {
        self.steps.len()
    }

    fn step(&self, k: usize) -> Option<&dyn Deformation> {
        self.steps.get(k).map(|s| s as &dyn Deformation)
    }
}

/// A lattice cell in a pose: the box and centre of its nodes there, and its centre at rest.
#[derive(Clone, Copy, Debug)]
struct PosedCell {
    lo: DVec3,
    hi: DVec3,
    centre: DVec3,
    rest: DVec3,
}

/// Every cell of `lattice` with its nodes at `nodes`.
fn posed_cells(lattice: &SkeletonLattice, nodes: &[DVec3]) -> Vec<PosedCell> {
    let [nx, ny, nz] = lattice.counts;
    let node = |i: usize, j: usize, k: usize| nodes[(k * ny + j) * nx + i];
    let mut cells = Vec::with_capacity((nx - 1) * (ny - 1) * (nz - 1));
    for k in 0..nz - 1 {
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let corners = (0..8).map(|n| node(i + (n & 1), j + ((n >> 1) & 1), k + ((n >> 2) & 1)));
                let (lo, hi, sum) = corners
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY, DVec3::ZERO), |(lo, hi, sum), c| {
                        (lo.min(c), hi.max(c), sum + c)
                    });
                let rest = lattice.origin + (DVec3::new(i as f64, j as f64, k as f64) + 0.5) * lattice.cell;
                cells.push(PosedCell { lo, hi, centre: sum / 8.0, rest });
            }
        }
    }
    cells
}

impl FrameStep {
    /// The rest point s with `self.from`'s map X(s) = q: Newton from q, and
    /// where that does not converge (a start across cells of a large swing
    /// can stall where |X(s) − q| has a local minimum), Newton from the rest
    /// centre of each cell whose posed box holds q, the nearest posed centre
    /// first, then from the 8 cells whose posed centres are nearest. `None`
    /// where no start converges.
    fn rest_point(&self, q: DVec3) -> Option<DVec3> {
        let l = &self.lattice;
        let span = DVec3::new((l.counts[0] - 1) as f64, (l.counts[1] - 1) as f64, (l.counts[2] - 1) as f64) * l.cell;
        let margin = DVec3::splat(span.max_element());
        let tol = 1e-12 * (1.0 + q.length());
        let solve = |start: DVec3| {
            let (rest, residual) = crate::math::solve::newton3(
                |s| l.map(&self.from, s),
                q,
                start,
                l.origin - margin,
                l.origin + span + margin,
                tol,
                60,
            );
            (residual <= 1e-8 * (1.0 + q.length())).then_some(rest)
        };
        if let Some(rest) = solve(q) {
            return Some(rest);
        }
        // The cells that hold q, nearest first, then the 8 nearest of the
        // others (q outside the posed lattice, in its extrapolation).
        let by_distance = |a: &(f64, DVec3), b: &(f64, DVec3)| a.0.total_cmp(&b.0);
        // (squared distance to the posed centre, rest centre)
        let mut holding: Vec<(f64, DVec3)> = Vec::new();
        let mut others: Vec<(f64, DVec3)> = Vec::new();
        for c in &self.posed_cells {
            let start = ((c.centre - q).length_squared(), c.rest);
            if c.lo.cmple(q).all() && q.cmple(c.hi).all() {
                holding.push(start);
            } else {
                others.push(start);
            }
        }
        holding.sort_by(by_distance);
        if others.len() > 8 {
            others.select_nth_unstable_by(7, by_distance);
            others.truncate(8);
        }
        others.sort_by(by_distance);
        holding.into_iter().chain(others).find_map(|(_, start)| solve(start))
    }
}

impl Deformation for FrameStep {
    /// NaN where no rest point maps to q under the frame before (q outside
    /// the posed lattice and its extrapolation).
    fn apply(&self, q: DVec3) -> DVec3 {
        match self.rest_point(q) {
            Some(rest) => self.lattice.map(&self.to, rest).0,
            None => DVec3::NAN,
        }
    }
}

/// A bone of a skeleton recipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BoneSpec {
    /// The joint it turns about.
    pub head: [f64; 3],
    /// Its end.
    pub tail: [f64; 3],
    /// The bone it hangs from (an earlier one), which carries it along.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<usize>,
}

/// A key pose: every bone's rotation about its head, relative to its parent, reached at `frame`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KeyPoseSpec {
    /// The frame (≥ 1) at which the pose is reached; frame 0 is the rest pose.
    pub frame: usize,
    /// Per bone `[ax, ay, az, angle_deg]`: the rotation about the axis through its head.
    pub rotations: Vec<[f64; 4]>,
}

fn default_time_step() -> f64 {
    1.0 / 30.0
}

fn default_substeps() -> usize {
    4
}

/// Parameters of `kind = "skeleton"` (survey §2.2.4; Capell et al. 2002).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SkeletonDrivenSpec {
    /// The rest skeleton.
    pub bones: Vec<BoneSpec>,
    /// `[[x0, y0, z0], [x1, y1, z1]]`: the box the lattice covers (the shape must lie in it).
    pub bounds: [[f64; 3]; 2],
    /// The side of the lattice's cubic cells.
    pub cell: f64,
    /// Lattice nodes this close to a bone follow it rigidly.
    pub bind_radius: f64,
    /// Young's modulus (default 500).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub young: Option<f64>,
    /// Poisson's ratio (default 0.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poisson: Option<f64>,
    /// Density (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// Mass-proportional damping α (default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_damping: Option<f64>,
    /// Stiffness-proportional damping β (default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_damping: Option<f64>,
    /// Key poses, in increasing frames; bones' angles are interpolated linearly between them and held after the last.
    pub keys: Vec<KeyPoseSpec>,
    /// The frame the recipe produces (default: the last key's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<usize>,
    /// Seconds per frame (default 1/30).
    #[serde(default = "default_time_step")]
    pub time_step: f64,
    /// Implicit Euler steps per frame (default 4).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
}

impl SkeletonDrivenSpec {
    /// Simulates up to the frame and returns its deformation (stepped by frames).
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::curve::skeleton::SkeletonFrames, ParamError> {
        use crate::curve::skeleton::{Bone, Material, SkeletonLattice};
        use crate::math::screw::Affine;
        let bones: Vec<Bone> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let at = format!("bones[{i}]");
                if b.parent.is_some_and(|p| p >= i) {
                    return Err(ParamError::invalid(&format!("{at}.parent"), "must name an earlier bone"));
                }
                Ok(Bone {
                    head: finite3(&format!("{at}.head"), b.head)?,
                    tail: finite3(&format!("{at}.tail"), b.tail)?,
                })
            })
            .collect::<Result<_, _>>()?;
        let d = Material::default();
        let material = Material {
            young: self.young.unwrap_or(d.young),
            poisson: self.poisson.unwrap_or(d.poisson),
            density: self.density.unwrap_or(d.density),
            mass_damping: self.mass_damping.unwrap_or(d.mass_damping),
            stiffness_damping: self.stiffness_damping.unwrap_or(d.stiffness_damping),
        };
        let (lo, hi) = (finite3("bounds[0]", self.bounds[0])?, finite3("bounds[1]", self.bounds[1])?);
        if !(lo.cmplt(hi).all()) {
            return Err(ParamError::invalid("bounds", "the first corner must be below the second along every axis"));
        }
        let lattice = SkeletonLattice::new(&bones, crate::Aabb::new(lo, hi), self.cell, self.bind_radius, material)?;
        // Key angles per bone: (axis, radians) at each key frame, the rest at frame 0.
        let mut last_frame = 0;
        let mut keys: Vec<(usize, Vec<(DVec3, f64)>)> = vec![(0, vec![(DVec3::Z, 0.0); bones.len()])];
        for (k, key) in self.keys.iter().enumerate() {
            let at = format!("keys[{k}]");
            if key.frame <= last_frame {
                return Err(ParamError::invalid(&format!("{at}.frame"), "key frames must increase, from 1"));
            }
            if key.rotations.len() != bones.len() {
                return Err(ParamError::invalid(
                    &format!("{at}.rotations"),
                    format!("{} rotations for {} bones", key.rotations.len(), bones.len()),
                ));
            }
            let rot = key
                .rotations
                .iter()
                .enumerate()
                .map(|(b, r)| {
                    let field = format!("{at}.rotations[{b}]");
                    let angle = finite(&field, r[3])?.to_radians();
                    let axis =
                        if angle == 0.0 { DVec3::Z } else { crate::error::direction(&field, [r[0], r[1], r[2]])? };
                    Ok((axis, angle))
                })
                .collect::<Result<Vec<_>, ParamError>>()?;
            last_frame = key.frame;
            keys.push((key.frame, rot));
        }
        let frame = self.frame.unwrap_or(last_frame);
        if frame > 10_000 {
            return Err(ParamError::out_of_range("frame", frame as f64, "at most 10000"));
        }
        // Forward kinematics: a bone's world map is its parent's after its own rotation about its head.
        let pose_at = |f: usize| -> Vec<Affine> {
            let k = keys.iter().rposition(|k| k.0 <= f).unwrap_or(0);
            let local: Vec<(DVec3, f64)> = match keys.get(k + 1) {
                Some(next) => {
                    let w = (f - keys[k].0) as f64 / (next.0 - keys[k].0) as f64;
                    // Linear in angle about the next key's axis when the axes agree; else the next key's axis.
                    keys[k]
                        .1
                        .iter()
                        .zip(&next.1)
                        .map(|(a, b)| (b.0, a.1 * (1.0 - w) * a.0.dot(b.0) + b.1 * w))
                        .collect()
                }
                None => keys[k].1.clone(),
            };
            let mut world: Vec<Affine> = Vec::with_capacity(bones.len());
            for (i, b) in bones.iter().enumerate() {
                let r = crate::math::rotation::about_axis(local[i].0, local[i].1);
                let own = Affine { linear: r, translation: b.head - r * b.head };
                let m = match self.bones[i].parent {
                    Some(p) => world[p].then_after(&own),
                    None => own,
                };
                world.push(m);
            }
            world
        };
        let poses: Vec<Vec<Affine>> = (1..=frame).map(pose_at).collect();
        let anim = lattice.simulate(&poses, self.time_step, self.substeps)?;
        anim.deformation(frame)
    }
}

impl KindSpec for SkeletonDrivenSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        // The rest bones, then the bones carried by the frame's deformation (their nodes follow them).
        let bones: Vec<[DVec3; 2]> =
            self.bones.iter().map(|b| [DVec3::from_array(b.head), DVec3::from_array(b.tail)]).collect();
        let mut h = vec![Handle::new(Role::Reference, Shape::Segments(bones.clone()), "bones")];
        if let Ok(d) = self.technique() {
            for (i, [a, b]) in bones.iter().enumerate() {
                let pts = samples(16, |t| d.apply(*a + (*b - *a) * t));
                h.push(Handle::new(Role::Deformed, Shape::Polyline(pts), format!("bones[{i}]")));
            }
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::about_axis;

    /// A two-bone arm along z: upper arm [0, 1], forearm [1, 2], in a lattice around it.
    fn arm() -> SkeletonLattice {
        let bones = [Bone { head: DVec3::ZERO, tail: DVec3::Z }, Bone { head: DVec3::Z, tail: DVec3::Z * 2.0 }];
        let bounds = Aabb::new(DVec3::new(-0.4, -0.4, -0.2), DVec3::new(0.4, 0.4, 2.2));
        SkeletonLattice::new(&bones, bounds, 0.2, 0.12, Material::default()).unwrap()
    }

    /// The forearm bent by `angle` about the elbow (e_y through (0, 0, 1)).
    fn bent(angle: f64) -> Vec<Affine> {
        let r = about_axis(DVec3::Y, angle);
        let elbow = DVec3::Z;
        vec![Affine::IDENTITY, Affine { linear: r, translation: elbow - r * elbow }]
    }

    #[test]
    fn the_stiffness_has_the_rigid_motions_as_its_kernel() {
        let k = crate::math::fem::cube_stiffness(0.3, 100.0, 0.25);
        // Translations and infinitesimal rotations of the cube's nodes cost nothing.
        let nodes: Vec<DVec3> =
            (0..8).map(|n| DVec3::new((n & 1) as f64, ((n >> 1) & 1) as f64, ((n >> 2) & 1) as f64) * 0.3).collect();
        let motions: Vec<Vec<DVec3>> = vec![
            vec![DVec3::X; 8],
            vec![DVec3::new(0.2, -0.5, 1.0); 8],
            nodes.iter().map(|p| DVec3::new(0.3, -0.2, 0.5).cross(*p)).collect(),
        ];
        for u in motions {
            for m in 0..24 {
                let f: f64 = (0..24).map(|c| k[m][c] * u[c / 3][c % 3]).sum();
                assert!(f.abs() < 1e-9, "{f}");
            }
        }
        // Symmetric, and a stretch costs energy.
        for a in 0..24 {
            for b in 0..24 {
                assert!((k[a][b] - k[b][a]).abs() < 1e-9);
            }
        }
        let stretch: Vec<DVec3> = nodes.iter().map(|p| DVec3::new(p.x, 0.0, 0.0)).collect();
        let e: f64 = (0..24)
            .flat_map(|a| (0..24).map(move |b| (a, b)))
            .map(|(a, b)| stretch[a / 3][a % 3] * k[a][b] * stretch[b / 3][b % 3])
            .sum();
        assert!(e > 0.0);
    }

    #[test]
    fn at_rest_the_deformation_is_the_identity() {
        let lattice = arm();
        let rest = vec![Affine::IDENTITY; 2];
        let anim = lattice.simulate(&[rest.clone(), rest], 1.0 / 30.0, 4).unwrap();
        let f = anim.deformation(2).unwrap();
        for p in crate::testing::cloud(500, DVec3::new(0.0, 0.0, 1.0), 0.5) {
            assert!((f.apply(p) - p).length() < 1e-12);
        }
        assert!(anim.energies().iter().all(|e| e.abs() < 1e-20));
    }

    #[test]
    fn a_held_pose_settles_to_its_static_equilibrium_with_decaying_energy() {
        let lattice = arm();
        let pose = bent(0.8);
        let target = lattice.equilibrium(&pose).unwrap();
        // The equilibrium: no force on the free nodes.
        let mut f = vec![DVec3::ZERO; target.len()];
        lattice.force(&pose, &target, &mut f);
        let scale = lattice.material.young * lattice.cell;
        for (i, fi) in f.iter().enumerate() {
            if !lattice.is_bound(i) {
                assert!(fi.length() < 1e-8 * scale, "node {i}: {fi:?}");
            }
        }
        // Snap into the pose, then hold it for 6 s at 30 frames per second.
        let poses = vec![pose.clone(); 180];
        let anim = lattice.clone().simulate(&poses, 1.0 / 30.0, 4).unwrap();
        let last = anim.nodes(180).unwrap();
        let worst = last.iter().zip(&target).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
        assert!(worst < 1e-4, "{worst}");
        // Energy relative to the equilibrium's never grows once the pose is held.
        let base = lattice.elastic_energy(&pose, &target);
        let e: Vec<f64> = anim.energies()[1..].iter().map(|e| e - base).collect();
        for w in e.windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-9) + 1e-12, "{} then {}", w[0], w[1]);
        }
        assert!(e[e.len() - 1] < 1e-3 * e[0]);
    }

    #[test]
    fn the_flesh_lags_and_jiggles_behind_the_bones() {
        // Bend the elbow over a third of a second, then hold: the forearm's free nodes overshoot the equilibrium.
        let lattice = SkeletonLattice::new(
            &[Bone { head: DVec3::ZERO, tail: DVec3::Z }, Bone { head: DVec3::Z, tail: DVec3::Z * 2.0 }],
            Aabb::new(DVec3::new(-0.4, -0.4, -0.2), DVec3::new(0.4, 0.4, 2.2)),
            0.2,
            0.12,
            Material { mass_damping: 0.0, stiffness_damping: 0.0, young: 60.0, ..Material::default() },
        )
        .unwrap();
        let mut poses: Vec<Vec<Affine>> = (1..=10).map(|k| bent(0.8 * f64::from(k) / 10.0)).collect();
        poses.extend(std::iter::repeat_n(bent(0.8), 60));
        let target = lattice.equilibrium(&bent(0.8)).unwrap();
        let anim = lattice.clone().simulate(&poses, 1.0 / 30.0, 2).unwrap();
        // A free node at the forearm's outside: its offset from the equilibrium changes sign (an overshoot).
        let node = (0..target.len())
            .filter(|&i| !lattice.is_bound(i) && lattice.rest()[i].z > 1.6)
            .max_by(|&a, &b| lattice.rest()[a].x.total_cmp(&lattice.rest()[b].x))
            .unwrap();
        let dir = (target[node] - lattice.rest()[node]).normalize();
        let offsets: Vec<f64> = (10..=70).map(|k| (anim.nodes(k).unwrap()[node] - target[node]).dot(dir)).collect();
        assert!(offsets.iter().any(|o| *o > 1e-3) && offsets.iter().any(|o| *o < -1e-3), "{offsets:?}");
    }

    #[test]
    fn frame_steps_compose_to_the_frame_map() {
        let lattice = arm();
        let poses: Vec<Vec<Affine>> = (1..=4).map(|k| bent(0.2 * f64::from(k))).collect();
        let anim = lattice.simulate(&poses, 1.0 / 30.0, 2).unwrap();
        let f = anim.deformation(4).unwrap();
        let stepped = f.as_stepped().unwrap();
        assert_eq!(stepped.step_count(), 4);
        for p in crate::testing::cloud(200, DVec3::new(0.0, 0.0, 1.0), 0.3) {
            let mut q = p;
            for k in 0..4 {
                q = stepped.step(k).unwrap().apply(q);
            }
            assert!((q - f.apply(p)).length() < 1e-9, "{p:?}");
        }
        // Inside a cell (the trilinear map is only C0 across cells).
        crate::testing::check_jacobian(&f, DVec3::new(0.05, 0.1, 1.29), 1e-6).unwrap();
    }

    #[test]
    fn frame_steps_of_a_large_swing_find_their_rest_points() {
        // The example's upper bone swings 70° over 10 frames: from the
        // current position, Newton stalled for points near the lattice's top
        // (the step gave NaN, and the adaptive surface then split without
        // end). Up to frame 5 the lattice does not fold, so the steps must
        // compose to the frame map everywhere in it.
        let text = include_str!("../../../../examples/recipes/skeleton.toml").replace("frame = 13", "frame = 5");
        let f = crate::recipe::Recipe::from_toml(&text).unwrap().build().unwrap();
        let stepped = f.as_stepped().unwrap();
        let frames = stepped.step(0).unwrap().as_stepped().unwrap();
        assert_eq!(frames.step_count(), 5);
        let mut points = crate::testing::cloud(400, DVec3::ZERO, 1.0);
        points.retain(|p| p.x.abs() < 0.55 && p.y.abs() < 0.55);
        points.push(DVec3::new(0.0, 0.0, 0.99));
        for p in points {
            let mut q = p;
            for k in 0..5 {
                q = frames.step(k).unwrap().apply(q);
            }
            assert!((q - f.apply(p)).length() < 1e-9, "{p:?}: {q:?} against {:?}", f.apply(p));
        }
    }

    #[test]
    fn bad_skeletons_are_refused() {
        let b = [Bone { head: DVec3::ZERO, tail: DVec3::Z }];
        let bounds = Aabb::new(DVec3::splat(-0.5), DVec3::splat(1.5));
        let m = Material::default();
        assert_eq!(SkeletonLattice::new(&[], bounds, 0.2, 0.1, m).unwrap_err().field(), "bones");
        assert_eq!(SkeletonLattice::new(&b, bounds, 0.0, 0.1, m).unwrap_err().field(), "cell");
        assert_eq!(SkeletonLattice::new(&b, bounds, 1e-3, 0.1, m).unwrap_err().field(), "cell");
        assert_eq!(
            SkeletonLattice::new(&b, bounds, 0.2, 0.1, Material { poisson: 0.5, ..m }).unwrap_err().field(),
            "poisson"
        );
        let far = [Bone { head: DVec3::splat(10.0), tail: DVec3::splat(11.0) }];
        assert_eq!(SkeletonLattice::new(&far, bounds, 0.2, 0.1, m).unwrap_err().field(), "bind_radius");
        let l = SkeletonLattice::new(&b, bounds, 0.25, 0.1, m).unwrap();
        assert_eq!(l.clone().simulate(&[vec![]], 0.1, 1).unwrap_err().field(), "poses[0]");
        assert_eq!(l.clone().simulate(&[], 0.0, 1).unwrap_err().field(), "time_step");
        // Work and memory bounds, checked before any step.
        let rest = vec![Affine::IDENTITY];
        assert_eq!(l.clone().simulate(&[rest.clone(), rest.clone()], 0.1, usize::MAX).unwrap_err().field(), "substeps");
        let long = vec![rest; MAX_KEPT_POSITIONS / l.rest().len()];
        assert_eq!(l.clone().simulate(&long, 0.1, 1).unwrap_err().field(), "frame");
        let squash = vec![Affine { linear: DMat3::from_diagonal(DVec3::splat(2.0)), translation: DVec3::ZERO }];
        assert_eq!(l.simulate(&[squash], 0.1, 1).unwrap_err().field(), "poses[0][0]");
    }
}
