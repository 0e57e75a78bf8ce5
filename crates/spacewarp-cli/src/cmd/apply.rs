//! `spacewarp apply`: a recipe (or its inverse) applied to a mesh or point set.

use super::{check_output, input, progress, read_recipe, Outcome, WriteArgs};
use crate::Failure;
use clap::Args;
use spacewarp::combine::Compose;
use spacewarp::recipe::Stage;
use spacewarp_mesh::io;
use spacewarp_mesh::run::{self, RunError};
use spacewarp_mesh::stream;
use spacewarp_mesh::volume::{self, Summary, VolumeMesh};
use std::path::{Path, PathBuf};

/// The arguments of `spacewarp apply`.
#[derive(Args, Debug)]
pub struct ApplyArgs {
    /// The recipe.
    recipe: PathBuf,
    /// The mesh or point set to deform (.obj .ply .stl .off .glb .xyz .csv .las .laz), or a
    /// volume mesh (.vtk .vtu .msh: its cells are certified, see --allow-inverted); never
    /// modified. Point files (XYZ/CSV, PLY without faces, LAS/LAZ) written to .ply, .xyz or
    /// .las/.laz are deformed a chunk at a time, in bounded memory whatever their size; a
    /// Gmsh file written to .msh and a VTK legacy file written to .vtk stream too, holding
    /// only their points (and a legacy file's cell nodes, until its cell types come).
    /// Default: the recipe's [start] (a modeling session names its start shape there).
    input: Option<PathBuf>,
    /// Where to write the result; its extension picks the format. Written atomically.
    #[arg(short, long)]
    output: PathBuf,
    /// Apply the recipe's inverse: its entries inverted, last first (an error
    /// names the first entry that has no inverse).
    #[arg(long)]
    inverse: bool,
    /// Refine and decimate the mesh between the deformation's steps (survey §3.2);
    /// also on when the recipe has an [adaptive] table.
    #[arg(long)]
    adaptive: bool,
    /// The longest edge of the adaptive surface (implies --adaptive; default: the
    /// recipe's edge_max, else 1.5 times the input's mean edge length).
    #[arg(long)]
    edge_max: Option<f64>,
    /// Write a volume mesh even if the deformation leaves inverted or flat cells
    /// (scaled Jacobian ≤ 0); without it such a mesh is refused, naming the first.
    #[arg(long)]
    allow_inverted: bool,
    #[command(flatten)]
    write: WriteArgs,
}

/// Runs `spacewarp apply`.
pub fn run(a: &ApplyArgs) -> Outcome {
    check_output(&a.output)?;
    if let (Some(Ok(i)), Ok(o)) = (a.input.as_ref().map(|i| i.canonicalize()), a.output.canonicalize()) {
        if i == o {
            return Err(Failure::Input(format!(
                "{}: the output would overwrite the input; choose another path",
                a.output.display()
            )));
        }
    }
    let recipe = read_recipe(&a.recipe)?;
    let in_recipe = |e: &dyn std::fmt::Display| Failure::Input(format!("{}: {e}", a.recipe.display()));
    // Validate the whole recipe before reading the input. It is built here
    // once and handed on (building is the validation, and an entry's build
    // may be a large solve: an RBF of 10⁴ control points).
    let (mut built, mut stages) = (None, None);
    if a.inverse {
        built = Some(recipe.build_inverse().map_err(|e| in_recipe(&e))?);
    } else {
        let mut s = recipe.stages().map_err(|e| in_recipe(&e))?;
        // A recipe of space deformations is one stage: their composition.
        if let [Stage::Space(_)] = s.as_slice() {
            if let Some(Stage::Space(f)) = s.pop() {
                built = Some(f);
            }
        } else {
            stages = Some(s);
        }
    }
    if let Some(input) = a.input.as_deref().filter(|i| volume::is_volume(i)) {
        return deform_volume(a, &recipe, built, input);
    }
    if volume::is_volume(&a.output) {
        return Err(Failure::Input(format!(
            "{}: a volume mesh is written from a volume mesh input ({})",
            a.output.display(),
            volume::VolumeFormat::EXTENSIONS
        )));
    }
    if let Some(input) = a.input.as_deref().filter(|i| streamed(a, &recipe, i)) {
        return stream(a, &recipe, built, input);
    }
    let (mesh, input_name) = match (&a.input, &recipe.start) {
        (Some(path), _) => (io::read(path).map_err(input)?, path.display().to_string()),
        (None, Some(start)) => {
            let dir = a.recipe.parent().unwrap_or(std::path::Path::new("."));
            (run::start_mesh(start, dir).map_err(|e| in_recipe(&e))?, "the recipe's [start]".to_string())
        }
        (None, None) => {
            return Err(Failure::Input(format!(
                "{}: the recipe has no [start] table; name the mesh to deform after the recipe",
                a.recipe.display()
            )))
        }
    };
    let params = run::adaptive_params(&recipe, &mesh, a.adaptive, a.edge_max).map_err(|e| match e {
        e @ spacewarp_mesh::adaptive::AdaptiveError::RecipeParam { .. } => in_recipe(&e),
        e => Failure::Input(format!("--edge-max: {e}")),
    })?;
    let bar = progress(run::ticks(&recipe) as u64, "deforming");
    let result = if a.inverse {
        run::apply_inverse(&mesh, &recipe, params, || bar.inc(1))
    } else {
        let stages = stages.or_else(|| built.map(|f| vec![Stage::Space(f)]));
        run::apply_stages(&mesh, &recipe, stages, params, || bar.inc(1))
    };
    bar.finish_and_clear();
    let mesh = result.map_err(|e| match e {
        RunError::Adaptive(e) => Failure::Input(format!("{input_name}: {e}")),
        e @ RunError::NeedsSurface { .. } => Failure::Input(format!("{input_name}: {e}")),
        e @ RunError::Param(_) => in_recipe(&e),
        e @ (RunError::NonFinite(_)
        | RunError::NonFiniteVertex { .. }
        | RunError::TooFar { .. }
        | RunError::Stretched { .. }
        | RunError::Unresolved { .. }
        | RunError::Budget { .. }) => {
            Failure::Input(format!("{}: {e}; input {input_name}; nothing was written", a.recipe.display()))
        }
        e => Failure::Internal(e.to_string()),
    })?;
    run::check_finite(&mesh)
        .map_err(|e| Failure::Input(format!("{}: {e}; input {input_name}; nothing was written", a.recipe.display())))?;
    io::write(&mesh, &a.output, a.write.into()).map_err(input)
}

/// Whether `input` goes through [`stream`]: a point file, into a point
/// format, by space deformations only, without the adaptive surface (which
/// needs a mesh).
fn streamed(a: &ApplyArgs, recipe: &spacewarp::recipe::Recipe, input: &Path) -> bool {
    let into_points =
        matches!(io::Format::from_path(&a.output), Some(io::Format::Ply | io::Format::Xyz | io::Format::Las));
    into_points
        && !a.adaptive
        && a.edge_max.is_none()
        && recipe.adaptive.is_none()
        && !recipe.needs_surface()
        && stream::streams(input)
}

/// Deforms a point file a chunk at a time, with a progress bar in bytes.
fn stream(a: &ApplyArgs, recipe: &spacewarp::recipe::Recipe, built: Option<Compose>, input: &Path) -> Outcome {
    let f = whole(a, recipe, built)?;
    let bar = byte_progress(input);
    let options = stream::Options { write: a.write.into(), ..stream::Options::default() };
    let result = stream::deform_file(input, &a.output, &f, options, &|done| bar.set_position(done));
    bar.finish_and_clear();
    match result {
        Ok(_) => Ok(()),
        Err(e @ stream::StreamError::NonFinite(_)) => {
            Err(Failure::Input(format!("{}: {e}; input {}; nothing was written", a.recipe.display(), input.display())))
        }
        Err(e) => Err(super::input(e)),
    }
}

/// The recipe's composition (its inverse with `--inverse`): the one built
/// when the recipe was validated, else built now.
fn whole(a: &ApplyArgs, recipe: &spacewarp::recipe::Recipe, built: Option<Compose>) -> Result<Compose, Failure> {
    match built {
        Some(f) => Ok(f),
        None => if a.inverse { recipe.build_inverse() } else { recipe.build() }
            .map_err(|e| Failure::Input(format!("{}: {e}", a.recipe.display()))),
    }
}

/// A progress bar over the bytes of `input`.
fn byte_progress(input: &Path) -> indicatif::ProgressBar {
    let bar = progress(std::fs::metadata(input).map_or(0, |m| m.len()), "deforming");
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{msg} [{bar:30}] {bytes}/{total_bytes} {binary_bytes_per_sec} {elapsed}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// The certificate in one line.
fn summary(c: &Summary) -> String {
    match c.min {
        Some(m) => {
            format!("least scaled Jacobian {m:.6}, {} inverted or flat of {} cells measured", c.inverted, c.measured)
        }
        None => "no volume cells to measure".to_string(),
    }
}

/// Deforms a volume mesh's points, certifies its cells before and after, and
/// writes it unless the deformation inverted a cell (or `--allow-inverted`).
fn deform_volume(a: &ApplyArgs, recipe: &spacewarp::recipe::Recipe, built: Option<Compose>, input: &Path) -> Outcome {
    if a.adaptive || a.edge_max.is_some() || recipe.adaptive.is_some() {
        return Err(Failure::Input(format!(
            "{}: the adaptive surface refines triangle meshes; a volume mesh keeps its cells (leave out --adaptive, --edge-max and [adaptive])",
            input.display()
        )));
    }
    if recipe.needs_surface() {
        return Err(Failure::Input(format!(
            "{}: this recipe needs a surface mesh's vertex neighbours; a volume mesh has cells",
            a.recipe.display()
        )));
    }
    let f = whole(a, recipe, built)?;
    let non_finite = |e: &dyn std::fmt::Display| {
        Failure::Input(format!("{}: {e}; input {}; nothing was written", a.recipe.display(), input.display()))
    };
    if volume::streams(input) && volume::VolumeFormat::from_path(&a.output) == volume::VolumeFormat::from_path(input) {
        // Read, deformed, certified and written in one pass; kept only if accepted.
        let bar = byte_progress(input);
        let accept = &mut |r: &volume::Streamed| r.after.inverted == 0 || a.allow_inverted;
        let result = volume::deform_file(input, &a.output, &f, accept, &|done| bar.set_position(done));
        bar.finish_and_clear();
        let r = result.map_err(|e| match e {
            e @ stream::StreamError::NonFinite(_) => non_finite(&e),
            e => super::input(e),
        })?;
        return certified(a, &r.before, &r.after, r.first_inverted_kind.as_deref());
    }
    let mut mesh = VolumeMesh::read(input).map_err(super::input)?;
    let before = mesh.certificate().summary;
    mesh.deform(&f).map_err(|e| non_finite(&e))?;
    let after = mesh.certificate().summary;
    let kind = after.first_inverted.and_then(|i| mesh.cell(i)).map(|(k, _)| k.name.as_str());
    certified(a, &before, &after, kind)?;
    mesh.write(&a.output).map_err(super::input)
}

/// Prints the certificate before and after; refuses a result with inverted
/// cells (the first of type `kind`) unless `--allow-inverted`.
fn certified(a: &ApplyArgs, before: &Summary, after: &Summary, kind: Option<&str>) -> Outcome {
    crate::out!("before: {}", summary(before));
    crate::out!("after:  {}", summary(after));
    match (after.first_inverted, a.allow_inverted) {
        (Some(first), false) => Err(Failure::Input(format!(
            "{}: not written: the deformation leaves {} inverted or flat cells ({} before); the first is cell {first} \
             (counted from 0, a {}), scaled Jacobian {:.6}; pass --allow-inverted to write it anyway",
            a.output.display(),
            after.inverted,
            before.inverted,
            kind.unwrap_or("cell"),
            after.first_value.unwrap_or(f64::NAN),
        ))),
        _ => Ok(()),
    }
}
