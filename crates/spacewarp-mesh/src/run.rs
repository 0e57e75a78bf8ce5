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
    /// The deformation sent a vertex to a non-finite position.
    #[error(
        "the deformation sent vertex {vertex} to a non-finite position ({position}); a technique solved by \
         iterations (EFFD's local coordinates, an inverse) that did not converge there does this"
    )]
    NonFinite {
        /// The vertex.
        vertex: usize,
        /// Where it went.
        position: glam::DVec3,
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
    let mut recipe =
        Recipe::from_toml(&text).map_err(|e| format!("{}: {}", path.display(), e.to_string().trim_end()))?;
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    recipe
        .load_files(
            |file| {
                let mesh = crate::io::read(&dir.join(file)).map_err(|e| e.to_string())?;
                Ok((mesh.positions().iter().map(|p| p.to_array()).collect(), mesh.faces().to_vec()))
            },
            |file| std::fs::read_to_string(dir.join(file)).map_err(|e| format!("{file}: cannot read: {e}")),
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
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
/// [`RunError::NonFinite`] naming the first vertex that is not.
pub fn check_finite(mesh: &Mesh) -> Result<(), RunError> {
    match mesh.positions().iter().enumerate().find(|(_, p)| !p.is_finite()) {
        Some((vertex, p)) => Err(RunError::NonFinite { vertex, position: *p }),
        None => Ok(()),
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
    deform_space(mesh.clone(), &f, adaptive, &mut tick)
}

/// `mesh` moved by the composed space deformations `f`, part by part, on the
/// adaptive surface when asked; `tick` after each part.
fn deform_space(
    mut current: Mesh,
    f: &spacewarp::combine::Compose,
    adaptive: Option<AdaptiveParams>,
    tick: &mut impl FnMut(),
) -> Result<Mesh, RunError> {
    match adaptive {
        Some(params) => {
            let mut surface = AdaptiveMesh::new(&current, params)?;
            for part in f.parts() {
                surface.deform(part.as_ref());
                tick();
            }
            current = surface.to_mesh();
        }
        None => {
            for part in f.parts() {
                current.deform(part.as_ref());
                tick();
            }
        }
    }
    Ok(current)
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
    mut tick: impl FnMut(),
) -> Result<Mesh, RunError> {
    let surface_err = |e: spacewarp::LengthMismatch| RunError::Surface { points: e.points, normals: e.normals };
    if mesh.faces().is_empty() {
        if let Some((index, s)) = recipe.deform.iter().enumerate().find(|(_, s)| s.is_surface()) {
            return Err(RunError::NeedsSurface { kind: s.kind(), index });
        }
    }
    let mut current = mesh.clone();
    for stage in recipe.stages()? {
        match stage {
            Stage::Space(f) => current = deform_space(std::mem::take(&mut current), &f, adaptive, &mut tick)?,
            Stage::Surface(s) => {
                current.deform_surface(s.as_ref()).map_err(surface_err)?;
                tick();
            }
        }
    }
    Ok(current)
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
}
