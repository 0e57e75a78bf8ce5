//! A modeling session: a start shape and the gestures applied to it, which
//! is exactly a recipe (`[start]`, `[adaptive]`, one `compose` entry per
//! gesture). Everything the window does to the shape goes through here, so
//! that the command line (`spacewarp apply SESSION.toml -o out.obj`) replays
//! it bit for bit: both run entries through [`spacewarp_mesh::run::Runner`].

use crate::display::Display;
use crate::gesture::{Brush, FrameMotion, ToolKind, MAX_MASK_OPS, SMOOTH_ITERATIONS};
use crate::undo::MeshDelta;
use glam::DVec3;
use spacewarp::mask::{mask_of, Mask, MaskOpSpec};
use spacewarp::math::real::powi;
use spacewarp::recipe::{AdaptiveSpec, ComposeSpec, Recipe, Spec, StartSpec};
use spacewarp::surface::SmoothSpec;
use spacewarp_mesh::adaptive::{AdaptiveParams, AdaptiveStats};
use spacewarp_mesh::run::{Runner, Stroke};
use spacewarp_mesh::{measure, Mesh};
use std::path::{Path, PathBuf};

/// What can go wrong in a session; every message names what it is about.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file could not be read or written, or is not what it should be.
    #[error("{0}")]
    File(String),
    /// A recipe entry could not be applied.
    #[error("{0}")]
    Run(String),
}

/// One step of the history: the mesh before it, as a difference from the
/// mesh after it (none when the step left the mesh: a mask edit), the
/// recipe entries it added, and the mask before it when it changed the mask.
#[derive(Clone, Debug)]
struct Step {
    mesh: Option<MeshDelta>,
    entries: Vec<Spec>,
    mask: Option<Vec<MaskOpSpec>>,
}

/// A drag in progress.
#[derive(Clone, Debug)]
struct Live {
    stroke: Stroke,
    children: Vec<Spec>,
    label: String,
    center: DVec3,
    /// The gesture's own L_max (its entry's `edge_max`).
    edge_max: Option<f64>,
    /// The mask the gesture is made under (its entry's `mask`), and built.
    mask: Vec<MaskOpSpec>,
    masked: Option<Mask>,
    /// A smoothing stroke: its entry so far (its dabs).
    smooth: Option<SmoothSpec>,
}

/// The session.
#[derive(Debug)]
pub struct Session {
    start: StartSpec,
    start_dir: PathBuf,
    start_volume: f64,
    adaptive: Option<AdaptiveSpec>,
    /// The mesh after the last step (during a drag: before the drag) and
    /// the adaptive surface's parameters.
    runner: Runner,
    /// What the viewport shows: the mesh, or during a drag the drag's surface.
    display: Display,
    entries: Vec<Spec>,
    undo: Vec<Step>,
    redo: Vec<Step>,
    live: Option<Live>,
    /// Counts the changes to the entries (gestures, recipes, undos, redos).
    revision: u64,
    /// The revision last saved (None: never).
    saved: Option<u64>,
    /// Whether the session was reopened from its checkpoint, not replayed.
    from_checkpoint: bool,
    /// What the adaptive surface did in the last frame of a drag.
    frame_stats: AdaptiveStats,
    /// L_max of the next gestures, when not the `[adaptive]` table's.
    gesture_edge_max: Option<f64>,
    /// The mask the next gestures are made under (the mask tool's), as
    /// the session file keeps it; and during a mask stroke, the mask before it.
    mask: Vec<MaskOpSpec>,
    mask_before: Option<Vec<MaskOpSpec>>,
}

/// An edit of the whole mask ([`Session::edit_mask`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MaskEdit {
    /// m → 1 − m.
    Invert,
    /// Moves the mask's edge outwards by the length (inwards when negative).
    Grow(f64),
    /// No mask.
    Clear,
}

/// The adaptive surface's L_max for a start mesh: 1.5 times its mean edge,
/// the command line's default.
#[must_use]
pub fn default_detail(mesh: &Mesh) -> f64 {
    1.5 * measure::edge_lengths(mesh).map_or(0.1, |e| e.1)
}

impl Session {
    /// A session on the mesh `start` names (relative to `dir`), with the
    /// adaptive surface when `adaptive` is given.
    ///
    /// # Errors
    /// The start cannot be made (a file that cannot be read) or the
    /// adaptive parameters are out of range.
    pub fn new(start: StartSpec, dir: &Path, adaptive: Option<AdaptiveSpec>) -> Result<Self, SessionError> {
        let mesh = spacewarp_mesh::run::start_mesh(&start, dir).map_err(SessionError::File)?;
        Self::with_mesh(start, dir, mesh, adaptive)
    }

    fn with_mesh(
        start: StartSpec,
        dir: &Path,
        mesh: Mesh,
        adaptive: Option<AdaptiveSpec>,
    ) -> Result<Self, SessionError> {
        let params = match &adaptive {
            Some(spec) => {
                let p = AdaptiveParams::from_spec(spec);
                p.validate().map_err(|e| SessionError::Run(e.in_recipe().to_string()))?;
                if mesh.faces().is_empty() || !mesh.topology().is_closed() {
                    return Err(SessionError::Run(
                        "the adaptive surface needs a closed mesh; turn it off to model this one".into(),
                    ));
                }
                Some(p)
            }
            None => None,
        };
        Ok(Self::assemble(start, dir, mesh, adaptive, params))
    }

    /// A session with no gestures yet, its parameters checked by the caller.
    fn assemble(
        start: StartSpec,
        dir: &Path,
        mut mesh: Mesh,
        adaptive: Option<AdaptiveSpec>,
        params: Option<AdaptiveParams>,
    ) -> Self {
        if mesh.normals().is_none() {
            mesh.recompute_normals();
        }
        Self {
            start,
            start_dir: dir.to_path_buf(),
            start_volume: measure::volume(&mesh),
            adaptive,
            display: Display::new(&mesh),
            runner: Runner::new(mesh, params),
            entries: Vec::new(),
            undo: Vec::new(),
            redo: Vec::new(),
            live: None,
            revision: 0,
            saved: None,
            from_checkpoint: false,
            frame_stats: AdaptiveStats::default(),
            gesture_edge_max: None,
            mask: Vec::new(),
            mask_before: None,
        }
    }

    /// A session on an icosphere of radius 1 at `level`, adaptive with the
    /// default detail.
    ///
    /// # Errors
    /// A level above [`StartSpec::MAX_LEVEL`].
    pub fn sphere(level: u32, adaptive: bool) -> Result<Self, SessionError> {
        Self::sphere_detail(level, adaptive.then_some(1.0))
    }

    /// A session on an icosphere of radius 1 at `level`; with `detail`, on
    /// the adaptive surface with L_max = `detail` × the default.
    ///
    /// # Errors
    /// A level above [`StartSpec::MAX_LEVEL`], or a detail that is not positive.
    pub fn sphere_detail(level: u32, detail: Option<f64>) -> Result<Self, SessionError> {
        let start = StartSpec::Icosphere { radius: 1.0, level };
        let mesh = spacewarp_mesh::run::start_mesh(&start, Path::new(".")).map_err(SessionError::File)?;
        let spec = detail.map(|d| detail_spec(default_detail(&mesh) * d));
        Self::with_mesh(start, Path::new("."), mesh, spec)
    }

    /// A session on a mesh file.
    ///
    /// # Errors
    /// The file cannot be read (the message names it and the line).
    pub fn open_mesh(path: &Path, adaptive: bool) -> Result<Self, SessionError> {
        let mesh = spacewarp_mesh::io::read(path).map_err(|e| SessionError::File(e.to_string()))?;
        let file = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        Self::from_mesh(mesh, &file.display().to_string(), adaptive)
    }

    /// A session on a mesh already read (a file dropped in a browser, say),
    /// whose `[start]` names it `file`: a saved session expects the mesh
    /// there, relative to the session file.
    ///
    /// # Errors
    /// A point set (the modeler needs faces), named by `file`.
    pub fn from_mesh(mesh: Mesh, file: &str, adaptive: bool) -> Result<Self, SessionError> {
        if mesh.faces().is_empty() {
            return Err(SessionError::File(format!("{file}: a point set; the modeler needs a triangle mesh")));
        }
        let topology = mesh.topology();
        let closed = topology.is_closed() && topology.is_manifold(&mesh);
        let spec = (adaptive && closed).then(|| detail_spec(default_detail(&mesh)));
        Self::with_mesh(StartSpec::File(file.to_string()), Path::new("."), mesh, spec)
    }

    /// A saved session (a recipe with a `[start]`): read from its
    /// checkpoint ([`crate::checkpoint`]) when there is one for these
    /// gestures, else replayed.
    ///
    /// # Errors
    /// The file cannot be read, is no valid recipe, has no `[start]`, or an
    /// entry cannot be applied; the message names the file. A checkpoint
    /// that cannot be used is passed over (the session is replayed).
    pub fn open_session(path: &Path) -> Result<Self, SessionError> {
        let recipe = spacewarp_mesh::run::read_recipe(path).map_err(SessionError::File)?;
        let (name, dir) = (path.display().to_string(), path.parent().unwrap_or(Path::new(".")));
        if let Some(s) = Self::from_checkpoint(&recipe, &crate::checkpoint::path_for(path), dir) {
            return Ok(s);
        }
        Self::from_recipe(&recipe, &name, dir)
    }

    /// The session of `recipe` from the checkpoint at `file`, if it stands
    /// for these gestures and is sound; else `None` (replay it).
    fn from_checkpoint(recipe: &Recipe, file: &Path, dir: &Path) -> Option<Self> {
        let start = recipe.start.clone()?;
        let key = crate::checkpoint::key(recipe, dir).ok()?;
        let found = crate::checkpoint::read(file, key).ok()??;
        let params = match &recipe.adaptive {
            Some(spec) => {
                let p = AdaptiveParams::from_spec(spec);
                p.validate().ok()?;
                Some(p)
            }
            None => None,
        };
        let mut s = Self::assemble(start, dir, found.mesh, recipe.adaptive.clone(), params);
        s.start_volume = found.start_volume;
        s.entries.clone_from(&recipe.deform);
        s.saved = Some(s.revision);
        s.from_checkpoint = true;
        s.mask.clone_from(&recipe.mask);
        Some(s)
    }

    /// Whether the session was read from its checkpoint when it was opened
    /// (else it was replayed, or never saved).
    #[must_use]
    pub fn opened_from_checkpoint(&self) -> bool {
        self.from_checkpoint
    }

    /// A session from its text (`name` is what messages call it; files it
    /// names are read relative to `dir`), replayed.
    ///
    /// # Errors
    /// The text is no valid recipe, has no `[start]`, or an entry cannot be
    /// applied; the message begins with `name`.
    pub fn open_session_text(text: &str, name: &str, dir: &Path) -> Result<Self, SessionError> {
        let recipe =
            spacewarp_mesh::run::recipe_from_text(text, dir).map_err(|e| SessionError::File(format!("{name}: {e}")))?;
        Self::from_recipe(&recipe, name, dir)
    }

    fn from_recipe(recipe: &Recipe, name: &str, dir: &Path) -> Result<Self, SessionError> {
        let named = |e: String| SessionError::File(format!("{name}: {e}"));
        let Some(start) = recipe.start.clone() else {
            return Err(named(
                "no [start] table: this is a recipe, not a session (open a mesh, then apply it from the recipe panel)"
                    .into(),
            ));
        };
        let mut s = Self::new(start, dir, recipe.adaptive.clone()).map_err(|e| named(e.to_string()))?;
        s.replay(recipe).map_err(|e| named(e.to_string()))?;
        mask_of(&recipe.mask).map_err(|e| named(e.to_string()))?;
        s.mask.clone_from(&recipe.mask);
        s.saved = Some(s.revision);
        Ok(s)
    }

    /// Applies a recipe's entries to the current mesh, as one step of the
    /// history (each entry stays one entry of the session).
    ///
    /// # Errors
    /// The first entry that cannot be applied (`deform[i]…`); the mesh is unchanged then.
    pub fn apply_recipe(&mut self, recipe: &Recipe) -> Result<(), SessionError> {
        self.cancel();
        let before_runner = self.runner.clone();
        for (i, spec) in recipe.deform.iter().enumerate() {
            if let Err(e) = self.runner.entry(spec, self.entries.len() + i) {
                self.runner = before_runner;
                return Err(SessionError::Run(e.to_string()));
            }
        }
        let delta = MeshDelta::new(before_runner.mesh(), self.runner.mesh());
        self.commit(delta, recipe.deform.clone());
        self.display = Display::new(self.runner.mesh());
        Ok(())
    }

    /// Replays a recipe's entries, each one step of the history (a session
    /// restored or reopened by replay can undo its gestures).
    fn replay(&mut self, recipe: &Recipe) -> Result<(), SessionError> {
        for (i, spec) in recipe.deform.iter().enumerate() {
            let before = self.runner.mesh().clone();
            self.runner.entry(spec, i).map_err(|e| SessionError::Run(e.to_string()))?;
            self.undo.push(Step {
                mesh: Some(MeshDelta::new(&before, self.runner.mesh())),
                entries: vec![spec.clone()],
                mask: None,
            });
            self.entries.push(spec.clone());
        }
        self.display = Display::new(self.runner.mesh());
        Ok(())
    }

    /// Records a step: `before` is the mesh before it as a difference from
    /// the runner's, the one after.
    fn commit(&mut self, before: MeshDelta, entries: Vec<Spec>) {
        self.revision += 1;
        self.undo.push(Step { mesh: Some(before), entries: entries.clone(), mask: None });
        self.entries.extend(entries);
        self.redo.clear();
    }

    /// Starts a drag of `brush` at `center` (the picked surface point).
    ///
    /// # Errors
    /// The adaptive surface cannot take the mesh.
    pub fn begin(&mut self, brush: &Brush, center: DVec3) -> Result<(), SessionError> {
        self.begin_entry(brush.kind.name(), self.gesture_edge_max)?;
        if let Some(live) = &mut self.live {
            live.center = center;
        }
        Ok(())
    }

    /// One frame of the drag: the tool moves by `motion`. Returns whether the surface moved.
    ///
    /// # Errors
    /// A motion the library refuses (it names the field); the frame is skipped.
    pub fn drag(&mut self, brush: &Brush, motion: FrameMotion) -> Result<bool, SessionError> {
        let Some(live) = &self.live else { return Ok(false) };
        let mut motion = motion;
        if let FrameMotion::Inflate(v) = motion {
            // Eq. 5 sends the points inside the tool to its centre: a frame
            // deflates by at most what keeps the nearest vertex's ρ³ above
            // twice the tool's r³, so the surface nears the centre
            // geometrically and never reaches it.
            if v < 0.0 {
                let extent = brush.radius * if brush.ellipsoid { brush.flatten.max(1.0) } else { 1.0 };
                let nearest =
                    brush.images(live.center).iter().map(|c| self.display.nearest(*c)).fold(f64::INFINITY, f64::min);
                let most = powi(nearest / extent, 3) / 2.0;
                if most < 1e-9 {
                    return Err(SessionError::Run(
                        "deflate: the surface has come to the tool's centre; it cannot shrink further here".into(),
                    ));
                }
                motion = FrameMotion::Inflate(v.max(-most));
            }
        }
        let specs = brush.frame(live.center, motion).map_err(SessionError::Run)?;
        let center = brush.moved_center(live.center, motion);
        let moved = self.frame(specs)?;
        if let Some(live) = &mut self.live {
            live.center = center;
        }
        Ok(moved)
    }

    /// One frame of the drag given as its recipe entries (a replay's frames).
    /// Returns whether the surface moved.
    ///
    /// # Errors
    /// An entry the library refuses (it names the field); the frame is skipped.
    pub fn frame(&mut self, specs: Vec<Spec>) -> Result<bool, SessionError> {
        let Some(live) = &mut self.live else { return Ok(false) };
        if specs.is_empty() {
            return Ok(false);
        }
        let mut built = Vec::with_capacity(specs.len());
        for s in &specs {
            if s.is_surface() {
                return Err(SessionError::Run(format!(
                    "`{}` moves a surface, not space: it cannot be a frame",
                    s.kind()
                )));
            }
            let f = s.build().map_err(|e| SessionError::Run(e.to_string()))?;
            built.push(match &live.masked {
                Some(mask) => Box::new(spacewarp::mask::masked(f, mask.clone())) as Box<dyn spacewarp::Deformation>,
                None => f,
            });
        }
        let mut stats = AdaptiveStats::default();
        for f in &built {
            if let Some(s) = live.stroke.space(f.as_ref()) {
                stats += s;
            }
        }
        self.frame_stats = stats;
        if let Some(e) = live.stroke.failure() {
            // The stroke's surface means nothing now: the drag is dropped, the mesh kept.
            self.cancel();
            return Err(SessionError::Run(e.to_string()));
        }
        live.children.extend(specs);
        match live.stroke.take_changes() {
            Some(changes) => {
                if let Some(surface) = live.stroke.surface() {
                    self.display.follow(surface, &changes);
                }
            }
            None => {
                if let Some(mesh) = live.stroke.plain() {
                    self.display.follow_all(mesh);
                }
            }
        }
        Ok(true)
    }

    /// Starts a drag labelled `label` without a tool (a replay's gesture).
    ///
    /// # Errors
    /// The adaptive surface cannot take the mesh.
    pub fn begin_labelled(&mut self, label: &str) -> Result<(), SessionError> {
        self.begin_entry(label, None)
    }

    /// Starts a drag labelled `label` without a tool, on an adaptive
    /// surface of L_max `edge_max` (`None`: the `[adaptive]` table's).
    ///
    /// # Errors
    /// The adaptive surface cannot take the mesh, or `edge_max` is out of range.
    pub fn begin_entry(&mut self, label: &str, edge_max: Option<f64>) -> Result<(), SessionError> {
        self.cancel();
        let edge_max = edge_max.filter(|_| self.adaptive.is_some());
        let stroke = self.runner.stroke_at(edge_max).map_err(|e| SessionError::Run(e.to_string()))?;
        let masked = if self.mask.is_empty() {
            None
        } else {
            Some(mask_of(&self.mask).map_err(|e| SessionError::Run(format!("mask: {e}")))?)
        };
        self.live = Some(Live {
            stroke,
            children: Vec::new(),
            label: label.to_string(),
            center: DVec3::ZERO,
            edge_max,
            mask: self.mask.clone(),
            masked,
            smooth: None,
        });
        Ok(())
    }

    /// Starts a stroke of a painting tool ([`ToolKind::paints`]): smoothing
    /// (one `smooth` entry, its dabs laid by [`Self::paint`]; Laplacian
    /// steps, which flatten what the brush covers and shrink it a little,
    /// or with `alt` Taubin's λ|μ, which take off only the fine noise and
    /// keep the volume) or the mask (with `alt`, erasing it).
    ///
    /// # Errors
    /// A tool that does not paint.
    pub fn begin_paint(&mut self, brush: &Brush, alt: bool) -> Result<(), SessionError> {
        self.cancel();
        match brush.kind {
            ToolKind::Smooth => {
                self.live = Some(Live {
                    stroke: self.runner.surface_stroke(),
                    children: Vec::new(),
                    label: "smooth".into(),
                    center: DVec3::ZERO,
                    edge_max: None,
                    mask: Vec::new(),
                    masked: None,
                    smooth: Some(SmoothSpec {
                        dabs: Vec::new(),
                        lambda: spacewarp::surface::TAUBIN_LAMBDA,
                        mu: if alt { spacewarp::surface::TAUBIN_MU } else { 0.0 },
                        iterations: SMOOTH_ITERATIONS,
                        mask: self.mask.clone(),
                    }),
                });
                Ok(())
            }
            ToolKind::Mask => {
                self.mask_before = Some(self.mask.clone());
                Ok(())
            }
            other => Err(SessionError::Run(format!("{}: the tool does not paint", other.name()))),
        }
    }

    /// One dab of the painting stroke at the surface point `point`, with
    /// the brush's mirror images: the smoothing tool smooths there, the
    /// mask tool paints the mask (with `erase`, takes it away; the
    /// smoothing tool does as its stroke began). Returns whether anything changed.
    ///
    /// # Errors
    /// A dab the library refuses (named), or a mask that is full
    /// ([`MAX_MASK_OPS`]); the dab is skipped.
    pub fn paint(&mut self, brush: &Brush, point: DVec3, erase: bool) -> Result<bool, SessionError> {
        let dabs = brush.dabs(point);
        if self.mask_before.is_some() {
            if self.mask.len() + dabs.len() > MAX_MASK_OPS {
                return Err(SessionError::Run(format!(
                    "mask: at most {MAX_MASK_OPS} dabs; grow, invert or clear the mask to go on"
                )));
            }
            let op = |d: spacewarp::mask::DabSpec| if erase { MaskOpSpec::Erase(d) } else { MaskOpSpec::Paint(d) };
            self.mask.extend(dabs.into_iter().map(op));
            mask_of(&self.mask).map_err(|e| SessionError::Run(format!("mask: {e}")))?;
            return Ok(true);
        }
        let Some(live) = &mut self.live else { return Ok(false) };
        let Some(spec) = &mut live.smooth else { return Ok(false) };
        let one = SmoothSpec { dabs: dabs.clone(), ..spec.clone() };
        let smooth = one.technique().map_err(|e| SessionError::Run(format!("smooth: {e}")))?;
        live.stroke.surface_step(&smooth).map_err(|e| SessionError::Run(e.to_string()))?;
        spec.dabs.extend(dabs);
        live.center = point;
        if let Some(mesh) = live.stroke.plain() {
            self.display.follow_all(mesh);
        }
        Ok(true)
    }

    /// Sets the mask the next gestures are made under, outside the history
    /// (a replay's: each gesture's entry carries its mask).
    ///
    /// # Errors
    /// A mask the library refuses (named).
    pub fn set_mask(&mut self, mask: &[MaskOpSpec]) -> Result<(), SessionError> {
        mask_of(mask).map_err(|e| SessionError::Run(format!("mask: {e}")))?;
        self.mask = mask.to_vec();
        Ok(())
    }

    /// The mask the next gestures are made under, as its operations.
    #[must_use]
    pub fn mask(&self) -> &[MaskOpSpec] {
        &self.mask
    }

    /// Inverts, grows (by `grow`, a length; negative shrinks) or clears the
    /// mask, as one step of the history. Returns whether the mask changed.
    ///
    /// # Errors
    /// A grown mask the library refuses (a `grow` that is not finite).
    pub fn edit_mask(&mut self, edit: MaskEdit) -> Result<bool, SessionError> {
        self.cancel();
        let mask = mask_of(&self.mask).map_err(|e| SessionError::Run(format!("mask: {e}")))?;
        let edited = match edit {
            MaskEdit::Invert => mask.inverted(),
            MaskEdit::Clear => Mask::default(),
            MaskEdit::Grow(by) => mask.grown(by).map_err(|e| SessionError::Run(format!("mask: {e}")))?,
        };
        let specs: Vec<MaskOpSpec> = edited.ops().iter().map(MaskOpSpec::of).collect();
        if specs == self.mask {
            return Ok(false);
        }
        let before = std::mem::replace(&mut self.mask, specs);
        self.commit_mask(before);
        Ok(true)
    }

    /// Records a step that changed the mask from `before`.
    fn commit_mask(&mut self, before: Vec<MaskOpSpec>) {
        self.revision += 1;
        self.undo.push(Step { mesh: None, entries: Vec::new(), mask: Some(before) });
        self.redo.clear();
    }

    /// L_max of the next gestures, when it is not the `[adaptive]` table's.
    #[must_use]
    pub fn gesture_edge_max(&self) -> Option<f64> {
        self.gesture_edge_max
    }

    /// Sets L_max of the next gestures (`None`: the `[adaptive]` table's);
    /// each gesture's entry records its own.
    pub fn set_gesture_edge_max(&mut self, edge_max: Option<f64>) {
        self.gesture_edge_max = edge_max.filter(|e| e.is_finite() && *e > 0.0);
    }

    /// Where the drag's tool is now.
    #[must_use]
    pub fn tool_center(&self) -> Option<DVec3> {
        self.live.as_ref().map(|l| l.center)
    }

    /// Ends the drag: the gesture becomes one entry and one step of the history.
    pub fn end(&mut self) {
        if let Some(before) = self.mask_before.take() {
            if before != self.mask {
                self.commit_mask(before);
            }
        }
        let Some(live) = self.live.take() else { return };
        if let Some(smooth) = live.smooth {
            if smooth.dabs.is_empty() {
                return;
            }
            let before = self.runner.finish(live.stroke);
            let delta = MeshDelta::new(&before, self.runner.mesh());
            self.commit(delta, vec![Spec::Smooth(smooth)]);
            return;
        }
        if live.children.is_empty() {
            self.runner.put_back(live.stroke);
            return;
        }
        // The display renumbers as the compacted surface will, and the undo
        // step is found from the slots the drag changed.
        let surface = live.stroke.surface();
        let afresh = surface.is_some_and(|s| self.display.settle(s));
        let known = surface.map(|s| MeshDelta::of_stroke(self.runner.mesh(), &s.slots(), s.changed_since_made()));
        let before = self.runner.finish(live.stroke);
        let delta = known.unwrap_or_else(|| MeshDelta::new(&before, self.runner.mesh()));
        let entry = Spec::Compose(ComposeSpec {
            label: Some(live.label),
            children: live.children,
            edge_max: live.edge_max,
            mask: live.mask,
        });
        self.commit(delta, vec![entry]);
        if afresh {
            self.display = Display::new(self.runner.mesh());
        }
    }

    /// Drops a drag in progress: the mesh is as before it.
    pub fn cancel(&mut self) {
        if let Some(before) = self.mask_before.take() {
            self.mask = before;
        }
        if let Some(live) = self.live.take() {
            if live.smooth.as_ref().is_some_and(|s| !s.dabs.is_empty()) {
                self.display = Display::new(self.runner.mesh());
            } else if live.children.is_empty() {
                self.runner.put_back(live.stroke);
            } else {
                self.display = Display::new(self.runner.mesh());
            }
        }
    }

    /// What the adaptive surface did in the last frame of a drag (zero
    /// without the adaptive surface).
    #[must_use]
    pub fn frame_stats(&self) -> AdaptiveStats {
        self.frame_stats
    }

    /// Whether a drag is in progress.
    #[must_use]
    pub fn dragging(&self) -> bool {
        self.live.is_some()
    }

    /// Undoes the last step. Returns false when there is none.
    pub fn undo(&mut self) -> bool {
        self.cancel();
        let Some(step) = self.undo.pop() else { return false };
        let Some(redo) = self.swap(step) else { return false };
        let n = self.entries.len() - redo.entries.len();
        self.entries.truncate(n);
        self.redo.push(redo);
        true
    }

    /// Redoes the last undone step. Returns false when there is none.
    pub fn redo(&mut self) -> bool {
        self.cancel();
        let Some(step) = self.redo.pop() else { return false };
        let entries = step.entries.clone();
        let Some(undo) = self.swap(step) else { return false };
        self.entries.extend(entries);
        self.undo.push(undo);
        true
    }

    /// Puts the mesh and the mask back as `step` had them, and returns the
    /// step that undoes that (`None`: its mesh does not fit, a bug).
    fn swap(&mut self, step: Step) -> Option<Step> {
        let mesh = match &step.mesh {
            Some(delta) => {
                let other = delta.apply(self.runner.mesh()).ok()?;
                let back = MeshDelta::new(self.runner.mesh(), &other);
                self.display = Display::new(&other);
                self.runner = Runner::new(other, self.runner.adaptive());
                Some(back)
            }
            None => None,
        };
        let mask = step.mask.map(|m| std::mem::replace(&mut self.mask, m));
        self.revision += 1;
        Some(Step { mesh, entries: step.entries, mask })
    }

    /// Steps that can be undone and redone.
    #[must_use]
    pub fn history(&self) -> (usize, usize) {
        (self.undo.len(), self.redo.len())
    }

    /// The bytes the undo and redo history hold.
    #[must_use]
    pub fn history_bytes(&self) -> usize {
        self.undo.iter().chain(&self.redo).map(|s| s.mesh.as_ref().map_or(0, MeshDelta::bytes)).sum()
    }

    /// The mesh after the last step; during a drag, the mesh before it
    /// (what the drag started from, and what cancelling it keeps). The
    /// drag's surface is [`Self::display`], or [`Self::current_mesh`].
    #[must_use]
    pub fn mesh(&self) -> &Mesh {
        self.runner.mesh()
    }

    /// The mesh as shown, during a drag the drag's surface as a compact
    /// mesh (it costs a pass over the surface).
    #[must_use]
    pub fn current_mesh(&self) -> Mesh {
        match &self.live {
            Some(live) if !live.children.is_empty() => live.stroke.mesh(),
            _ => self.runner.mesh().clone(),
        }
    }

    /// What the viewport shows, by slot ([`Display`]): the mesh, or during
    /// a drag the drag's surface.
    #[must_use]
    pub fn display(&self) -> &Display {
        &self.display
    }

    /// The display, to take what changed in it ([`Display::take_dirty`]).
    pub fn display_mut(&mut self) -> &mut Display {
        &mut self.display
    }

    /// The volume shown relative to the start mesh's.
    #[must_use]
    pub fn relative_volume(&self) -> f64 {
        self.display.volume() / self.start_volume
    }

    /// The session's entries (its gestures and applied recipes).
    #[must_use]
    pub fn entries(&self) -> &[Spec] {
        &self.entries
    }

    /// The adaptive surface's table, if it is on.
    #[must_use]
    pub fn adaptive(&self) -> Option<&AdaptiveSpec> {
        self.adaptive.as_ref()
    }

    /// What the session started from.
    #[must_use]
    pub fn start(&self) -> &StartSpec {
        &self.start
    }

    /// The session as a recipe. A start file is named relative to `dir`
    /// when it lies below it, else by its absolute path.
    #[must_use]
    pub fn recipe(&self, dir: Option<&Path>) -> Recipe {
        let start = match &self.start {
            StartSpec::File(f) => {
                let path = self.start_dir.join(f);
                let abs = std::path::absolute(&path).unwrap_or(path);
                let shown = dir
                    .and_then(|d| std::path::absolute(d).ok())
                    .and_then(|d| abs.strip_prefix(d).ok().map(Path::to_path_buf))
                    .unwrap_or(abs);
                StartSpec::File(shown.display().to_string())
            }
            s => s.clone(),
        };
        Recipe {
            deform: self.entries.clone(),
            adaptive: self.adaptive.clone(),
            start: Some(start),
            mask: self.mask.clone(),
            gallery: None,
        }
    }

    /// The session as recipe text.
    ///
    /// # Errors
    /// Serialisation failed (a bug).
    pub fn to_toml(&self, dir: Option<&Path>) -> Result<String, SessionError> {
        let text = self.recipe(dir).to_toml().map_err(|e| SessionError::Run(e.to_string()))?;
        Ok(format!(
            "# A spacewarp-modeler session: `spacewarp apply` on this file replays it.\n# {} gestures; start and adaptive surface below.\n{text}",
            self.entries.len()
        ))
    }

    /// Writes the session, atomically, and its checkpoint beside it (the
    /// mesh after the last gesture, [`crate::checkpoint`]).
    ///
    /// # Errors
    /// A file cannot be written (named). The session is saved when only
    /// the checkpoint could not be written.
    pub fn save(&mut self, path: &Path) -> Result<(), SessionError> {
        let text = self.to_toml(path.parent())?;
        spacewarp_mesh::io::write_atomic(path, text.as_bytes()).map_err(|e| SessionError::File(e.to_string()))?;
        self.saved = Some(self.revision);
        // The key of the recipe as it will be read back: parsed from the text just written.
        let dir = path.parent().unwrap_or(Path::new("."));
        let recipe = spacewarp_mesh::run::recipe_from_text(&text, dir)
            .map_err(|e| SessionError::File(format!("{}: {e}", path.display())))?;
        let key = crate::checkpoint::key(&recipe, dir).map_err(SessionError::File)?;
        crate::checkpoint::write(&crate::checkpoint::path_for(path), key, self.start_volume, self.runner.mesh())
            .map_err(SessionError::File)
    }

    /// Writes the session to a recovery file (absolute paths), atomically
    /// ([`crate::store`]: in the browser, to the page's storage).
    ///
    /// # Errors
    /// The file cannot be written (named).
    pub fn autosave(&self, path: &Path) -> Result<(), SessionError> {
        crate::store::write(path, &self.to_toml(None)?).map_err(SessionError::File)
    }

    /// Counts the changes to the session's entries (gestures, recipes, undos, redos).
    #[must_use]
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Marks the session saved: it was handed over elsewhere (a browser download).
    pub fn mark_saved(&mut self) {
        self.saved = Some(self.revision);
    }

    /// Marks the session unsaved: its work is in no file of the user's (a
    /// session restored from the recovery file).
    pub fn mark_unsaved(&mut self) {
        self.saved = None;
    }

    /// Whether there is work since the last save.
    #[must_use]
    pub fn unsaved(&self) -> bool {
        self.saved != Some(self.revision) && !(self.saved.is_none() && self.entries.is_empty())
    }

    /// Writes the current mesh in the format its extension names, atomically.
    ///
    /// # Errors
    /// The file cannot be written, or the format is unknown (named).
    pub fn export(&self, path: &Path) -> Result<(), SessionError> {
        spacewarp_mesh::io::write(self.runner.mesh(), path, Default::default())
            .map_err(|e| SessionError::File(e.to_string()))
    }
}

/// An `[adaptive]` table with L_max = `edge_max` and the other parameters at
/// their defaults.
#[must_use]
pub fn detail_spec(edge_max: f64) -> AdaptiveSpec {
    AdaptiveSpec {
        edge_max,
        edge_min: None,
        angle_max_deg: 20.0,
        angle_min_deg: 5.0,
        max_faces: None,
        step_faces: None,
        travel_max: None,
    }
}

impl Session {
    /// A copy of the session without its history (for benchmarks: the
    /// history is not needed to model on).
    #[must_use]
    pub fn clone_for_bench(&self) -> Self {
        Self {
            start: self.start.clone(),
            start_dir: self.start_dir.clone(),
            start_volume: self.start_volume,
            adaptive: self.adaptive.clone(),
            runner: self.runner.clone(),
            display: self.display.clone(),
            entries: self.entries.clone(),
            undo: Vec::new(),
            redo: Vec::new(),
            live: self.live.clone(),
            revision: self.revision,
            saved: self.saved,
            from_checkpoint: self.from_checkpoint,
            frame_stats: self.frame_stats,
            gesture_edge_max: self.gesture_edge_max,
            mask: self.mask.clone(),
            mask_before: self.mask_before.clone(),
        }
    }

    /// An icosphere session without the adaptive surface (it cannot fail).
    #[must_use]
    pub fn plain_sphere(level: u32) -> Self {
        let level = level.min(StartSpec::MAX_LEVEL);
        let mesh = spacewarp_mesh::primitives::icosphere(1.0, level);
        Self::assemble(StartSpec::Icosphere { radius: 1.0, level }, Path::new("."), mesh, None, None)
    }
}
