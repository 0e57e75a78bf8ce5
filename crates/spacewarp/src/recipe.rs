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
//! Every kind is one line of the registry below ([`Spec`], [`KINDS`],
//! [`CATALOGUE`]); its parameters, their conversion into the technique
//! ([`KindSpec::build`]) and its handles ([`KindSpec::handles`]) live beside
//! the technique, in its family's `spec.rs`.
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

pub use crate::blend::dffd::{ContinuityName, DffdSpec, GradientsName};
pub use crate::blend::dmffd::{DmffdBasisName, DmffdSpaceTimeSpec, DmffdSpec, RepairName};
pub use crate::blend::idw::{IdwSpec, IdwWeightsName};
pub use crate::blend::iffd::{IffdBlendingName, IffdFieldSpec, IffdSpec, SkeletonSpec};
pub use crate::blend::rbf::{KernelName, RbfSpec};
pub use crate::blend::scodef::ScodefSpec;
pub use crate::blend::sweeper::SweeperSpec;
pub use crate::blend::sweepers::{MirrorSpec, SweepersSpec, ToolMotionSpec};
pub use crate::blend::swirling_sweeper::{SwirlSpec, SwirlingSweeperSpec};
pub use crate::blend::wires::{LocatorSpec, WireBlendingName, WireSpec, WiresSpec};
use crate::combine::{Blend, Compose, ConstantWeight, RadialWeight, WeightField};
pub use crate::curve::axial::{AxialSpec, FrameMethodName};
pub use crate::curve::blendeform::{BlendCurveSpec, BlendProfileName, BlendeformSpec, StreamlinesName};
pub use crate::curve::chang_rockwood::{ChangRockwoodSpec, KnotFrameSpec, RecursionName};
pub use crate::curve::skeleton::{BoneSpec, KeyPoseSpec, SkeletonDrivenSpec};
use crate::error::{finite, finite3, positive};
use crate::handle::Handle;
pub use crate::lattice::basis::BasisName;
pub use crate::lattice::effd::EffdSpec;
pub use crate::lattice::ffd::FfdSpec;
pub use crate::lattice::sfd::{SfdFieldSpec, SfdSpec};
pub use crate::lattice::sffd::SffdSpec;
use crate::math::falloff::Falloff;
pub use crate::point::bend::BendSpec;
pub use crate::point::deflector::discontinuous::DiscontinuousDeflectorSpec;
pub use crate::point::deflector::rotate::RotateDeflectorSpec;
pub use crate::point::deflector::scale::ScaleDeflectorSpec;
pub use crate::point::deflector::translate::TranslateDeflectorSpec;
pub use crate::point::deflector::DeflectorMap;
pub use crate::point::inflate::InflateSpec;
pub use crate::point::mold::MoldSpec;
pub use crate::point::pinch::PinchSpec;
pub use crate::point::shear::ShearSpec;
pub use crate::point::taper::TaperSpec;
pub use crate::point::twist::TwistSpec;
pub use crate::point::twister::{TwistSpecOfTwister, TwisterSpec};
pub use crate::spec::CurveName;
pub use crate::surface::axial_surface::SurfaceAxialSpec;
pub use crate::surface::smooth::SmoothSpec;
pub use crate::surface::soffd::SoffdSpec;
use crate::{Deformation, ParamError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub use crate::kind::{Files, KindSpec, MeshData};
pub use crate::motion::{Factor, MotionSpec, RotateMotion, ScaleMotion};
pub use crate::tool::ToolSpec;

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

/// One kind of the catalogue: its name, where the survey describes it, what it
/// does, and its parameters (from the spec's own documentation).
#[derive(Clone, Copy, Debug)]
pub struct KindInfo {
    /// The name written as `kind = "…"`.
    pub name: &'static str,
    /// The survey's section, equations and figures.
    pub section: &'static str,
    /// What it does, in one line.
    pub summary: &'static str,
    /// The library's type that does the work, as `family::Type` (a
    /// technique's family re-exports it, and so does the crate's root).
    pub technique: &'static str,
    schema: fn() -> schemars::schema::RootSchema,
}

/// One parameter of a kind.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// The field's name in a recipe.
    pub name: String,
    /// Whether a recipe must give it.
    pub required: bool,
    /// Its default, as JSON, when it has one.
    pub default: Option<String>,
    /// What it is, with its unit and allowed values.
    pub doc: String,
}

impl KindInfo {
    /// The kind's parameters, in the order the spec declares them.
    #[must_use]
    pub fn params(&self) -> Vec<ParamInfo> {
        let root = (self.schema)();
        let Some(object) = root.schema.object.as_deref() else {
            return Vec::new();
        };
        object
            .properties
            .iter()
            .map(|(name, s)| {
                let meta = match s {
                    schemars::schema::Schema::Object(o) => o.metadata.as_deref(),
                    schemars::schema::Schema::Bool(_) => None,
                };
                ParamInfo {
                    name: name.clone(),
                    required: object.required.contains(name),
                    default: meta.and_then(|m| m.default.as_ref()).map(ToString::to_string),
                    doc: meta.and_then(|m| m.description.clone()).unwrap_or_default(),
                }
            })
            .collect()
    }

    /// The JSON Schema of the kind's table.
    #[must_use]
    pub fn schema(&self) -> schemars::schema::RootSchema {
        (self.schema)()
    }
}

fn schema_of<T: JsonSchema>() -> schemars::schema::RootSchema {
    schemars::schema_for!(T)
}

/// The kind named `name`, if there is one.
#[must_use]
pub fn kind_info(name: &str) -> Option<&'static KindInfo> {
    CATALOGUE.iter().find(|k| k.name == name)
}

/// The registry: one line per kind makes its [`Spec`] variant, its name in
/// [`KINDS`], its [`CATALOGUE`] entry and every dispatch on it, exhaustively.
/// A line reads `Variant(ItsSpec => family::Technique) = "name", "§section",
/// "summary";`; the command line's `registry` test then names every file a new
/// kind still lacks (example recipe, gallery table, README row, re-export,
/// benchmark, fuzz seed).
macro_rules! registry {
    ($($variant:ident($spec:ty => $technique:path) = $name:literal, $section:literal, $summary:literal;)*) => {
        /// One deformation of a recipe, named by `kind`.
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
        #[serde(tag = "kind")]
        pub enum Spec {
            $(
                #[doc = concat!($summary, " (survey ", $section, ").")]
                #[serde(rename = $name)]
                $variant($spec),
            )*
        }

        /// Every recipe kind, in the survey's order (the names [`Spec::kind`] returns).
        pub const KINDS: &[&str] = &[$($name),*];

        /// Every recipe kind, with its section, summary and parameters.
        pub const CATALOGUE: &[KindInfo] = &[
            $(KindInfo { name: $name, section: $section, summary: $summary, technique: stringify!($technique), schema: schema_of::<$spec> },)*
        ];

        impl Spec {
            /// The kind's name, as written in recipes.
            #[must_use]
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => $name,)*
                }
            }

            /// Reads `fields` (an entry without its `kind`) as the parameters
            /// of `kind`: the path of the field at fault and what is wrong.
            fn check_fields(kind: &str, fields: toml::Value) -> Result<(), (String, String)> {
                match kind {
                    $($name => serde_path_to_error::deserialize::<_, $spec>(fields)
                        .map(|_| ())
                        .map_err(|e| (e.path().to_string(), e.inner().to_string().trim_end().to_string())),)*
                    _ => Ok(()),
                }
            }

            fn as_kind(&self) -> &dyn KindSpec {
                match self {
                    $(Self::$variant(s) => s,)*
                }
            }

            fn as_kind_mut(&mut self) -> &mut dyn KindSpec {
                match self {
                    $(Self::$variant(s) => s,)*
                }
            }
        }
    };
}

registry! {
    Twist(TwistSpec => point::Twist) = "twist", "§2.1.1, figure 2", "Barr twist: rotation about the axis by an angle growing along it";
    Taper(TaperSpec => point::Taper) = "taper", "§2.1.1, figure 1", "Barr taper: scaling across the axis by a function along it";
    Bend(BendSpec => point::Bend) = "bend", "§2.1.1, figure 3", "Barr bend: the part `range` of the axis bent onto a circular arc";
    Pinch(PinchSpec => point::Pinch) = "pinch", "§2.1.2, figure 4", "Blanc pinch: a taper of the first transverse axis only";
    Mold(MoldSpec => point::Mold) = "mold", "§2.1.2, figure 5", "Blanc mold: radial scale by 1 + amplitude·cos(lobes·(φ − phase))";
    Shear(ShearSpec => point::Shear) = "shear", "§2.1.2, figure 6", "Blanc shear: translation of the first transverse axis by a function along the axis";
    Inflate(InflateSpec => point::Inflate) = "inflate", "§2.1.3, eq. 4–5", "Decaudin inflation: a star-convex tool blown up at `center`";
    TranslateDeflector(TranslateDeflectorSpec => point::TranslateDeflector) = "translate_deflector", "§2.1.4, eq. 7", "Kurzion–Yagel translate deflector";
    RotateDeflector(RotateDeflectorSpec => point::RotateDeflector) = "rotate_deflector", "§2.1.4, eq. 8", "Kurzion–Yagel rotate deflector";
    ScaleDeflector(ScaleDeflectorSpec => point::ScaleDeflector) = "scale_deflector", "§2.1.4, eq. 9", "Kurzion–Yagel scale deflector";
    DiscontinuousDeflector(DiscontinuousDeflectorSpec => point::DiscontinuousDeflector) = "discontinuous_deflector", "§2.1.4, eq. 10", "Kurzion–Yagel discontinuous deflector: space cut along a disk";
    Twister(TwisterSpec => point::Twister) = "twister", "§2.1.5, eq. 11–12", "Llamas et al.'s Twister: weighted screw motions between frames";
    Blend(BlendSpec => combine::Blend) = "blend", "§1.1, eq. 3", "Generic blending: p + Σ w_i(p)(f_i(p) − p)";
    Compose(ComposeSpec => combine::Compose) = "compose", "§1.1, eq. 1", "Composition as one entry: the children applied in order (the modeler writes each gesture so)";
    ChangRockwood(ChangRockwoodSpec => curve::ChangRockwood) = "chang_rockwood", "§2.2.1, eq. 13–14", "Chang–Rockwood generalized de Casteljau: frames at knots along the axis";
    Axial(AxialSpec => curve::Axial) = "axial", "§2.2.2, eq. 15–17", "Axial deformation: space follows a curved reference axis onto its deformed copy";
    SurfaceAxial(SurfaceAxialSpec => surface::SurfaceAxial) = "surface_axial", "§2.2.2 (Crespin)", "Axial deformation along a reference surface: space follows a mesh onto its deformed copy";
    Blendeform(BlendeformSpec => curve::Blendeform) = "blendeform", "§2.2.3, eq. 18–19", "Blendeforming: streamlines that never cross, amplitudes below d_max";
    Skeleton(SkeletonDrivenSpec => curve::SkeletonLattice) = "skeleton", "§2.2.4", "Skeleton-driven dynamic deformation: an elastic lattice over posed bones, simulated frame by frame";
    Soffd(SoffdSpec => surface::Soffd) = "soffd", "§2.3.1, eq. 20–21", "Surface-oriented FFD: a coarse reference surface and its posed driver";
    Smooth(SmoothSpec => surface::Smooth) = "smooth", "§3, beyond the survey (Taubin 1995)", "Taubin's λ|μ smoothing of a surface within dabs; meshes only";
    Sweeper(SweeperSpec => blend::Sweeper) = "sweeper", "§2.5.6, eq. 46–58", "Sweeper: a tool swept by a motion, in foldover-free steps";
    Sweepers(SweepersSpec => blend::Sweepers) = "sweepers", "§2.5.6, eq. 59–62", "Simultaneous sweepers, with an optional mirror plane";
    Swirl(SwirlSpec => blend::Swirl) = "swirl", "§2.5.7, eq. 64", "Swirl: a volume-preserving local rotation";
    SwirlingSweeper(SwirlingSweeperSpec => blend::SwirlingSweeper) = "swirling_sweeper", "§2.5.7, eq. 65–71", "Swirling-sweeper: pulls `from` by `translate`, preserving volume";
    Ffd(FfdSpec => lattice::Ffd) = "ffd", "§2.4.1, eq. 22–23", "Free-form deformation: a lattice of control vectors on a box; reads PyGeM `.prm` files";
    Effd(EffdSpec => lattice::Effd) = "effd", "§2.4.2, eq. 24", "Extended FFD: hexahedral cells placed anywhere, each a tricubic Bézier FFD";
    Sffd(SffdSpec => lattice::Sffd) = "sffd", "§2.4.4", "FFD with lattices of arbitrary topology: cells of any shape refined by volumetric subdivision";
    Sfd(SfdSpec => lattice::Sfd) = "sfd", "§2.4.5, eq. 25–32", "Scalar-field guided deformation: vertices ride an animated field's level sets; meshes only";
    Dmffd(DmffdSpec => blend::Repaired) = "dmffd", "§2.5.1, eq. 33–36; §2.4.3", "Direct manipulation of FFD: point constraints, split into foldover-free steps";
    DmffdSpaceTime(DmffdSpaceTimeSpec => blend::SpaceTime) = "dmffd_space_time", "§2.5.1, eq. 38", "Space-time DMFFD: timed constraints, the shapes at t0 and tf untouched; the frame at `time`";
    Scodef(ScodefSpec => blend::Scodef) = "scodef", "§2.5.2, eq. 39–42", "Simple constrained deformations: point constraints with radii of influence";
    Rbf(RbfSpec => blend::Rbf) = "rbf", "§2.5.2 (beside scodef)", "Radial basis functions with an affine part: control points moved to their images (PyGeM's RBF, six kernels)";
    Idw(IdwSpec => blend::Idw) = "idw", "§2.5.3 (beside DFFD)", "Inverse distance weighting: space follows the control points' motions by Shepard's weights (PyGeM's IDW)";
    Dffd(DffdSpec => blend::Dffd) = "dffd", "§2.5.3, eq. 43", "Dirichlet FFD: control points anywhere, Sibson coordinates in their Voronoi diagram";
    Iffd(IffdSpec => blend::Iffd) = "iffd", "§2.5.4, eq. 44–45", "Implicit free-form deformations: skeleton fields modulating transformations";
    Wires(WiresSpec => blend::Wires) = "wires", "§2.5.5", "Wires: reference and wire curves with radii, blended by influence, displacement or product weights";
}

impl Spec {
    /// The validated deformation.
    ///
    /// # Errors
    /// The first invalid parameter, with its field path; a surface kind (SFD),
    /// which moves a mesh's vertices and is no space deformation.
    pub fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        self.as_kind().build()
    }

    /// The control structure in world coordinates (see [`crate::handle`]).
    #[must_use]
    pub fn handles(&self) -> Vec<Handle> {
        self.as_kind().handles()
    }

    /// Whether this kind moves a surface's vertices rather than space.
    #[must_use]
    pub fn is_surface(&self) -> bool {
        self.as_kind().is_surface()
    }

    /// The surface deformation of a surface kind, `None` for space kinds.
    #[must_use]
    pub fn surface(&self) -> Option<Result<Box<dyn crate::SurfaceDeformation>, ParamError>> {
        self.as_kind().surface()
    }

    /// Reads what the spec names by file.
    ///
    /// # Errors
    /// The first file that cannot be read or parsed, naming it.
    pub fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.as_kind_mut().load_files(files)
    }
}

/// A falloff's name in a recipe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FalloffName {
    /// cos²(πx/2), eq. 12.
    #[default]
    Cos2,
    /// (1 − x²)^exponent, eq. 7–9.
    Poly,
    /// 1 − 10x³ + 15x⁴ − 6x⁵, eq. 46.
    Smooth,
    /// 1/(1 + x^exponent), eq. 20.
    InversePower,
}

/// A weight of a blend: a number, or a radial field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum WeightSpec {
    /// A constant weight.
    Constant(f64),
    /// falloff(‖p − center‖ / radius).
    Radial(RadialWeightSpec),
}

/// A radial weight field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RadialWeightSpec {
    /// Centre of the field.
    pub center: [f64; 3],
    /// Radius: the falloff's unit of distance (> 0).
    pub radius: f64,
    /// "cos2" (default), "poly", "smooth" or "inverse_power".
    #[serde(default)]
    pub falloff: FalloffName,
    /// Exponent of "poly" (default 2) and "inverse_power" (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exponent: Option<f64>,
}

/// Parameters of `kind = "blend"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BlendSpec {
    /// The deformations to blend.
    pub children: Vec<Spec>,
    /// One weight per child.
    pub weights: Vec<WeightSpec>,
    /// Divide the weights by their sum at every point, a partition of unity (default false).
    #[serde(default)]
    pub normalize: bool,
}

impl KindSpec for BlendSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        if self.children.len() != self.weights.len() {
            return Err(ParamError::invalid(
                "weights",
                format!("give one weight per child: {} children, {} weights", self.children.len(), self.weights.len()),
            ));
        }
        if self.children.is_empty() {
            return Err(ParamError::invalid("children", "give at least one child"));
        }
        let mut children = Vec::with_capacity(self.children.len());
        for (i, (c, w)) in self.children.iter().zip(&self.weights).enumerate() {
            let f = c.build().map_err(|e| e.at(&format!("children[{i}]")))?;
            let w = weight(w).map_err(|e| e.at(&format!("weights[{i}]")))?;
            children.push((f, w));
        }
        Ok(Box::new(Blend::new(children, self.normalize)))
    }
    fn handles(&self) -> Vec<Handle> {
        self.children.iter().flat_map(Spec::handles).collect()
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.children.iter_mut().try_for_each(|c| c.load_files(files))
    }
}

/// Parameters of `kind = "compose"`: one entry made of several (eq. 1), as
/// the modeler writes a gesture (one child per frame of the drag).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ComposeSpec {
    /// A name for people (the modeler writes the gesture's tool); ignored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The space deformations, first to last (at least one).
    pub children: Vec<Spec>,
    /// L_max of the adaptive surface (§3.2) while this entry runs, in place
    /// of the `[adaptive]` table's (L_min scaled with it): the detail of
    /// one gesture. Without the adaptive surface it is not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_max: Option<f64>,
    /// Where the children may not move space: a mask's operations, in the
    /// order painted (`{ op = "paint", center, radius, strength = 1,
    /// hardness = 0.5 }`, `{ op = "erase", … }`, `{ op = "invert" }`). Each
    /// step f_k becomes p + (1 − m(p))(f_k(p) − p) ([`crate::mask`]): where
    /// the mask is 1 space stays, bit for bit. The modeler writes the mask
    /// its mask brush painted into every gesture made under it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mask: Vec<crate::mask::MaskOpSpec>,
}

impl KindSpec for ComposeSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        if self.children.is_empty() {
            return Err(ParamError::invalid("children", "give at least one child"));
        }
        if let Some(e) = self.edge_max {
            positive("edge_max", e)?;
        }
        let mut parts = Vec::with_capacity(self.children.len());
        for (i, c) in self.children.iter().enumerate() {
            if c.is_surface() {
                return Err(ParamError::invalid(
                    &format!("children[{i}]"),
                    format!("`{}` moves a surface's vertices, not space; put it beside the compose entry", c.kind()),
                ));
            }
            parts.push(c.build().map_err(|e| e.at(&format!("children[{i}]")))?);
        }
        let mask = crate::mask::mask_of(&self.mask)?;
        if mask.is_empty() {
            return Ok(Box::new(Compose::new(parts)));
        }
        Ok(Box::new(crate::mask::masked(Box::new(Compose::new(parts)), mask)))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h: Vec<Handle> = self.children.iter().flat_map(Spec::handles).collect();
        h.extend(crate::mask::handles(&self.mask));
        h
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.children.iter_mut().try_for_each(|c| c.load_files(files))
    }
}

#[cfg(test)]
mod compose_tests {
    use super::*;
    use glam::DVec3;

    /// A compose entry is eq. 1: its children applied in order, as if they
    /// were entries of their own; and its steps are the children's, so the
    /// adaptive surface splits between them.
    #[test]
    fn compose_is_its_children_in_order() {
        let text = |wrap: bool| {
            let twist = r#"{ kind = "twist", range = [-1.0, 1.0], angle_deg = 40.0 }"#;
            let bend = r#"{ kind = "bend", range = [0.0, 1.0], angle_deg = 30.0 }"#;
            if wrap {
                format!("[[deform]]\nkind = \"compose\"\nchildren = [{twist}, {bend}]\n")
            } else {
                format!("deform = [{twist}, {bend}]\n")
            }
        };
        let one = Recipe::from_toml(&text(true)).unwrap().build().unwrap();
        let two = Recipe::from_toml(&text(false)).unwrap().build().unwrap();
        for p in [DVec3::new(0.3, -0.2, 0.7), DVec3::new(-0.5, 0.4, -0.1)] {
            assert_eq!(one.apply(p), two.apply(p));
        }
        let f = &one.parts()[0];
        assert_eq!(f.as_stepped().map(crate::Stepped::step_count), Some(2));
        let empty = Recipe::from_toml("[[deform]]\nkind = \"compose\"\nchildren = []\n").unwrap();
        assert!(empty.build().unwrap_err().to_string().contains("deform[0].children"));
        let surface = Recipe::from_toml(
            "[[deform]]\nkind = \"compose\"\nchildren = [{ kind = \"sfd\", field = { type = \"offset\", tool = { shape = \"ball\", center = [0.0, 0.0, 0.0], radius = 1.0 }, offset = 0.1 } }]\n",
        )
        .unwrap();
        assert!(surface.build().unwrap_err().to_string().contains("deform[0].children[0]"));
    }
}

#[cfg(test)]
mod mask_tests {
    use super::*;
    use glam::DVec3;

    fn entry(mask: &str) -> String {
        format!(
            "[[deform]]\nkind = \"compose\"\nchildren = [{{ kind = \"twist\", range = [-1.0, 1.0], angle_deg = 60.0 }}]\n{mask}"
        )
    }

    /// A compose entry's mask holds space where it is 1, bit for bit, and
    /// leaves the children's map as it is where it is 0; a bad dab is named.
    #[test]
    fn a_masked_compose_holds_the_masked_part() {
        let plain = Recipe::from_toml(&entry("")).unwrap().build().unwrap();
        let text = entry("mask = [{ op = \"paint\", center = [0.5, 0.0, 0.5], radius = 0.4 }]\n");
        let recipe = Recipe::from_toml(&text).unwrap();
        assert_eq!(Recipe::from_toml(&recipe.to_toml().unwrap()).unwrap(), recipe);
        let masked = recipe.build().unwrap();
        // Within half the radius (the default hardness) the mask is 1.
        let held = DVec3::new(0.55, 0.05, 0.5);
        assert_eq!(masked.apply(held).to_array(), held.to_array());
        let free = DVec3::new(-0.5, 0.3, 0.2);
        assert_eq!(masked.apply(free).to_array(), plain.apply(free).to_array());
        let between = DVec3::new(0.5, 0.0, 0.82);
        let (p, q) = (masked.apply(between), plain.apply(between));
        assert!(p != between && p != q);
        let bad = Recipe::from_toml(&entry("mask = [{ op = \"paint\", center = [0.5, 0.0, 0.5], radius = -1.0 }]\n"));
        let e = bad.unwrap().build().unwrap_err().to_string();
        assert!(e.contains("deform[0].mask[0].radius"), "{e}");
        let unknown = Recipe::from_toml(&entry("mask = [{ op = \"blur\" }]\n")).unwrap_err().to_string();
        assert!(unknown.contains("mask"), "{unknown}");
    }
}

fn weight(w: &WeightSpec) -> Result<Box<dyn WeightField>, ParamError> {
    match w {
        WeightSpec::Constant(v) => Ok(Box::new(ConstantWeight(finite("", *v)?))),
        WeightSpec::Radial(r) => {
            let exponent = r.exponent.unwrap_or(2.0);
            let falloff = match r.falloff {
                FalloffName::Cos2 => Falloff::Cos2,
                FalloffName::Smooth => Falloff::Smooth,
                FalloffName::Poly => Falloff::Poly { exponent },
                FalloffName::InversePower => Falloff::InversePower { exponent },
            };
            Ok(Box::new(RadialWeight::new(finite3("center", r.center)?, r.radius, falloff)?))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::prm::Prm;
    use glam::DVec3;

    #[test]
    fn constructors_and_recipes_name_their_own_fields() {
        use crate::math::profile::Shape;
        assert_eq!(crate::point::Twist::new(0.0, 1.0, f64::NAN, Shape::Linear).unwrap_err().field(), "angle");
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
    fn mesh_tools_load_through_the_callback() {
        let text = "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"mesh\", file = \"cube.obj\" }\nlambda = 0.3\nmotion = { translate = [0.0, 0.0, 0.5] }";
        let mut r = Recipe::from_toml(text).unwrap();
        assert!(r.build().unwrap_err().to_string().contains("cube.obj"));
        r.load_mesh_tools(|name| {
            assert_eq!(name, "cube.obj");
            let v: Vec<[f64; 3]> =
                (0..8).map(|i| [f64::from(i & 1), f64::from((i >> 1) & 1), f64::from((i >> 2) & 1)]).collect();
            let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
            Ok((v, quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect()))
        })
        .unwrap();
        let f = r.build().unwrap();
        // The inside of the cube moves rigidly.
        assert!((f.apply(DVec3::new(0.5, 0.5, 0.5)) - DVec3::new(0.5, 0.5, 1.0)).length() < 1e-12);
        assert_eq!(f.apply(DVec3::new(5.0, 5.0, 5.0)), DVec3::new(5.0, 5.0, 5.0));
        let mut bad = Recipe::from_toml(text).unwrap();
        assert!(bad.load_mesh_tools(|_| Err("cube.obj: no such file".into())).is_err());
    }

    #[test]
    fn sweeper_errors_name_the_field() {
        let bad = |text: &str| Recipe::from_toml(text).unwrap().build().unwrap_err().field().to_string();
        let sweep =
            "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"ball\", center = [0.0, 0.0, 0.0], radius = 0.2 }\n";
        assert_eq!(bad(&format!("{sweep}motion = {{ translate = [0.0, 0.0, 5.0] }}\nsteps = 2")), "deform[0].steps");
        assert_eq!(
            bad(&format!("{sweep}lambda = -1.0\nmotion = {{ translate = [0.0, 0.0, 1.0] }}")),
            "deform[0].lambda"
        );
        assert_eq!(
            bad(&format!("{sweep}motion = {{ scale = {{ center = [0.0, 0.0, 0.0], factor = 0.0 }} }}")),
            "deform[0].motion.scale.factor[0]"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"ball\", center = [0.0, 0.0, 0.0], radius = 0.0 }\nmotion = { translate = [0.0, 0.0, 1.0] }"),
            "deform[0].tool.radius"
        );
        assert_eq!(
            bad("[[deform]]\nkind = \"swirling_sweeper\"\nfrom = [0.0, 0.0, 0.0]\ntranslate = [0.0, 0.0, 1.0]\nradius = 0.3\nswirls = 0"),
            "deform[0].swirls"
        );
        assert_eq!(bad("[[deform]]\nkind = \"sweepers\"\ntools = []"), "deform[0].tools");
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

    #[test]
    fn wire_recipes_take_holders_and_locators() {
        let text = |extra: &str| {
            format!(
                "[[deform]]\nkind = \"wires\"\n[[deform.wires]]\nreference = [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]\n\
                 wire = [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.3], [1.0, 0.0, 0.0]]\n{extra}"
            )
        };
        let held = Recipe::from_toml(&text("holder = [[-1.0, 0.5, 0.0], [0.0, 0.5, 0.0], [1.0, 0.2, 0.0]]")).unwrap();
        let f = held.build().unwrap();
        // The holder is 0.5 from the middle of R: a point 0.4 below moves, one 0.55 below does not.
        assert!(f.apply(DVec3::new(0.0, 0.0, -0.4)) != DVec3::new(0.0, 0.0, -0.4));
        assert_eq!(f.apply(DVec3::new(0.0, 0.0, -0.55)), DVec3::new(0.0, 0.0, -0.55));
        let located = Recipe::from_toml(&text(
            "radius = 0.3\nlocators = [{ t = 0.0, radius = 0.1 }, { t = 1.0, radius = 0.5, scale = 1.5 }]",
        ))
        .unwrap();
        assert!(located.build().is_ok());
        let bad = |extra: &str| Recipe::from_toml(&text(extra)).unwrap().build().unwrap_err().field().to_string();
        assert_eq!(bad(""), "deform[0].wires[0].radius");
        assert_eq!(bad("radius = 0.3\nlocators = [{ t = 2.0 }]"), "deform[0].wires[0].locators[0].t");
        assert_eq!(bad("holder = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]"), "deform[0].wires[0].holder");
    }

    #[test]
    fn ffd_recipes_build_and_name_bad_fields() {
        let r = Recipe::from_toml(
            "[[deform]]\nkind = \"ffd\"\norigin = [-1.0, -1.0, -1.0]\nlengths = [2.0, 2.0, 2.0]\n\
             control_points = [3, 3, 3]\ndisplacements = [[1, 1, 2, 0.0, 0.0, 0.25]]\n",
        )
        .unwrap();
        let f = r.build().unwrap();
        // The top centre control point moved up by a quarter of the box: the
        // centre of the top face moves by 2 · 0.25 · B_1(0.5)² B_2(1) = 0.125.
        let top = f.apply(DVec3::new(0.0, 0.0, 1.0));
        assert!((top - DVec3::new(0.0, 0.0, 1.125)).length() < 1e-12, "{top:?}");
        let bad = |text: &str| {
            let r = Recipe::from_toml(&format!("[[deform]]\nkind = \"ffd\"\n{text}")).unwrap();
            r.build().unwrap_err().field().to_string()
        };
        assert_eq!(bad("displacements = [[3, 0, 0, 0.1, 0.0, 0.0]]"), "deform[0].displacements[0][0]");
        assert_eq!(bad("displacements = [[0, 0.5, 0, 0.1, 0.0, 0.0]]"), "deform[0].displacements[0][1]");
        assert_eq!(bad("moved = [[0, 0, 0, 0.1, nan, 0.0]]"), "deform[0].moved[0][1]");
        assert_eq!(bad("lengths = [1.0, 0.0, 1.0]"), "deform[0].lengths[1]");
        assert_eq!(bad("basis = \"bspline\"\ndegree = 3\ncontrol_points = [4, 3, 4]"), "deform[0].control_points[1]");
        assert_eq!(bad("prm = \"box.prm\""), "deform[0].prm");
        assert_eq!(bad("basis = \"bspline\"\ncontrol_points = [1000, 1000, 1000]"), "deform[0].control_points");
    }

    #[test]
    fn moved_points_and_displacements_agree() {
        let text = |body: &str| {
            format!("[[deform]]\nkind = \"ffd\"\norigin = [0.0, 0.0, 0.0]\nlengths = [2.0, 1.0, 1.0]\nrotation_deg = [0.0, 0.0, 90.0]\n{body}")
        };
        // Control point (2, 1, 1) of a 3×3×3 box rotated 90° about z rests at
        // R·(2, 0.5, 0.5) = (−0.5, 2, 0.5); its box-x axis is world y.
        let a = Recipe::from_toml(&text("displacements = [[2, 1, 1, 0.1, 0.0, 0.0]]")).unwrap().build().unwrap();
        let b = Recipe::from_toml(&text("moved = [[2, 1, 1, -0.5, 2.2, 0.5]]")).unwrap().build().unwrap();
        for p in crate::testing::cloud(200, DVec3::new(-0.5, 1.0, 0.5), 0.5) {
            assert!((a.apply(p) - b.apply(p)).length() < 1e-12);
        }
    }

    #[test]
    fn a_prm_file_fills_the_spec() {
        let mut r = Recipe::from_toml("[[deform]]\nkind = \"ffd\"\nprm = \"box.prm\"\n").unwrap();
        let prm = Prm {
            control_points: [2, 3, 2],
            lengths: [1.0, 2.0, 1.0],
            origin: [0.5, 0.0, 0.0],
            rotation_deg: [0.0, 10.0, 0.0],
            mu: (0..12).map(|i| DVec3::new(0.0, 0.0, if i == 7 { 0.2 } else { 0.0 })).collect(),
        };
        let text = prm.to_text();
        r.load_files(
            |_| panic!("no mesh tools"),
            |file| if file == "box.prm" { Ok(text.clone()) } else { Err("?".into()) },
        )
        .unwrap();
        let Spec::Ffd(s) = &r.deform[0] else { panic!() };
        assert_eq!(s.control_points, Some([2, 3, 2]));
        assert_eq!(s.displacements, vec![[1.0, 0.0, 1.0, 0.0, 0.0, 0.2]]);
        let (f, g) = (r.build().unwrap(), prm.to_ffd().unwrap());
        for p in crate::testing::cloud(300, DVec3::new(1.0, 1.0, 0.5), 1.0) {
            assert_eq!(f.apply(p), g.apply(p));
        }
        // Box fields beside the file are refused.
        let mut both =
            Recipe::from_toml("[[deform]]\nkind = \"ffd\"\nprm = \"box.prm\"\norigin = [0.0, 0.0, 0.0]\n").unwrap();
        let e = both.load_files(|_| Err("?".into()), |_| Ok(text.clone())).unwrap_err();
        assert!(e.to_string().contains("`origin` cannot be given with `prm`"), "{e}");
    }
}
