//! Recipes: serde descriptions of deformations, built into `Box<dyn Deformation>`,
//! and the registry of every kind.
//!
//! A recipe is a list of `[[deform]]` tables applied in order (composition,
//! eq. 1). Each table names its technique by `kind`; vectors are arrays, angles
//! are in degrees (`_deg`), lengths in the shape's units. The kinds written in
//! a canonical frame (Barr's, Blanc's, Decaudin's and Kurzion–Yagel's, Twister,
//! Chang–Rockwood's and blendeforming) accept an optional `placement` that puts
//! that frame anywhere in space, and the axial ones an `axis` ("x", "y" or "z")
//! that maps the canonical e_z onto a world axis by a cyclic permutation (for
//! "x": x→y, y→z, z→x). The others are written in world coordinates already
//! (their points, curves, lattices and tools are placed where they are given),
//! and refuse `placement` as an unknown field.
//!
//! Every kind is one line of the registry (`registry.rs`: [`Spec`],
//! [`KINDS`], [`CATALOGUE`]); its parameters (`point::TwistSpec`, …), their
//! conversion into the technique ([`KindSpec::build`]) and its handles
//! ([`KindSpec::handles`]) live beside the technique, in the technique's file,
//! and its family re-exports them with it. The two kinds that combine others,
//! `blend` and `compose`, are specified in `combine.rs` here. This file holds
//! the document: `[[deform]]`, `[start]`, `[adaptive]`, reading and errors.
//!
//! ```
//! use spacewarp::{Deformation, recipe::Recipe};
//! use glam::DVec3;
//! let recipe = Recipe::from_toml(r#"
//!     [[deform]]
//!     kind = "twist"
//!     range = [0.0, 1.0]
//!     angle_deg = 90.0
//! "#)?;
//! let f = recipe.build()?;
//! assert!((f.apply(DVec3::new(1.0, 0.0, 1.0)) - DVec3::new(0.0, 1.0, 1.0)).length() < 1e-12);
//! # Ok::<(), spacewarp::recipe::RecipeError>(())
//! ```

use crate::combine::Compose;
use crate::handle::Handle;
pub use crate::spec::CurveName;
use crate::{Deformation, ParamError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

mod combine;
mod fields;
mod registry;

pub use combine::{BlendSpec, ComposeSpec, FalloffName, RadialWeightSpec, WeightSpec};
pub use fields::Field;
pub(crate) use registry::techniques;
pub use registry::{kind_info, KindInfo, ParamInfo, Spec, CATALOGUE, KINDS};

pub use crate::kind::{Files, KindSpec, MeshData};

/// A recipe file: the deformations, applied in order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Recipe {
    /// The deformations, first to last (eq. 1).
    pub deform: Vec<Spec>,
    /// Refine and decimate the mesh between the steps (survey §3.2); meshes only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSpec>,
    /// The shape the recipe starts from, when it carries one (a modeling
    /// session does): `spacewarp apply` deforms it when no input is given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<StartSpec>,
    /// The mask a modeling session paints its next gestures with (the
    /// modeler's mask brush; see [`crate::mask`]). `spacewarp apply` does not
    /// use it: each gesture's entry carries the mask it was made with.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mask: Vec<crate::mask::MaskOpSpec>,
    /// `[gallery]`: how `spacewarp gallery` draws an example recipe (its
    /// title, citation, caption and base shape, read by the command line).
    /// Deforming ignores it, and the schema leaves it out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(skip)]
    pub gallery: Option<toml::Table>,
}

/// The `[start]` table: the shape a recipe starts from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum StartSpec {
    /// `[start.icosphere]`: a subdivided icosahedron on a sphere (the
    /// survey's modeling sessions start from a sphere, §3).
    Icosphere {
        /// Radius (> 0, default 1).
        #[serde(default = "default_radius")]
        radius: f64,
        /// Subdivision level, 0–8 (level 5 has 10 242 vertices, 6 has 40 962).
        level: u32,
    },
    /// `start = { file = "shape.obj" }`: a mesh file, relative to the recipe.
    File(String),
}

fn default_radius() -> f64 {
    1.0
}

impl StartSpec {
    /// The deepest icosphere level a recipe may ask for (655 362 vertices).
    pub const MAX_LEVEL: u32 = 8;

    /// Checks the parameters.
    ///
    /// # Errors
    /// A radius that is not finite and positive, or a level above [`Self::MAX_LEVEL`].
    pub fn validate(&self) -> Result<(), ParamError> {
        match self {
            Self::Icosphere { radius, level } => {
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(ParamError::invalid(
                        "start.icosphere.radius",
                        format!("must be finite and > 0, got {radius}"),
                    ));
                }
                if *level > Self::MAX_LEVEL {
                    return Err(ParamError::invalid(
                        "start.icosphere.level",
                        format!("must be at most {}, got {level}", Self::MAX_LEVEL),
                    ));
                }
                Ok(())
            }
            Self::File(f) if f.is_empty() => Err(ParamError::invalid("start.file", "must name a mesh file")),
            Self::File(_) => Ok(()),
        }
    }
}

/// The `[adaptive]` table: the adaptive surface's parameters (survey §3.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSpec {
    /// L_max: the longest edge allowed after each step (length, > 0).
    pub edge_max: f64,
    /// L_min: edges shorter may be collapsed (default edge_max / 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_min: Option<f64>,
    /// θ_max: split when the normals of an edge differ by more (degrees, default 20).
    #[serde(default = "default_angle_max")]
    pub angle_max_deg: f64,
    /// θ_min: collapse only when the normals differ by less (degrees, default 5).
    #[serde(default = "default_angle_min")]
    pub angle_min_deg: f64,
    /// The most faces the surface may have (default 10 000 000, about 2 GB):
    /// a step whose refinement would pass it is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_faces: Option<usize>,
    /// The most faces one step's refinement may make (default 1 000 000; two
    /// a split): past it the step is refused. A gesture's steps are small;
    /// raise it for one large step on a coarse mesh.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_faces: Option<usize>,
    /// The farthest one step may carry a point along its path (length,
    /// default 32 edge_max): a twist that carries points farther is applied
    /// as that many equal smaller twists, the surface updated after each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub travel_max: Option<f64>,
}

fn default_angle_max() -> f64 {
    20.0
}

fn default_angle_min() -> f64 {
    5.0
}

/// Why a recipe could not be read or built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecipeError {
    /// The text is not a valid recipe (syntax, unknown kind or field, wrong type).
    /// The message names the line and column.
    #[error("{0}")]
    Parse(String),
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
}

/// The largest recipe text read: a recipe names large meshes by file, so
/// anything bigger is refused before parsing (the TOML parser holds the whole
/// document, many times the text's size).
pub const MAX_RECIPE_BYTES: usize = 16 << 20;

/// A TOML error as "TOML parse error at line L, column C: what", its source
/// line shown only when short (a generated line can be megabytes long).
fn parse_message(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => with_position(text, span.start, e.message().trim_end()),
        None => e.message().to_string(),
    }
}

/// A clearer message for an entry of valid TOML that its kind refuses (an
/// unknown variant, a wrong type): the kind's fields are read through the
/// entry's `kind` tag, which loses the parser's position, so the entry is
/// read again as its kind's parameters alone, for the field's path and the
/// line of its value. `None` when no entry fails that way.
fn entry_message(text: &str) -> Option<String> {
    let value: toml::Table = toml::from_str(text).ok()?;
    let entries = value.get("deform")?.as_array()?;
    for (i, entry) in entries.iter().enumerate() {
        let mut table = entry.as_table()?.clone();
        let Some(toml::Value::String(kind)) = table.remove("kind") else { continue };
        let Err((path, message)) = Spec::check_fields(&kind, toml::Value::Table(table)) else { continue };
        let field = if path == "." { format!("deform[{i}]") } else { format!("deform[{i}].{path}") };
        let doc = toml_edit::ImDocument::parse(text).ok()?;
        let entry = doc.get("deform").and_then(|d| d.get(i));
        let span = entry.and_then(|e| field_span(e, &path)).or_else(|| entry.and_then(toml_edit::Item::span));
        let message = format!("`{field}`: {message}");
        return Some(match span {
            Some(span) => with_position(text, span.start, &message),
            None => message,
        });
    }
    None
}

/// Where in the text the value at `path` (`a.b[2]`) of `item` lies.
fn field_span(item: &toml_edit::Item, path: &str) -> Option<std::ops::Range<usize>> {
    let mut at = item;
    let mut span = item.span();
    for part in path.split('.') {
        let (key, indices) = part.split_once('[').map_or((part, ""), |(k, rest)| (k, rest));
        if !key.is_empty() {
            at = at.get(key)?;
            span = at.span().or(span);
        }
        for index in indices.split('[').filter(|s| !s.is_empty()) {
            let n: usize = index.trim_end_matches(']').parse().ok()?;
            at = at.get(n)?;
            span = at.span().or(span);
        }
    }
    span
}

/// `message` after "TOML parse error at line L, column C" of byte `start`,
/// with its source line when short.
fn with_position(text: &str, start: usize, message: &str) -> String {
    let mut start = start.min(text.len());
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let before = &text[..start];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    let source = text[line_start..].lines().next().unwrap_or("");
    if source.chars().count() <= 120 {
        format!("TOML parse error at line {line}, column {column}\n  | {source}\n{message}")
    } else {
        format!("TOML parse error at line {line}, column {column}: {message}")
    }
}

impl Recipe {
    /// Parses a recipe from TOML text.
    ///
    /// # Errors
    /// [`RecipeError::Parse`] with the line, column and what is wrong.
    pub fn from_toml(text: &str) -> Result<Self, RecipeError> {
        if text.len() > MAX_RECIPE_BYTES {
            return Err(RecipeError::Parse(format!(
                "the recipe is {} bytes; at most {MAX_RECIPE_BYTES} are read (put large meshes in files the recipe names)",
                text.len()
            )));
        }
        toml::from_str(text)
            .map_err(|e| RecipeError::Parse(entry_message(text).unwrap_or_else(|| parse_message(text, &e))))
    }

    /// The recipe as TOML text.
    ///
    /// # Errors
    /// [`RecipeError::Parse`] if a value cannot be written (a NaN, say).
    pub fn to_toml(&self) -> Result<String, RecipeError> {
        toml::to_string(self).map_err(|e| RecipeError::Parse(e.to_string()))
    }

    /// The recipe as stages: runs of space deformations composed (eq. 1), and
    /// the surface deformations (SFD) between them, in order.
    ///
    /// # Errors
    /// The first invalid parameter, with its path.
    pub fn stages(&self) -> Result<Vec<Stage>, ParamError> {
        let mut out: Vec<Stage> = Vec::new();
        let mut run: Vec<Box<dyn Deformation>> = Vec::new();
        for (i, s) in self.deform.iter().enumerate() {
            let at = |e: ParamError| e.at(&format!("deform[{i}]"));
            if let Some(surface) = s.surface() {
                if !run.is_empty() {
                    out.push(Stage::Space(Compose::new(std::mem::take(&mut run))));
                }
                out.push(Stage::Surface(surface.map_err(at)?));
            } else {
                run.push(s.build().map_err(at)?);
            }
        }
        if !run.is_empty() {
            out.push(Stage::Space(Compose::new(run)));
        }
        Ok(out)
    }

    /// Whether some deformation needs the surface (an SFD).
    #[must_use]
    pub fn needs_surface(&self) -> bool {
        self.deform.iter().any(Spec::is_surface)
    }

    /// The composition of the recipe's deformations.
    ///
    /// # Errors
    /// The first invalid parameter, with its path (`deform[2].tool.radius`).
    pub fn build(&self) -> Result<Compose, ParamError> {
        let parts = self
            .deform
            .iter()
            .enumerate()
            .map(|(i, s)| s.build().map_err(|e| e.at(&format!("deform[{i}]"))))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Compose::new(parts))
    }

    /// The inverse of the recipe's composition: its entries' inverses, last
    /// first (f = f_n ∘ … ∘ f_1, so f⁻¹ = f_1⁻¹ ∘ … ∘ f_n⁻¹).
    ///
    /// # Errors
    /// The first invalid parameter, or `deform[i]` for the first entry that
    /// has no inverse.
    pub fn build_inverse(&self) -> Result<Compose, ParamError> {
        let mut parts = Vec::with_capacity(self.deform.len());
        for (i, s) in self.deform.iter().enumerate().rev() {
            let f = s.build().map_err(|e| e.at(&format!("deform[{i}]")))?;
            let inv = f.inverse().ok_or_else(|| {
                ParamError::invalid(
                    &format!("deform[{i}]"),
                    format!("`{}` has no inverse here, so the recipe cannot be inverted", s.kind()),
                )
            })?;
            parts.push(inv);
        }
        Ok(Compose::new(parts))
    }

    /// Every entry's handles, in world coordinates (see [`crate::handle`]).
    #[must_use]
    pub fn handles(&self) -> Vec<Handle> {
        self.deform.iter().flat_map(Spec::handles).collect()
    }

    /// Replaces every mesh tool given by `file` with its `vertices` and `faces`,
    /// read by `load` (this crate reads no files; the command line passes a
    /// loader that resolves paths relative to the recipe).
    ///
    /// # Errors
    /// The first file that `load` cannot read, as [`RecipeError::Parse`];
    /// also a recipe that names a text file (a `.prm`), which needs [`Recipe::load_files`].
    pub fn load_mesh_tools<F>(&mut self, load: F) -> Result<(), RecipeError>
    where
        F: FnMut(&str) -> Result<(Vec<[f64; 3]>, Vec<[u32; 3]>), String>,
    {
        self.load_files(load, |f| Err(format!("{f}: this caller reads no text files")))
    }

    /// Reads what the recipe names by file: mesh tools through `mesh`, PyGeM
    /// `.prm` files of FFDs through `text` (which returns the file's contents).
    ///
    /// # Errors
    /// The first file that cannot be read or parsed, naming it.
    pub fn load_files<M, T>(&mut self, mesh: M, text: T) -> Result<(), RecipeError>
    where
        M: FnMut(&str) -> Result<(Vec<[f64; 3]>, Vec<[u32; 3]>), String>,
        T: FnMut(&str) -> Result<String, String>,
    {
        struct Loader<M, T>(M, T);
        impl<M, T> Files for Loader<M, T>
        where
            M: FnMut(&str) -> Result<(Vec<[f64; 3]>, Vec<[u32; 3]>), String>,
            T: FnMut(&str) -> Result<String, String>,
        {
            fn mesh(&mut self, path: &str) -> Result<MeshData, String> {
                (self.0)(path)
            }
            fn text(&mut self, path: &str) -> Result<String, String> {
                (self.1)(path)
            }
        }
        let mut files = Loader(mesh, text);
        self.deform.iter_mut().try_for_each(|s| s.load_files(&mut files)).map_err(RecipeError::Parse)
    }

    /// The JSON Schema of recipes.
    #[must_use]
    pub fn json_schema() -> schemars::schema::RootSchema {
        schemars::schema_for!(Recipe)
    }
}

/// A stage of a recipe (see [`Recipe::stages`]).
#[derive(Debug)]
pub enum Stage {
    /// Space deformations, composed.
    Space(Compose),
    /// A deformation of a surface's vertices.
    Surface(Box<dyn crate::SurfaceDeformation>),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructors_and_recipes_name_their_own_fields() {
        use crate::math::profile::ProfileShape;
        assert_eq!(crate::point::Twist::new(0.0, 1.0, f64::NAN, ProfileShape::Linear).unwrap_err().field(), "angle");
        assert_eq!(crate::point::Bend::new(0.0, 1.0, f64::NAN).unwrap_err().field(), "angle");
        assert_eq!(crate::point::Mold::new(2, 0.1, f64::NAN).unwrap_err().field(), "phase");
        let bad = Recipe::from_toml("[[deform]]\nkind = \"twist\"\nangle_deg = nan").unwrap();
        assert_eq!(bad.build().unwrap_err().field(), "deform[0].angle_deg");
    }

    #[test]
    fn errors_name_the_field() {
        let bad = |text: &str| Recipe::from_toml(text).unwrap().build().unwrap_err().field().to_string();
        assert_eq!(bad("[[deform]]\nkind = \"twist\"\nrange = [1.0, 0.0]\nangle_deg = 1.0"), "deform[0].range");
        assert_eq!(
            bad("[[deform]]\nkind = \"twist\"\nangle_deg = 1.0\n[[deform]]\nkind = \"inflate\"\ncenter = [0.0,0.0,0.0]\ntool = { shape = \"sphere\", radius = -1.0 }"),
            "deform[1].tool.radius"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"translate_deflector\"\ncenter = [0.0,0.0,0.0]\nradius = 1.0\ntranslation = [1.0, 0.0, 0.0]"),
            "deform[0].translation"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"twist\"\nangle_deg = 1.0\nplacement = { rotation_axis = [0.0, 0.0, 0.0] }"),
            "deform[0].placement.rotation_axis"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"blend\"\nweights = [1.0]\nchildren = [{ kind = \"bend\", angle_deg = 1.0, range = [2.0, 2.0] }]"),
            "deform[0].children[0].range"
        );
    }

    #[test]
    fn parse_errors_name_the_line() {
        let e = Recipe::from_toml("[[deform]]\nkind = \"twirl\"\nangle_deg = 1.0").unwrap_err();
        assert!(e.to_string().contains("twirl") && e.to_string().contains("line"), "{e}");
        let e = Recipe::from_toml("[[deform]]\nkind = \"twist\"\nangle_deg = 1.0\nspin = 2").unwrap_err();
        assert!(e.to_string().contains("spin"), "{e}");
        let e = Recipe::from_toml("[[deform]]\nkind = \"twist\"\n").unwrap_err();
        assert!(e.to_string().contains("angle_deg"), "{e}");
        let e = Recipe::from_toml("[[deform]]\nkind = \"twist\"\nangle_deg = nan").unwrap();
        assert!(matches!(e.build(), Err(ParamError::NotFinite { .. })));
    }

    /// A value that the entry's kind refuses is named by its field and the
    /// line of the value, not by the entry's first line.
    #[test]
    fn a_bad_value_names_its_field_and_its_line() {
        let cases = [
            ("[[deform]]\nkind = \"twist\"\naxis = \"q\"\nrange = [0.0, 1.0]\nangle_deg = 9\n", 3, "deform[0].axis"),
            ("[[deform]]\nkind = \"twist\"\naxis = \"z\"\nrange = [0.0, 1.0]\nangle_deg = \"x\"\n", 5, "deform[0].angle_deg"),
            (
                "[[deform]]\nkind = \"twist\"\nangle_deg = 1.0\n\n[[deform]]\nkind = \"inflate\"\ncenter = [0.0, 0.0, 0.0]\ntool = { shape = \"sphere\", radius = \"big\" }\n",
                8,
                "deform[1].tool",
            ),
            ("[[deform]]\nkind = \"taper\"\nrange = [0.0, 1.0]\nscale = [1.0, 2.0, 3.0]\n", 4, "deform[0].scale"),
        ];
        for (text, line, field) in cases {
            let e = Recipe::from_toml(text).unwrap_err().to_string();
            assert!(e.starts_with(&format!("TOML parse error at line {line}, column ")), "{e}");
            assert!(e.contains(&format!("`{field}")), "{e}");
        }
    }

    #[test]
    fn schema_lists_every_kind() {
        let s = serde_json::to_string(&Recipe::json_schema()).unwrap();
        for k in KINDS {
            assert!(s.contains(&format!("\"{k}\"")), "{k}");
        }
        // KINDS is exactly the schema's list of variants, and `kind()` agrees with serde.
        let v = serde_json::to_value(Recipe::json_schema()).unwrap();
        let names: Vec<String> = v["definitions"]["Spec"]["oneOf"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["properties"]["kind"]["enum"][0].as_str().unwrap().to_string())
            .collect();
        assert_eq!(names, KINDS);
    }
}
