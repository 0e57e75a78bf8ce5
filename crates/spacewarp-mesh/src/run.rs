//! Applying a whole recipe to a mesh: its space deformations, its surface
//! deformations (SFD) and, when asked, the adaptive surface between steps
//! (survey §3.2). The command line and the gallery both run recipes this way.

use crate::adaptive::{AdaptiveError, AdaptiveMesh, AdaptiveParams};
use crate::Mesh;
use spacewarp::recipe::{Recipe, Stage};
use spacewarp::ParamError;

/// Why a recipe could not be applied.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// An invalid parameter of the recipe.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The adaptive surface cannot take the mesh.
    #[error(transparent)]
    Adaptive(#[from] AdaptiveError),
    /// A surface deformation (SFD) was asked of a point set: it needs the
    /// surface's vertex neighbours.
    #[error(
        "`{kind}` (deform[{index}]) moves a surface's vertices and needs a mesh with faces; this input is a point set"
    )]
    NeedsSurface {
        /// The entry's kind.
        kind: &'static str,
        /// Its index in the recipe.
        index: usize,
    },
    /// The deformation sent a point to a non-finite position (named by its
    /// index and coordinates in the input).
    #[error(transparent)]
    NonFinite(#[from] spacewarp::NonFinite),
    /// The deformation sent a vertex of the adaptive surface to a non-finite
    /// position.
    #[error(
        "the deformation sent vertex {vertex} of the adaptive surface (numbered as in its output) to {position}, \
         which is not finite"
    )]
    NonFiniteVertex {
        /// The vertex.
        vertex: usize,
        /// Where it went.
        position: glam::DVec3,
    },
    /// A step took a vertex beyond the adaptive surface's reach.
    #[error(
        "the deformation sent vertex {vertex} to [{:.3e}, {:.3e}, {:.3e}], farther than {limit:.3e} along an axis: beyond \
         the adaptive surface's reach at this edge_max (2³⁰ edge_max); raise edge_max, or deform without the \
         adaptive surface",
        .position.x, .position.y, .position.z
    )]
    TooFar {
        /// The vertex.
        vertex: usize,
        /// Where it went.
        position: glam::DVec3,
        /// The reach.
        limit: f64,
    },
    /// A step stretched an edge further than the adaptive surface refines.
    #[error(
        "the deformation stretched an edge at vertex {vertex} to {length:.3e}, longer than {limit:.3e} (1024 edge_max): \
         the adaptive surface would need about a million faces for each face there; raise edge_max, or deform \
         without the adaptive surface"
    )]
    Stretched {
        /// The vertex.
        vertex: usize,
        /// The edge's length.
        length: f64,
        /// The longest edge the surface refines.
        limit: f64,
    },
    /// The refinement came to an edge that the step stretched more than the
    /// adaptive surface follows.
    #[error(
        "{}a motion the adaptive surface cannot follow: the deformation took the middle of an edge at vertex \
         {vertex} {reach:.3e} from one of its ends, more than twice the {length:.3e} between the ends (refining \
         would not end); use smaller steps (a smaller angle or distance per entry), or deform without the \
         adaptive surface",
        entry_prefix(*.entry)
    )]
    Unresolved {
        /// The recipe entry, where known.
        entry: Option<usize>,
        /// The vertex.
        vertex: usize,
        /// The length of the edge's image.
        length: f64,
        /// The distance from the middle's image to the farther end.
        reach: f64,
    },
    /// A step's refinement would pass a budget of the adaptive surface.
    #[error(
        "{}the adaptive surface's refinement would make more faces than `adaptive.{field}` = {limit} allows; raise \
         it in the recipe's [adaptive] table, raise edge_max, or use smaller steps",
        entry_prefix(*.entry)
    )]
    Budget {
        /// The recipe entry, where known.
        entry: Option<usize>,
        /// The `[adaptive]` field: `step_faces` or `max_faces`.
        field: &'static str,
        /// Its value.
        limit: usize,
    },
    /// A surface deformation wrote the wrong number of positions (a bug).
    #[error("a surface deformation returned {normals} positions for {points} vertices")]
    Surface {
        /// Vertices.
        points: usize,
        /// Positions returned.
        normals: usize,
    },
}

fn entry_prefix(entry: Option<usize>) -> String {
    entry.map(|i| format!("deform[{i}]: ")).unwrap_or_default()
}

impl RunError {
    /// The error, naming the recipe entry `index` where it can.
    #[must_use]
    pub fn in_entry(self, index: usize) -> Self {
        match self {
            Self::Unresolved { entry: None, vertex, length, reach } => {
                Self::Unresolved { entry: Some(index), vertex, length, reach }
            }
            Self::Budget { entry: None, field, limit } => Self::Budget { entry: Some(index), field, limit },
            e => e,
        }
    }
}

/// Reads a recipe file, and the mesh tools and PyGeM `.prm` files it names
/// (paths relative to the recipe's folder).
///
/// # Errors
/// A message naming the file: unreadable, not a valid recipe (with its line
/// or field), or a named file that cannot be read.
pub fn read_recipe(path: &std::path::Path) -> Result<Recipe, String> {
    // Refused by its size before it is read: nothing is allocated for a file too big to be a recipe.
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.len() > spacewarp::recipe::MAX_RECIPE_BYTES as u64 {
            return Err(format!(
                "{}: the recipe is {} bytes; at most {} are read (put large meshes in files the recipe names)",
                path.display(),
                meta.len(),
                spacewarp::recipe::MAX_RECIPE_BYTES
            ));
        }
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    recipe_from_text(&text, dir).map_err(|e| format!("{}: {e}", path.display()))
}

/// Parses recipe text and reads the mesh tools and PyGeM `.prm` files it
/// names, relative to `dir` (the recipe's folder).
///
/// # Errors
/// Not a valid recipe (with its line or field), or a named file that cannot be read.
pub fn recipe_from_text(text: &str, dir: &std::path::Path) -> Result<Recipe, String> {
    let mut recipe = Recipe::from_toml(text).map_err(|e| e.to_string().trim_end().to_string())?;
    recipe
        .load_files(
            |file| {
                let mesh = crate::io::read(&dir.join(file)).map_err(|e| e.to_string())?;
                Ok((mesh.positions().iter().map(|p| p.to_array()).collect(), mesh.faces().to_vec()))
            },
            |file| std::fs::read_to_string(dir.join(file)).map_err(|e| format!("{file}: cannot read: {e}")),
        )
        .map_err(|e| e.to_string())?;
    Ok(recipe)
}

/// The number of progress ticks [`apply`] makes: one per deformation.
#[must_use]
pub fn ticks(recipe: &Recipe) -> usize {
    recipe.deform.len()
}

/// The adaptive surface's parameters for `recipe` on `mesh`: on when the
/// recipe has an `[adaptive]` table, when `force`d, or when `edge_max` is
/// given. `edge_max` overrides the recipe's L_max and scales L_min with it;
/// without either, L_max is 1.5 times the mesh's mean edge length.
///
/// # Errors
/// Parameters out of range: the recipe's are named `adaptive.…`.
pub fn adaptive_params(
    recipe: &Recipe,
    mesh: &Mesh,
    force: bool,
    edge_max: Option<f64>,
) -> Result<Option<AdaptiveParams>, AdaptiveError> {
    if !(force || edge_max.is_some() || recipe.adaptive.is_some()) {
        return Ok(None);
    }
    let mut params = match &recipe.adaptive {
        Some(spec) => {
            let p = AdaptiveParams::from_spec(spec);
            p.validate().map_err(|e| e.in_recipe())?;
            p
        }
        None => AdaptiveParams::new(1.5 * crate::measure::edge_lengths(mesh).map_or(0.0, |e| e.1)),
    };
    if let Some(l) = edge_max {
        let min_ratio = params.edge_min / params.edge_max;
        params.edge_max = l;
        params.edge_min = l * min_ratio;
    }
    params.validate()?;
    Ok(Some(params))
}

/// Checks that every vertex of a deformed mesh is finite.
///
/// # Errors
/// [`RunError::NonFiniteVertex`] naming the first vertex that is not.
pub fn check_finite(mesh: &Mesh) -> Result<(), RunError> {
    match spacewarp::first_non_finite(mesh.positions()) {
        Some(vertex) => Err(RunError::NonFiniteVertex { vertex, position: mesh.positions()[vertex] }),
        None => Ok(()),
    }
}

/// A non-finite point of a run that kept the vertices (no adaptive
/// surface), named by its coordinates in `input` rather than before the step.
fn as_given(e: RunError, input: &Mesh) -> RunError {
    match e {
        RunError::NonFinite(mut e) => {
            if let Some(p) = input.positions().get(e.index) {
                e.input = *p;
            }
            RunError::NonFinite(e)
        }
        e => e,
    }
}

/// `mesh` moved by the inverse of `recipe` (its entries' inverses, last
/// first), with the adaptive surface between the steps when asked.
///
/// # Errors
/// An invalid recipe, an entry without an inverse (named `deform[i]`), or a
/// mesh the adaptive surface cannot take.
pub fn apply_inverse(
    mesh: &Mesh,
    recipe: &Recipe,
    adaptive: Option<AdaptiveParams>,
    mut tick: impl FnMut(),
) -> Result<Mesh, RunError> {
    let f = recipe.build_inverse()?;
    let plain = adaptive.is_none();
    deform_space(mesh.clone(), &f, adaptive, &mut tick).map_err(|e| if plain { as_given(e, mesh) } else { e })
}

/// `mesh` moved by the composed space deformations `f`, part by part, on the
/// adaptive surface when asked; `tick` after each part.
fn deform_space(
    current: Mesh,
    f: &spacewarp::combine::Compose,
    adaptive: Option<AdaptiveParams>,
    tick: &mut impl FnMut(),
) -> Result<Mesh, RunError> {
    let mut runner = Runner::new(current, adaptive);
    for part in f.parts() {
        runner.space(part.as_ref())?;
        tick();
    }
    Ok(runner.into_mesh())
}

/// `mesh` deformed by every deformation of `recipe`, in order; with
/// `adaptive`, refined and decimated between the steps. `tick` is called after
/// each deformation.
///
/// # Errors
/// An invalid recipe, or a mesh the adaptive surface cannot take.
pub fn apply(
    mesh: &Mesh,
    recipe: &Recipe,
    adaptive: Option<AdaptiveParams>,
    tick: impl FnMut(),
) -> Result<Mesh, RunError> {
    apply_stages(mesh, recipe, None, adaptive, tick)
}

/// [`apply`] with the recipe's stages already built ([`Recipe::stages`]),
/// for a caller that built them to validate the recipe; `None` builds them.
///
/// # Errors
/// As [`apply`].
pub fn apply_stages(
    mesh: &Mesh,
    recipe: &Recipe,
    stages: Option<Vec<Stage>>,
    adaptive: Option<AdaptiveParams>,
    mut tick: impl FnMut(),
) -> Result<Mesh, RunError> {
    if mesh.faces().is_empty() {
        if let Some((index, s)) = recipe.deform.iter().enumerate().find(|(_, s)| s.is_surface()) {
            return Err(RunError::NeedsSurface { kind: s.kind(), index });
        }
    }
    let plain = adaptive.is_none();
    let mut runner = Runner::new(mesh.clone(), adaptive);
    let run = || {
        let stages = match stages {
            Some(s) => s,
            None => recipe.stages()?,
        };
        // Stages hold the entries in order, one part each.
        let mut index = 0;
        for stage in stages {
            match stage {
                Stage::Space(f) => {
                    for part in f.parts() {
                        let edge_max = recipe.deform.get(index).and_then(entry_edge_max);
                        runner.space_at(part.as_ref(), edge_max).map_err(|e| e.in_entry(index))?;
                        index += 1;
                        tick();
                    }
                }
                Stage::Surface(s) => {
                    runner.surface(s.as_ref()).map_err(|e| e.in_entry(index))?;
                    index += 1;
                    tick();
                }
            }
        }
        Ok(())
    };
    run().map_err(|e| if plain { as_given(e, mesh) } else { e })?;
    Ok(runner.into_mesh())
}

/// The adaptive surface's L_max that an entry asks for itself (a `compose`
/// entry's `edge_max`: the detail of one modeler gesture).
fn entry_edge_max(spec: &spacewarp::recipe::Spec) -> Option<f64> {
    match spec {
        spacewarp::recipe::Spec::Compose(c) => c.edge_max,
        _ => None,
    }
}

/// A recipe applied one entry at a time: the command line runs whole recipes
/// through it and the modeler runs each gesture as it comes, so that a
/// session replayed by `spacewarp apply` gives the same vertex and face
/// arrays, bit for bit, as the modeler showed.
///
/// With the adaptive surface, each entry runs on an adaptive surface made
/// from the mesh the previous entry left (split and collapse between the
/// entry's steps, §3.2), and leaves a compact mesh: what an entry does depends
/// on that mesh only, so an undo that restores the mesh restores everything.
/// An entry in progress is a [`Stroke`]: the modeler moves it frame by frame.
#[derive(Clone, Debug)]
pub struct Runner {
    mesh: Mesh,
    adaptive: Option<AdaptiveParams>,
    /// The adaptive surface that [`AdaptiveMesh::new`] makes of `mesh`,
    /// when the last entry left it: that entry's surface, compacted
    /// ([`AdaptiveMesh::compact`]), so the next entry starts from it at once.
    ready: Option<Box<AdaptiveMesh>>,
}

/// One entry in progress: its deformations applied one after the other, as
/// the children of a `compose` entry are.
#[derive(Clone, Debug)]
pub struct Stroke(StrokeState, Option<spacewarp::NonFinite>, bool);

#[derive(Clone, Debug)]
enum StrokeState {
    Plain(Mesh),
    Adaptive(Box<AdaptiveMesh>),
    /// A stroke of surface deformations (smoothing): the mesh and its
    /// vertices' neighbours, which they do not change.
    Surface(Mesh, Vec<Vec<u32>>),
}

impl Stroke {
    /// What makes this stroke's surface unusable, if anything: a point that
    /// a deformation sent to a non-finite position (a plain mesh is then
    /// left as before that deformation, and not moved again), or a vertex
    /// the adaptive surface stopped refining at ([`crate::adaptive::Stopped`]).
    #[must_use]
    pub fn failure(&self) -> Option<RunError> {
        use crate::adaptive::Stopped;
        match &self.0 {
            StrokeState::Plain(_) | StrokeState::Surface(..) => self.1.map(RunError::NonFinite),
            StrokeState::Adaptive(surface) => surface.stopped().map(|why| match why {
                Stopped::NonFinite { vertex, position } => RunError::NonFiniteVertex { vertex, position },
                Stopped::TooFar { vertex, position, limit } => RunError::TooFar { vertex, position, limit },
                Stopped::Stretched { vertex, length, limit } => RunError::Stretched { vertex, length, limit },
                Stopped::Unresolved { vertex, length, reach } => {
                    RunError::Unresolved { entry: None, vertex, length, reach }
                }
                Stopped::Budget { field, limit } => RunError::Budget { entry: None, field, limit },
            }),
        }
    }

    /// Moves the surface by a space deformation (step by step if it is
    /// stepped); what the adaptive surface did, when it is on.
    pub fn space(&mut self, d: &dyn spacewarp::Deformation) -> Option<crate::adaptive::AdaptiveStats> {
        self.2 = true;
        match &mut self.0 {
            StrokeState::Plain(mesh) => {
                if self.1.is_none() {
                    self.1 = mesh.try_deform(d).err();
                }
                None
            }
            StrokeState::Adaptive(surface) => Some(surface.deform(d)),
            StrokeState::Surface(mesh, _) => {
                if self.1.is_none() {
                    self.1 = mesh.try_deform(d).err();
                }
                None
            }
        }
    }

    /// Moves the surface by a surface deformation (a smoothing dab) on its
    /// mesh, as a recipe's surface entry does: a stroke from
    /// [`Runner::surface_stroke`] keeps its vertices' neighbours; a plain
    /// or adaptive one becomes such a stroke first, on its mesh as it is now.
    ///
    /// # Errors
    /// A surface deformation that writes the wrong number of positions (a bug).
    pub fn surface_step(&mut self, s: &dyn spacewarp::SurfaceDeformation) -> Result<(), RunError> {
        self.2 = true;
        if !matches!(self.0, StrokeState::Surface(..)) {
            let mesh = self.mesh();
            let neighbours = crate::mesh::neighbours(&mesh);
            self.0 = StrokeState::Surface(mesh, neighbours);
        }
        let StrokeState::Surface(mesh, neighbours) = &mut self.0 else { return Ok(()) };
        mesh.deform_surface_with(s, neighbours).map_err(|e| RunError::Surface { points: e.points, normals: e.normals })
    }

    /// The adaptive surface, when the runner has it on.
    #[must_use]
    pub fn surface(&self) -> Option<&AdaptiveMesh> {
        match &self.0 {
            StrokeState::Plain(_) | StrokeState::Surface(..) => None,
            StrokeState::Adaptive(s) => Some(s),
        }
    }

    /// The slots of the adaptive surface changed since the last call
    /// ([`AdaptiveMesh::take_changes`]); `None` without the adaptive surface,
    /// where every vertex may move and none is made or removed.
    pub fn take_changes(&mut self) -> Option<crate::adaptive::Changes> {
        match &mut self.0 {
            StrokeState::Plain(_) | StrokeState::Surface(..) => None,
            StrokeState::Adaptive(s) => Some(s.take_changes()),
        }
    }

    /// The plain mesh being moved, without the adaptive surface.
    #[must_use]
    pub fn plain(&self) -> Option<&Mesh> {
        match &self.0 {
            StrokeState::Plain(m) | StrokeState::Surface(m, _) => Some(m),
            StrokeState::Adaptive(_) => None,
        }
    }

    /// The surface now, as a compact mesh with the deformation's normals.
    #[must_use]
    pub fn mesh(&self) -> Mesh {
        match &self.0 {
            StrokeState::Plain(m) | StrokeState::Surface(m, _) => m.clone(),
            StrokeState::Adaptive(s) => s.to_mesh(),
        }
    }
}

impl Runner {
    /// A runner on `mesh`; with `adaptive`, space deformations refine and
    /// decimate it between their steps.
    #[must_use]
    pub fn new(mesh: Mesh, adaptive: Option<AdaptiveParams>) -> Self {
        Self { mesh, adaptive, ready: None }
    }

    /// The adaptive surface's parameters, if it is on.
    #[must_use]
    pub fn adaptive(&self) -> Option<AdaptiveParams> {
        self.adaptive
    }

    /// The mesh the entries so far have left.
    #[must_use]
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Starts an entry on the current mesh: on the adaptive surface the
    /// last entry left when there is one (the surface of the mesh, made
    /// without the cost of a new one), else on a new one.
    ///
    /// # Errors
    /// The adaptive surface cannot take the mesh (not closed or not manifold).
    pub fn stroke(&mut self) -> Result<Stroke, RunError> {
        self.stroke_at(None)
    }

    /// The adaptive surface's parameters with L_max = `edge_max` (L_min
    /// scaled with it), as a `compose` entry's `edge_max` asks.
    ///
    /// # Errors
    /// The parameters that come out of range (named `edge_max`).
    pub fn params_at(&self, edge_max: Option<f64>) -> Result<Option<AdaptiveParams>, RunError> {
        let (Some(mut p), Some(e)) = (self.adaptive, edge_max) else { return Ok(self.adaptive) };
        p.edge_min *= e / p.edge_max;
        p.edge_max = e;
        p.validate()?;
        Ok(Some(p))
    }

    /// As [`Self::stroke`], on an adaptive surface of L_max = `edge_max`
    /// ([`Self::params_at`]; `None`: the runner's own). The last entry's
    /// surface serves when it has these parameters; else a new one is made.
    ///
    /// # Errors
    /// The adaptive surface cannot take the mesh, or `edge_max` is out of range.
    pub fn stroke_at(&mut self, edge_max: Option<f64>) -> Result<Stroke, RunError> {
        let state = match self.params_at(edge_max)? {
            Some(params) => StrokeState::Adaptive(match self.ready.take() {
                Some(surface) if *surface.params() == params => surface,
                _ => Box::new(AdaptiveMesh::new(&self.mesh, params)?),
            }),
            None => StrokeState::Plain(self.mesh.clone()),
        };
        Ok(Stroke(state, None, false))
    }

    /// Starts an entry of surface deformations ([`Stroke::surface_step`]:
    /// a smoothing stroke) on the current mesh, adaptive surface or not
    /// (surface deformations move vertices and leave the faces).
    #[must_use]
    pub fn surface_stroke(&self) -> Stroke {
        Stroke(StrokeState::Surface(self.mesh.clone(), crate::mesh::neighbours(&self.mesh)), None, false)
    }

    /// Ends an entry: its surface becomes the current mesh (and, compacted,
    /// the next entry's surface). Returns the mesh before it.
    pub fn finish(&mut self, stroke: Stroke) -> Mesh {
        let mesh = match stroke.0 {
            StrokeState::Plain(m) => m,
            StrokeState::Surface(m, _) => {
                // The last entry's surface is not this mesh's any more.
                self.ready = None;
                m
            }
            StrokeState::Adaptive(mut s) => {
                let mesh = s.to_mesh();
                if s.stopped().is_none() {
                    s.compact();
                    self.ready = Some(s);
                }
                mesh
            }
        };
        std::mem::replace(&mut self.mesh, mesh)
    }

    /// Drops an entry that was started and never moved ([`Stroke::space`]
    /// not called): the mesh stays, and so does its adaptive surface, for
    /// the next entry.
    pub fn put_back(&mut self, stroke: Stroke) {
        if let (StrokeState::Adaptive(s), false) = (stroke.0, stroke.2) {
            self.ready = Some(s);
        }
    }

    /// Moves the surface by a space deformation, as one entry.
    ///
    /// # Errors
    /// The adaptive surface cannot take the mesh (not closed or not manifold),
    /// or the deformation left one of its vertices not finite, or beyond
    /// what the adaptive surface can refine ([`Stroke::failure`]; the mesh is
    /// then kept as it was).
    pub fn space(&mut self, d: &dyn spacewarp::Deformation) -> Result<(), RunError> {
        self.space_at(d, None)
    }

    /// As [`Self::space`], on an adaptive surface of L_max = `edge_max`
    /// ([`Self::stroke_at`]).
    ///
    /// # Errors
    /// As [`Self::space`], and an `edge_max` out of range.
    pub fn space_at(&mut self, d: &dyn spacewarp::Deformation, edge_max: Option<f64>) -> Result<(), RunError> {
        let mut stroke = self.stroke_at(edge_max)?;
        let _stats = stroke.space(d);
        if let Some(e) = stroke.failure() {
            return Err(e);
        }
        let _before = self.finish(stroke);
        Ok(())
    }

    /// Moves the surface by a surface deformation (SFD).
    ///
    /// # Errors
    /// A surface deformation that returns the wrong number of positions (a bug).
    pub fn surface(&mut self, s: &dyn spacewarp::SurfaceDeformation) -> Result<(), RunError> {
        self.ready = None;
        self.mesh.deform_surface(s).map_err(|e| RunError::Surface { points: e.points, normals: e.normals })
    }

    /// Applies one recipe entry; `index` names it in errors.
    ///
    /// # Errors
    /// An invalid entry (its fields under `deform[index]`), a surface
    /// deformation on a point set, or a mesh the adaptive surface cannot take.
    pub fn entry(&mut self, spec: &spacewarp::recipe::Spec, index: usize) -> Result<(), RunError> {
        match spec.surface() {
            Some(s) => {
                if self.mesh.faces().is_empty() {
                    return Err(RunError::NeedsSurface { kind: spec.kind(), index });
                }
                let s = s.map_err(|e| e.at(&format!("deform[{index}]")))?;
                self.surface(s.as_ref())
            }
            None => {
                let f = spec.build().map_err(|e| e.at(&format!("deform[{index}]")))?;
                self.space_at(f.as_ref(), entry_edge_max(spec)).map_err(|e| e.in_entry(index))
            }
        }
    }

    /// The current mesh, giving the runner up.
    #[must_use]
    pub fn into_mesh(self) -> Mesh {
        self.mesh
    }
}

/// The mesh a recipe's `[start]` names: an icosphere, or a mesh file read
/// relative to `dir` (the recipe's folder).
///
/// # Errors
/// Invalid parameters (named `start.…`) or a file that cannot be read.
pub fn start_mesh(start: &spacewarp::recipe::StartSpec, dir: &std::path::Path) -> Result<Mesh, String> {
    use spacewarp::recipe::StartSpec;
    start.validate().map_err(|e| e.to_string())?;
    match start {
        StartSpec::Icosphere { radius, level } => Ok(crate::primitives::icosphere(*radius, *level)),
        StartSpec::File(file) => crate::io::read(&dir.join(file)).map_err(|e| e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{measure, primitives};

    #[test]
    fn an_sfd_offset_between_space_deformations_inflates_the_sphere() {
        let recipe = Recipe::from_toml(
            r#"
            [[deform]]
            kind = "taper"
            range = [-1.0, 1.0]
            scale = [1.0, 1.0]
            [[deform]]
            kind = "sfd"
            field = { type = "offset", tool = { shape = "ball", center = [0.0, 0.0, 0.0], radius = 1.0 }, offset = 0.25 }
            steps = 5
            "#,
        )
        .unwrap();
        let sphere = primitives::icosphere(1.0, 3);
        let mut ticks = 0;
        let out = apply(&sphere, &recipe, None, || ticks += 1).unwrap();
        assert_eq!(ticks, 2);
        // The icosphere's vertices lie on the unit sphere: they end on radius 1.25.
        for p in out.positions() {
            assert!((p.length() - 1.25).abs() < 1e-8, "{}", p.length());
        }
        let adaptive = apply(&sphere, &recipe, Some(AdaptiveParams::new(0.3)), || {}).unwrap();
        assert!(measure::volume(&adaptive) > measure::volume(&sphere) * 1.8);
    }

    /// A smoothing stroke moved dab by dab (as the modeler does) gives the
    /// bits that its one entry of all the dabs gives through the runner (as
    /// `spacewarp apply` does), adaptive surface on or off; and it moves
    /// nothing outside its dabs.
    #[test]
    fn a_smoothing_stroke_dab_by_dab_is_its_entry() {
        use spacewarp::recipe::Spec;
        let rough = Recipe::from_toml("[[deform]]\nkind = \"mold\"\nlobes = 24\namplitude = 0.05\n").unwrap();
        let sphere = apply(&primitives::icosphere(1.0, 3), &rough, None, || {}).unwrap();
        let dab = |x: f64| format!("{{ center = [{x}, 0.0, 0.8], radius = 0.5 }}");
        let entry = |dabs: &[f64]| {
            let list: Vec<String> = dabs.iter().map(|x| dab(*x)).collect();
            let text = format!("[[deform]]\nkind = \"smooth\"\niterations = 3\ndabs = [{}]\n", list.join(", "));
            Recipe::from_toml(&text).unwrap().deform.remove(0)
        };
        for adaptive in [None, Some(AdaptiveParams::new(0.25))] {
            let mut whole = Runner::new(sphere.clone(), adaptive);
            whole.entry(&entry(&[0.0, 0.2, 0.4]), 0).unwrap();
            let mut runner = Runner::new(sphere.clone(), adaptive);
            let mut stroke = runner.surface_stroke();
            for x in [0.0, 0.2, 0.4] {
                let Spec::Smooth(one) = entry(&[x]) else { unreachable!() };
                stroke.surface_step(&one.technique().unwrap()).unwrap();
            }
            let before = runner.finish(stroke);
            assert_eq!(before.positions(), sphere.positions());
            assert_eq!(runner.mesh().positions(), whole.mesh().positions());
            let mut moved = 0;
            for (p, q) in sphere.positions().iter().zip(runner.mesh().positions()) {
                if (*p - glam::DVec3::new(0.2, 0.0, 0.8)).length() > 0.8 {
                    assert_eq!(p, q);
                } else {
                    moved += usize::from(p != q);
                }
            }
            assert!(moved > 10, "{moved}");
        }
    }
}
