//! `spacewarp apply`: a recipe (or its inverse) applied to a mesh or point set.

use super::{check_output, input, progress, read_recipe, Outcome, WriteArgs};
use crate::Failure;
use clap::Args;
use spacewarp_mesh::io;
use spacewarp_mesh::run::{self, RunError};
use std::path::PathBuf;

/// The arguments of `spacewarp apply`.
#[derive(Args, Debug)]
pub struct ApplyArgs {
    /// The recipe.
    recipe: PathBuf,
    /// The mesh or point set to deform (.obj .ply .stl .off .glb .xyz .csv); never modified.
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
    // Validate the whole recipe before reading the input.
    if a.inverse {
        recipe.build_inverse().map_err(|e| in_recipe(&e))?;
    } else {
        recipe.stages().map_err(|e| in_recipe(&e))?;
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
        run::apply(&mesh, &recipe, params, || bar.inc(1))
    };
    bar.finish_and_clear();
    let mesh = result.map_err(|e| match e {
        RunError::Adaptive(e) => Failure::Input(format!("{input_name}: {e}")),
        e @ RunError::NeedsSurface { .. } => Failure::Input(format!("{input_name}: {e}")),
        e @ RunError::Param(_) => in_recipe(&e),
        e => Failure::Internal(e.to_string()),
    })?;
    run::check_finite(&mesh)
        .map_err(|e| Failure::Input(format!("{}: {e}; input {input_name}; nothing was written", a.recipe.display())))?;
    io::write(&mesh, &a.output, a.write.into()).map_err(input)
}
