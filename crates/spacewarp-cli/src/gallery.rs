//! The gallery: every technique applied to the survey's shapes, before and after,
//! with its control structure drawn, and an index page.

use crate::render::{png_bytes, render, side_by_side, Camera, Layer, Light, Overlay, View};
use glam::DVec3;
use rayon::prelude::*;
use serde::Deserialize;
use spacewarp::handle::Role;
use spacewarp::recipe::{Recipe, Spec};
use spacewarp::{Aabb, Deformation};
use spacewarp_mesh::adaptive::AdaptiveParams;
use spacewarp_mesh::run;
use spacewarp_mesh::{primitives, Mesh};
use std::path::Path;

/// The base shape of a gallery entry (`base` in the recipe's `[gallery]` table).
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Base {
    /// The survey's test shape, a superellipsoid along z (the default).
    #[default]
    Superellipsoid,
    /// An icosphere.
    Sphere,
    /// The same icosphere, seen from higher up, for work on its top.
    SphereTop,
    /// A fine plane, seen from above at an angle.
    Plane,
    /// The same plane in two pieces along x = 0, so that a cut can open.
    CutPlane,
    /// Two parallel planes, z = ±0.15 (figure 13).
    TwoPlanes,
    /// The U-shape of figure 35.
    UShape,
    /// The span's end face of the hexahedral O-grid around a NACA 0012
    /// section (`spacewarp primitive airfoil-grid`, cut to 1.3 chords), seen
    /// from above: the mesh of a CFD shape optimisation.
    Airfoil,
}

/// One picture of the gallery: an example recipe with a `[gallery]` table.
#[derive(Clone, Debug)]
pub struct Entry {
    /// File stem of the recipe (`examples/recipes/ID.toml`), and of the picture.
    pub id: &'static str,
    /// Title.
    pub title: String,
    /// The survey's section and figure.
    pub cite: String,
    /// What the picture shows.
    pub caption: String,
    /// The recipe's text.
    pub recipe: &'static str,
    /// The shape it deforms.
    pub base: Base,
    /// Draw the edges.
    pub wireframe: bool,
    /// What the left panel shows.
    pub left: Left,
    /// Colour the right panel by the first entry's design sensitivity in
    /// this parameter (`[gallery] sensitivity = q`, for a kind linear in its
    /// parameters: see `spacewarp::sensitivity`) instead of one colour.
    pub sensitivity: Option<u32>,
}

/// The left panel of a gallery picture.
#[derive(Clone, Copy, Debug)]
pub enum Left {
    /// The base shape, with the controls at rest.
    Base,
    /// The shape after the recipe's first n deformations (the right panel
    /// shows the rest applied too); no controls, as the survey draws such figures.
    After(usize),
    /// The base shape deformed by another recipe, for a comparison (no controls).
    Recipe(&'static str),
}

include!(concat!(env!("OUT_DIR"), "/recipes.rs"));

/// A recipe's `[gallery]` table, as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Shown {
    title: String,
    cite: String,
    caption: String,
    #[serde(default)]
    base: Base,
    #[serde(default)]
    wireframe: bool,
    #[serde(default)]
    left: LeftSpec,
    #[serde(default)]
    sensitivity: Option<u32>,
}

/// `left = "base"` (the default), `left = { after = N }` or `left = { recipe = "ID" }`.
#[derive(Default, Deserialize)]
#[serde(rename_all = "snake_case")]
enum LeftSpec {
    #[default]
    Base,
    After(usize),
    Recipe(String),
}

/// The text of the example recipe `id`.
#[must_use]
pub fn recipe_text(id: &str) -> Option<&'static str> {
    RECIPES.iter().find(|(stem, _)| *stem == id).map(|(_, text)| *text)
}

/// The gallery entry of one example recipe: `None` without a `[gallery]`
/// table; an error, naming the file and the field, for a table that is wrong.
fn entry(id: &'static str, text: &'static str) -> Result<Option<Entry>, String> {
    let file = format!("examples/recipes/{id}.toml");
    let recipe = Recipe::from_toml(text).map_err(|e| format!("{file}: {e}"))?;
    let Some(table) = recipe.gallery else { return Ok(None) };
    let shown: Shown = serde_path_to_error::deserialize(toml::Value::Table(table))
        .map_err(|e| format!("{file}: [gallery].{}: {}", e.path(), e.inner()))?;
    let left = match shown.left {
        LeftSpec::Base => Left::Base,
        LeftSpec::After(n) => Left::After(n),
        LeftSpec::Recipe(other) => Left::Recipe(recipe_text(&other).ok_or_else(|| {
            format!("{file}: [gallery].left.recipe: no example recipe `examples/recipes/{other}.toml`")
        })?),
    };
    Ok(Some(Entry {
        id,
        title: shown.title,
        cite: shown.cite,
        caption: shown.caption,
        recipe: text,
        base: shown.base,
        wireframe: shown.wireframe,
        left,
        sensitivity: shown.sensitivity,
    }))
}

/// Where a citation falls in the survey: its section's numbers, then the
/// first figure or equation number after them (`§2.1.1, figure 2` → ([2, 1, 1], 2)).
fn survey_order(cite: &str) -> (Vec<u32>, u32) {
    let after = cite.split_once('§').map_or("", |(_, rest)| rest);
    let section: String = after.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
    let numbers = section.split('.').filter_map(|n| n.parse().ok()).collect::<Vec<u32>>();
    let rest = &after[section.len()..];
    let first =
        rest.split(|c: char| !c.is_ascii_digit()).find(|s| !s.is_empty()).and_then(|s| s.parse().ok()).unwrap_or(0);
    (if numbers.is_empty() { vec![u32::MAX] } else { numbers }, first)
}

/// Every gallery entry, in the survey's order (by the `cite` of each
/// recipe's `[gallery]` table), or the first recipe whose table is wrong.
///
/// # Errors
/// A recipe that does not parse, or a `[gallery]` table that is wrong.
pub fn entries() -> Result<&'static [Entry], String> {
    static ENTRIES: std::sync::LazyLock<Result<Vec<Entry>, String>> = std::sync::LazyLock::new(|| {
        let mut all = Vec::new();
        for (id, text) in RECIPES {
            all.extend(entry(id, text)?);
        }
        all.sort_by_cached_key(|e| (survey_order(&e.cite), e.id));
        Ok(all)
    });
    ENTRIES.as_ref().map(Vec::as_slice).map_err(Clone::clone)
}

impl Base {
    fn mesh(self) -> Mesh {
        match self {
            Self::Superellipsoid => primitives::superellipsoid([0.5, 0.5, 1.0], [0.5, 0.5], 96, 96),
            Self::Sphere | Self::SphereTop => primitives::icosphere(1.0, 5),
            Self::Plane => primitives::grid_plane(2.0, 40),
            Self::CutPlane => cut_along_x(&primitives::grid_plane(2.0, 40)),
            Self::TwoPlanes => {
                let one = primitives::grid_plane(2.0, 48);
                let n = one.positions().len() as u32;
                let mut positions: Vec<DVec3> = one.positions().iter().map(|p| *p - DVec3::Z * 0.15).collect();
                positions.extend(one.positions().iter().map(|p| *p + DVec3::Z * 0.15));
                let mut faces = one.faces().to_vec();
                faces.extend(one.faces().iter().map(|f| f.map(|i| i + n)));
                let mut out = Mesh::new(positions, faces).unwrap_or_default();
                out.recompute_normals();
                out
            }
            Self::UShape => primitives::u_shape(32),
            Self::Airfoil => airfoil_face().0,
        }
    }

    /// The grid lines to draw instead of the triangles' edges, for a base
    /// made of quadrilaterals.
    fn edges(self) -> Option<Vec<(u32, u32)>> {
        matches!(self, Self::Airfoil).then(|| airfoil_face().1)
    }

    fn view(self) -> View {
        match self {
            Self::Plane | Self::CutPlane => View { azimuth_deg: -60.0, elevation_deg: 35.0 },
            Self::TwoPlanes => View { azimuth_deg: -60.0, elevation_deg: 12.0 },
            Self::SphereTop => View { azimuth_deg: -60.0, elevation_deg: 55.0 },
            Self::Airfoil => View { azimuth_deg: -90.0, elevation_deg: 89.0 },
            _ => View::default(),
        }
    }
}

/// The end face (z = span) of a one-layer airfoil O-grid, its inner rings:
/// each hexahedron's top quadrilateral (corners 4–7 in VTK's order) as two
/// triangles, and the quadrilaterals' edges (the grid lines).
fn airfoil_face() -> (Mesh, Vec<(u32, u32)>) {
    use spacewarp_mesh::volume::{airfoil_grid, AirfoilGrid};
    let grid = AirfoilGrid { radius: 3.0, layers: 1, out: 24, around: 96, ..AirfoilGrid::default() };
    let Ok(volume) = airfoil_grid(grid) else { return (Mesh::default(), Vec::new()) };
    // The cells run around, then out, then along the span: the inner 11 rings.
    let cells = (0..grid.around * 11).filter_map(|i| volume.cell(i)).filter(|(_, c)| c.len() == 8);
    let p = volume.points();
    let mut index = std::collections::HashMap::new();
    let (mut positions, mut faces, mut edges) = (Vec::new(), Vec::new(), Vec::new());
    for (_, c) in cells {
        let mut at = |v: usize| {
            *index.entry(v).or_insert_with(|| {
                positions.push(p[v]);
                (positions.len() - 1) as u32
            })
        };
        let q = [at(c[4]), at(c[5]), at(c[6]), at(c[7])];
        faces.extend([[q[0], q[1], q[2]], [q[0], q[2], q[3]]]);
        edges.extend((0..4).map(|e| (q[e], q[(e + 1) % 4])));
    }
    let mut out = Mesh::new(positions, faces).unwrap_or_default();
    out.recompute_normals();
    (out, edges)
}

/// A value in [0, 1] as a colour of a perceptually even map (dark blue,
/// teal, green, yellow: matplotlib's viridis at five stops), linear RGB.
fn field_color(t: f64) -> [f32; 3] {
    const STOPS: [[f32; 3]; 5] =
        [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];
    let x = (t.clamp(0.0, 1.0) * 4.0) as f32;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f32;
    std::array::from_fn(|c| ((STOPS[i][c] * (1.0 - f) + STOPS[i + 1][c] * f) / 255.0).powf(2.2))
}

/// The weight w_q(x) of parameter `q` of a linear deformation at each
/// vertex of `rest`, scaled to [0, 1] by the largest, as colours.
fn sensitivity_colors(f: &dyn Deformation, q: u32, rest: &Mesh) -> Result<Vec<[f32; 3]>, String> {
    let linear = f.as_linear().ok_or("[gallery].sensitivity: the recipe is not linear in its parameters")?;
    if q as usize >= linear.parameter_count() {
        return Err(format!("[gallery].sensitivity: {q} is past the {} parameters", linear.parameter_count()));
    }
    let mut row = Vec::new();
    let w: Vec<f64> = rest
        .positions()
        .iter()
        .map(|&x| {
            row.clear();
            linear.weights(x, &mut row);
            row.iter().find(|e| e.0 == q).map_or(0.0, |e| e.1.abs())
        })
        .collect();
    let top = w.iter().copied().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    Ok(w.iter().map(|v| field_color(v / top)).collect())
}

/// The mesh with the vertices on x = 0 doubled: faces on the positive side use
/// the copies, so the two halves can separate.
fn cut_along_x(m: &Mesh) -> Mesh {
    let mut positions = m.positions().to_vec();
    let mut copy = std::collections::HashMap::new();
    let faces = m
        .faces()
        .iter()
        .map(|f| {
            let centroid_x: f64 = f.iter().map(|&i| m.positions()[i as usize].x).sum();
            f.map(|i| {
                if centroid_x > 0.0 && m.positions()[i as usize].x == 0.0 {
                    *copy.entry(i).or_insert_with(|| {
                        positions.push(m.positions()[i as usize]);
                        (positions.len() - 1) as u32
                    })
                } else {
                    i
                }
            })
        })
        .collect();
    let mut out = Mesh::new(positions, faces).unwrap_or_default();
    out.recompute_normals();
    out
}

/// Renders one entry to PNG bytes, at `size` pixels per panel.
///
/// # Errors
/// An invalid recipe (a bug in the entry) or an encoder failure.
pub fn picture(entry: &Entry, size: u32) -> Result<Vec<u8>, String> {
    let recipe = Recipe::from_toml(entry.recipe).map_err(|e| format!("{}: {e}", entry.id))?;
    // The space deformations, to carry the controls (surface deformations move no space).
    let space =
        Recipe { deform: recipe.deform.iter().filter(|s| !s.is_surface()).cloned().collect(), ..Recipe::default() };
    let f = space.build().map_err(|e| format!("{}: {e}", entry.id))?;
    let base = entry.base.mesh();
    let apply = |mesh: &Mesh, r: &Recipe| {
        run::apply(mesh, r, r.adaptive.as_ref().map(AdaptiveParams::from_spec), || {})
            .map_err(|e| format!("{}: {e}", entry.id))
    };
    let (before, after, first) = match entry.left {
        Left::Base => {
            let after = apply(&base, &recipe)?;
            (base, after, 0)
        }
        Left::After(n) => {
            let n = n.min(recipe.deform.len());
            let part = |range: std::ops::Range<usize>| Recipe {
                deform: recipe.deform[range].to_vec(),
                adaptive: recipe.adaptive.clone(),
                ..Recipe::default()
            };
            let before = apply(&base, &part(0..n))?;
            let after = apply(&before, &part(n..recipe.deform.len()))?;
            (before, after, n.max(1))
        }
        Left::Recipe(text) => {
            let other = Recipe::from_toml(text).map_err(|e| format!("{}: {e}", entry.id))?;
            (apply(&base, &other)?, apply(&base, &recipe)?, 1)
        }
    };
    // The handles, as each role is drawn: references before, their deformed
    // counterparts after, tools carried by the deformation, anchors in both.
    let (mut rest, mut moved) = (Vec::new(), Vec::new());
    // A long session's many tools would hide the shape: draw controls for short recipes only.
    let shown = if recipe.deform.len() <= 8 && first == 0 { recipe.deform.len() } else { 0 };
    for h in recipe.deform.iter().take(shown).flat_map(Spec::handles) {
        let segments: Vec<(DVec3, DVec3)> = h.segments().into_iter().map(|[a, b]| (a, b)).collect();
        match h.role {
            Role::Reference => rest.extend(segments),
            Role::Deformed => moved.extend(segments),
            Role::Tool => {
                moved.extend(segments.iter().map(|(a, b)| (f.apply(*a), f.apply(*b))));
                rest.extend(segments);
            }
            Role::Anchor => {
                moved.extend(segments.iter().copied());
                rest.extend(segments);
            }
        }
    }
    let bbox = [before.bounding_box(), after.bounding_box()]
        .into_iter()
        .flatten()
        .chain(rest.iter().chain(&moved).map(|(a, b)| Aabb::new(*a, *b)))
        .reduce(|a, b| a.union(&b))
        .unwrap_or(Aabb::cube(DVec3::ZERO, 1.0));
    let cam = Camera::framing(bbox, entry.base.view(), size, size);
    // The parameter a sensitivity picture shows, marked where it is in each panel.
    let mark = |role: Role| -> Vec<(DVec3, DVec3)> {
        let Some(q) = entry.sensitivity else { return Vec::new() };
        let at = recipe.deform.first().into_iter().flat_map(Spec::handles).find_map(|h| match h.shape {
            spacewarp::handle::Shape::Lattice { points, .. } if h.role == role => points.get(q as usize).copied(),
            _ => None,
        });
        let r = 0.025 * bbox.size().max_element();
        at.map(|p| [DVec3::X, DVec3::Y, DVec3::Z].map(|e| (p - e * r, p + e * r)).to_vec()).unwrap_or_default()
    };
    let color_before = [0.55, 0.62, 0.72];
    let color_after = [0.85, 0.55, 0.35];
    let overlay = |segments| Overlay { segments, color: [230, 120, 20] };
    let edges = entry.base.edges();
    let colors = match entry.sensitivity {
        Some(q) => Some(sensitivity_colors(&f, q, &before).map_err(|e| format!("{}: {e}", entry.id))?),
        None => None,
    };
    let a = render(
        &[Layer {
            mesh: &before,
            color: color_before,
            colors: None,
            wireframe: entry.wireframe,
            edges: edges.as_deref(),
        }],
        &[overlay(rest), Overlay { segments: mark(Role::Reference), color: [200, 20, 60] }],
        &cam,
        Light::default(),
    );
    let b = render(
        &[Layer {
            mesh: &after,
            color: color_after,
            colors: colors.as_deref(),
            wireframe: entry.wireframe,
            edges: edges.as_deref(),
        }],
        &[overlay(moved), Overlay { segments: mark(Role::Deformed), color: [200, 20, 60] }],
        &cam,
        Light::default(),
    );
    png_bytes(&side_by_side(&[a, b]))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The index page.
#[must_use]
pub fn index_html(entries: &[&Entry]) -> String {
    let mut s = String::from(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>spacewarp gallery</title>\n<style>\nbody{font-family:system-ui,sans-serif;max-width:1700px;margin:2em auto;padding:0 1em;color:#222}\n.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(520px,1fr));gap:1.5em}\nfigure{margin:0}img{width:100%;border:1px solid #ccc}figcaption{font-size:.92em}\npre{background:#f4f4f4;padding:.5em;font-size:.8em;overflow:auto}\n</style></head><body>\n<h1>spacewarp gallery</h1>\n<p>Each technique of Angelidis &amp; Singh's survey <em>Space Deformations and their Application to Shape Modeling</em>, before (left) and after (right), with its control structure in orange. Regenerate with <code>spacewarp gallery DIR</code>.</p>\n<div class=\"grid\">\n",
    );
    for e in entries {
        s.push_str(&format!(
            "<figure id=\"{id}\"><img src=\"{id}.png\" alt=\"{title}\"><figcaption><strong>{title}</strong> — survey {cite}. {caption}<details><summary>recipe</summary><pre>{recipe}</pre></details></figcaption></figure>\n",
            id = e.id,
            title = html_escape(&e.title),
            cite = html_escape(&e.cite),
            caption = html_escape(&e.caption),
            recipe = html_escape(e.recipe),
        ));
    }
    s.push_str("</div>\n</body></html>\n");
    s
}

/// Writes every picture and the index into `dir`; `progress` is called after each picture.
///
/// # Errors
/// The first picture or file that fails.
pub fn write(
    dir: &Path,
    size: u32,
    only: Option<&str>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<&'static str>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create the folder: {e}", dir.display()))?;
    let all = entries()?;
    let entries: Vec<&Entry> = all.iter().filter(|e| only.is_none_or(|k| k == e.id)).collect();
    if entries.is_empty() {
        let ids: Vec<&str> = all.iter().map(|e| e.id).collect();
        return Err(format!("no gallery entry named `{}`: choose one of {}", only.unwrap_or(""), ids.join(", ")));
    }
    entries
        .par_iter()
        .map(|e| {
            let png = picture(e, size)?;
            spacewarp_mesh::io::write_atomic(&dir.join(format!("{}.png", e.id)), &png).map_err(|e| e.to_string())?;
            progress(e.id);
            Ok(())
        })
        .collect::<Result<Vec<()>, String>>()?;
    let html = index_html(&entries);
    spacewarp_mesh::io::write_atomic(&dir.join("index.html"), html.as_bytes()).map_err(|e| e.to_string())?;
    Ok(entries.iter().map(|e| e.id).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_gallery_table_reads_and_every_picture_has_its_own_name() {
        let all = entries().unwrap();
        assert!(all.len() >= 40, "{} entries", all.len());
        let mut ids: Vec<&str> = all.iter().map(|e| e.id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), all.len());
        for e in all {
            assert!(!e.title.is_empty() && e.cite.contains('§') && !e.caption.is_empty(), "{}", e.id);
            if let Left::After(n) = e.left {
                let len = Recipe::from_toml(e.recipe).unwrap().deform.len();
                assert!(n >= 1 && n < len, "examples/recipes/{}.toml: [gallery].left.after = {n} of {len}", e.id);
            }
        }
    }

    #[test]
    fn a_sensitivity_picture_colours_each_vertex_by_its_weight() {
        let text = recipe_text("ffd_airfoil").unwrap();
        let f = Recipe::from_toml(text).unwrap().build().unwrap();
        let (face, edges) = airfoil_face();
        assert!(!face.faces().is_empty() && edges.len() >= face.faces().len());
        let colors = sensitivity_colors(&f, 15, &face).unwrap();
        // Outside the lattice a vertex does not move: the map's first colour;
        // the most sensitive vertex gets its last.
        let (zero, one) = (field_color(0.0), field_color(1.0));
        let lattice = Aabb::new(DVec3::new(-0.05, -0.25, -0.05), DVec3::new(1.05, 0.25, 0.55));
        for (p, c) in face.positions().iter().zip(&colors) {
            if !lattice.contains(*p) {
                assert_eq!(*c, zero, "{p}");
            }
        }
        assert!(colors.contains(&one));
        assert!(sensitivity_colors(&f, 30, &face).unwrap_err().contains("past the 30 parameters"));
        let twist = Recipe::from_toml(recipe_text("twist").unwrap()).unwrap().build().unwrap();
        assert!(sensitivity_colors(&twist, 0, &face).unwrap_err().contains("not linear"));
        // The map runs from dark to light.
        let luminance = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        assert!((0..10)
            .all(|i| luminance(field_color(f64::from(i) / 10.0)) < luminance(field_color(f64::from(i + 1) / 10.0))));
    }

    #[test]
    fn the_survey_order_reads_sections_then_figures() {
        assert_eq!(survey_order("§2.1.1, figure 2 (Barr 1984)"), (vec![2, 1, 1], 2));
        assert_eq!(survey_order("§2.5.7 and §3.2, figures 30 and 34"), (vec![2, 5, 7], 3));
        assert!(survey_order("§1.1, eq. 3") < survey_order("§2.1.1, figure 1"));
        assert!(survey_order("§2.1.1, figure 2") < survey_order("§2.1.1, figure 10"));
        assert_eq!(survey_order("no section").0, vec![u32::MAX]);
    }

    #[test]
    fn a_wrong_gallery_table_is_named_with_its_field() {
        let text: &'static str = "[[deform]]\nkind = \"twist\"\nangle_deg = 10.0\n[gallery]\ntitle = \"T\"\ncite = \"§1\"\ncaption = \"C\"\nbase = \"cube\"\n";
        let e = entry("bad", text).unwrap_err();
        assert!(e.contains("examples/recipes/bad.toml") && e.contains("[gallery].base"), "{e}");
        let missing: &'static str = "[[deform]]\nkind = \"twist\"\nangle_deg = 10.0\n[gallery]\ntitle = \"T\"\ncite = \"§1\"\ncaption = \"C\"\nleft = { recipe = \"nowhere\" }\n";
        assert!(entry("bad", missing).unwrap_err().contains("nowhere"));
        assert!(entry("plain", "[[deform]]\nkind = \"twist\"\nangle_deg = 10.0\n").unwrap().is_none());
    }
}
