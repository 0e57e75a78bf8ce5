//! The registry: one line a kind, making [`Spec`], [`KINDS`], [`CATALOGUE`]
//! and every dispatch on a kind; and the catalogue's description of each kind
//! and its parameters, read from the spec's own documentation.

use super::combine::{BlendSpec, ComposeSpec};
use crate::handle::Handle;
use crate::kind::{Files, KindSpec};
use crate::{blend, curve, lattice, point, surface};
use crate::{Deformation, ParamError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
/// A line reads `Variant(family::ItsSpec => family::Technique) = "name",
/// "§section", "summary";`; the command line's `registry` test then names every
/// file a new kind still lacks (example recipe, its gallery table, README row,
/// re-exports).
macro_rules! registry {
    ($($variant:ident($spec:ty => $family:ident::$ty:ident) = $name:literal, $section:literal, $summary:literal;)*) => {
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

        /// The technique of every kind, which the crate root re-exports (STYLE's
        /// flat API, `spacewarp::Twist`): a kind's registry line is its root
        /// re-export too.
        pub(crate) mod techniques {
            $(pub use crate::$family::$ty;)*
        }

        /// Every recipe kind, in the survey's order (the names [`Spec::kind`] returns).
        pub const KINDS: &[&str] = &[$($name),*];

        /// Every recipe kind, with its section, summary and parameters.
        pub const CATALOGUE: &[KindInfo] = &[
            $(KindInfo { name: $name, section: $section, summary: $summary, technique: concat!(stringify!($family), "::", stringify!($ty)), schema: schema_of::<$spec> },)*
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
            pub(super) fn check_fields(kind: &str, fields: toml::Value) -> Result<(), (String, String)> {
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
    Twist(point::TwistSpec => point::Twist) = "twist", "§2.1.1, figure 2", "Barr twist: rotation about the axis by an angle growing along it";
    Taper(point::TaperSpec => point::Taper) = "taper", "§2.1.1, figure 1", "Barr taper: scaling across the axis by a function along it";
    Bend(point::BendSpec => point::Bend) = "bend", "§2.1.1, figure 3", "Barr bend: the part `range` of the axis bent onto a circular arc";
    Pinch(point::PinchSpec => point::Pinch) = "pinch", "§2.1.2, figure 4", "Blanc pinch: a taper of the first transverse axis only";
    Mold(point::MoldSpec => point::Mold) = "mold", "§2.1.2, figure 5", "Blanc mold: radial scale by 1 + amplitude·cos(lobes·(φ − phase))";
    Shear(point::ShearSpec => point::Shear) = "shear", "§2.1.2, figure 6", "Blanc shear: translation of the first transverse axis by a function along the axis";
    Inflate(point::InflateSpec => point::Inflate) = "inflate", "§2.1.3, eq. 4–5", "Decaudin inflation: a star-convex tool blown up at `center`";
    TranslateDeflector(point::TranslateDeflectorSpec => point::TranslateDeflector) = "translate_deflector", "§2.1.4, eq. 7", "Kurzion–Yagel translate deflector";
    RotateDeflector(point::RotateDeflectorSpec => point::RotateDeflector) = "rotate_deflector", "§2.1.4, eq. 8", "Kurzion–Yagel rotate deflector";
    ScaleDeflector(point::ScaleDeflectorSpec => point::ScaleDeflector) = "scale_deflector", "§2.1.4, eq. 9", "Kurzion–Yagel scale deflector";
    DiscontinuousDeflector(point::DiscontinuousDeflectorSpec => point::DiscontinuousDeflector) = "discontinuous_deflector", "§2.1.4, eq. 10", "Kurzion–Yagel discontinuous deflector: space cut along a disk";
    Twister(point::TwisterSpec => point::Twister) = "twister", "§2.1.5, eq. 11–12", "Llamas et al.'s Twister: weighted screw motions between frames";
    Blend(BlendSpec => combine::Blend) = "blend", "§1.1, eq. 3", "Generic blending: p + Σ w_i(p)(f_i(p) − p)";
    Compose(ComposeSpec => combine::Compose) = "compose", "§1.1, eq. 1", "Composition as one entry: the children applied in order (the modeler writes each gesture so)";
    ChangRockwood(curve::ChangRockwoodSpec => curve::ChangRockwood) = "chang_rockwood", "§2.2.1, eq. 13–14", "Chang–Rockwood generalized de Casteljau: frames at knots along the axis";
    Axial(curve::AxialSpec => curve::Axial) = "axial", "§2.2.2, eq. 15–17", "Axial deformation: space follows a curved reference axis onto its deformed copy";
    SurfaceAxial(surface::SurfaceAxialSpec => surface::SurfaceAxial) = "surface_axial", "§2.2.2 (Crespin)", "Axial deformation along a reference surface: space follows a mesh onto its deformed copy";
    Blendeform(curve::BlendeformSpec => curve::Blendeform) = "blendeform", "§2.2.3, eq. 18–19", "Blendeforming: streamlines that never cross, amplitudes below d_max";
    Skeleton(curve::SkeletonDrivenSpec => curve::SkeletonLattice) = "skeleton", "§2.2.4", "Skeleton-driven dynamic deformation: an elastic lattice over posed bones, simulated frame by frame";
    Soffd(surface::SoffdSpec => surface::Soffd) = "soffd", "§2.3.1, eq. 20–21", "Surface-oriented FFD: a coarse reference surface and its posed driver";
    Smooth(surface::SmoothSpec => surface::Smooth) = "smooth", "§3, beyond the survey (Taubin 1995)", "Taubin's λ|μ smoothing of a surface within dabs; meshes only";
    Sweeper(blend::SweeperSpec => blend::Sweeper) = "sweeper", "§2.5.6, eq. 46–58", "Sweeper: a tool swept by a motion, in foldover-free steps";
    Sweepers(blend::SweepersSpec => blend::Sweepers) = "sweepers", "§2.5.6, eq. 59–62", "Simultaneous sweepers, with an optional mirror plane";
    Swirl(blend::SwirlSpec => blend::Swirl) = "swirl", "§2.5.7, eq. 64", "Swirl: a volume-preserving local rotation";
    SwirlingSweeper(blend::SwirlingSweeperSpec => blend::SwirlingSweeper) = "swirling_sweeper", "§2.5.7, eq. 65–71", "Swirling-sweeper: pulls `from` by `translate`, preserving volume";
    Ffd(lattice::FfdSpec => lattice::Ffd) = "ffd", "§2.4.1, eq. 22–23", "Free-form deformation: a lattice of control vectors on a box; reads PyGeM `.prm` files";
    Effd(lattice::EffdSpec => lattice::Effd) = "effd", "§2.4.2, eq. 24", "Extended FFD: hexahedral cells placed anywhere, each a tricubic Bézier FFD";
    Sffd(lattice::SffdSpec => lattice::Sffd) = "sffd", "§2.4.4", "FFD with lattices of arbitrary topology: cells of any shape refined by volumetric subdivision";
    Sfd(lattice::SfdSpec => lattice::Sfd) = "sfd", "§2.4.5, eq. 25–32", "Scalar-field guided deformation: vertices ride an animated field's level sets; meshes only";
    Dmffd(blend::DmffdSpec => blend::Repaired) = "dmffd", "§2.5.1, eq. 33–36; §2.4.3", "Direct manipulation of FFD: point constraints, split into foldover-free steps";
    DmffdSpaceTime(blend::DmffdSpaceTimeSpec => blend::DmffdSpaceTime) = "dmffd_space_time", "§2.5.1, eq. 38", "Space-time DMFFD: timed constraints, the shapes at t0 and tf untouched; the frame at `time`";
    Scodef(blend::ScodefSpec => blend::Scodef) = "scodef", "§2.5.2, eq. 39–42", "Simple constrained deformations: point constraints with radii of influence";
    Rbf(blend::RbfSpec => blend::Rbf) = "rbf", "§2.5.2 (beside scodef)", "Radial basis functions with an affine part: control points moved to their images (PyGeM's RBF, six kernels)";
    Idw(blend::IdwSpec => blend::Idw) = "idw", "§2.5.3 (beside DFFD)", "Inverse distance weighting: space follows the control points' motions by Shepard's weights (PyGeM's IDW)";
    Dffd(blend::DffdSpec => blend::Dffd) = "dffd", "§2.5.3, eq. 43", "Dirichlet FFD: control points anywhere, Sibson coordinates in their Voronoi diagram";
    Iffd(blend::IffdSpec => blend::Iffd) = "iffd", "§2.5.4, eq. 44–45", "Implicit free-form deformations: skeleton fields modulating transformations";
    Wires(blend::WiresSpec => blend::Wires) = "wires", "§2.5.5", "Wires: reference and wire curves with radii, blended by influence, displacement or product weights";
}

impl Spec {
    /// Whether this entry is of `kind`, or holds an entry of it (a blend's or a
    /// composition's children, at any depth).
    #[must_use]
    pub fn uses(&self, kind: &str) -> bool {
        self.kind() == kind
            || match self {
                Self::Blend(b) => b.children.iter().any(|c| c.uses(kind)),
                Self::Compose(c) => c.children.iter().any(|c| c.uses(kind)),
                _ => false,
            }
    }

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
