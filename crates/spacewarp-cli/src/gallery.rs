//! The gallery: every technique applied to the survey's shapes, before and after,
//! with its control structure drawn, and an index page.

use crate::render::{png_bytes, render, side_by_side, Camera, Layer, Light, Overlay, View};
use glam::DVec3;
use rayon::prelude::*;
use spacewarp::handle::Role;
use spacewarp::recipe::{Recipe, Spec};
use spacewarp::{Aabb, Deformation};
use spacewarp_mesh::adaptive::AdaptiveParams;
use spacewarp_mesh::run;
use spacewarp_mesh::{primitives, Mesh};
use std::path::Path;

/// The base shape of a gallery entry.
#[derive(Clone, Copy, Debug)]
pub enum Base {
    /// The survey's test shape, a superellipsoid along z.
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
}

/// One picture of the gallery.
#[derive(Clone, Copy, Debug)]
pub struct Entry {
    /// File stem and recipe name.
    pub id: &'static str,
    /// Title.
    pub title: &'static str,
    /// The survey's section and figure.
    pub cite: &'static str,
    /// What the picture shows.
    pub caption: &'static str,
    /// The recipe, as in `examples/recipes/ID.toml`.
    pub recipe: &'static str,
    /// The shape it deforms.
    pub base: Base,
    /// Draw the edges.
    pub wireframe: bool,
    /// What the left panel shows.
    pub left: Left,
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

macro_rules! recipe {
    ($id:literal) => {
        include_str!(concat!("../../../examples/recipes/", $id, ".toml"))
    };
}

/// Every entry, in the survey's order.
pub const ENTRIES: &[Entry] = &[
    Entry { id: "taper", title: "Taper", cite: "§2.1.1, figure 1 (Barr 1984)", caption: "The cross-section scales by r(z), linear from 1 to 0.3 along the axis.", recipe: recipe!("taper"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry { id: "twist", title: "Twist", cite: "§2.1.1, figure 2 (Barr 1984)", caption: "Rotation about the axis by θ(z), half a turn from bottom to top; volume is preserved.", recipe: recipe!("twist"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry { id: "bend", title: "Bend", cite: "§2.1.1, figure 3 (Barr 1984)", caption: "The axis becomes a 120° arc that keeps its length (the orange curve).", recipe: recipe!("bend"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry { id: "pinch", title: "Pinch", cite: "§2.1.2, figure 4 (Blanc 1994)", caption: "One transverse axis is scaled by a smooth shape function of z.", recipe: recipe!("pinch"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry { id: "mold", title: "Mold", cite: "§2.1.2, figure 5 (Blanc 1994)", caption: "The distance to the axis is scaled by 1 + 0.35 cos 4φ.", recipe: recipe!("mold"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry { id: "shear", title: "Shear", cite: "§2.1.2, figure 6 (Blanc 1994)", caption: "x slides by a smooth function of z; volume is preserved.", recipe: recipe!("shear"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry { id: "inflate", title: "Inflation", cite: "§2.1.3, eq. 4, figures 7–9 (Decaudin 1996)", caption: "A ball blown up inside the sphere's surface adds its volume as a lump; space outside keeps its volume (det J = 1).", recipe: recipe!("inflate"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "translate_deflector", title: "Translate deflector", cite: "§2.1.4, eq. 7 (Kurzion–Yagel 1997)", caption: "The ball's centre moves by t; the shape map is the inverse of eq. 7, solved exactly.", recipe: recipe!("translate_deflector"), base: Base::Plane, wireframe: true, left: Left::Base },
    Entry { id: "rotate_deflector", title: "Rotate deflector", cite: "§2.1.4, eq. 8 (Kurzion–Yagel 1997)", caption: "Every sphere about the centre turns rigidly, by 120° at the centre and 0 at the ball's surface.", recipe: recipe!("rotate_deflector"), base: Base::Plane, wireframe: true, left: Left::Base },
    Entry { id: "scale_deflector", title: "Scale deflector", cite: "§2.1.4, eq. 9 (Kurzion–Yagel 1997)", caption: "A magnifying glass: the middle of the ball grows by 1/(1 − s) = 2.5.", recipe: recipe!("scale_deflector"), base: Base::Plane, wireframe: true, left: Left::Base },
    Entry { id: "discontinuous_deflector", title: "Discontinuous deflector", cite: "§2.1.4, eq. 10, figure 10 (Kurzion–Yagel 1997)", caption: "Space is cut along the disk x = 0 inside the ball and the halves pulled apart; the plane, made of two pieces along x = 0, opens a slit.", recipe: recipe!("discontinuous_deflector"), base: Base::CutPlane, wireframe: true, left: Left::Base },
    Entry { id: "twister", title: "Twister", cite: "§2.1.5, eq. 11–12 (Llamas et al. 2003)", caption: "A screw motion from one frame to another (60° about y and a slide), weighted by cos² of the distance to the frame's origin.", recipe: recipe!("twister"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
    Entry {
        id: "chang_rockwood",
        title: "Generalized de Casteljau",
        cite: "§2.2.1, eq. 13–14, figure 11 (Chang–Rockwood 1994)",
        caption: "Four knot frames along the axis (left, the rest axis): their centres make the control polygon of the bent axis, their handles turn and scale the sections (right, in orange), blended by eq. 14.",
        recipe: recipe!("chang_rockwood"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "chang_rockwood_rigid",
        title: "Generalized de Casteljau on rigid maps",
        cite: "§2.2.1, figure 12",
        caption: "Three knot frames, each turned from the last, interpolated as screws: Barr's bend and twist are special cases of this recursion, here combined.",
        recipe: recipe!("chang_rockwood_rigid"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "axial",
        title: "Axial deformation",
        cite: "§2.2.2, eq. 15–17 (Lazarus et al. 1994)",
        caption: "An initially curved reference axis (left) and its deformed copy (right): each point keeps its coordinates in the axis's rotation-minimising frame at its closest point, so the shape follows the new curve without twisting at its inflection.",
        recipe: recipe!("axial"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "skeleton",
        title: "Skeleton-driven dynamic deformation",
        cite: "§2.2.4 (Capell et al. 2002)",
        caption: "Two bones in an elastic lattice (finite elements on its cells, implicit Euler). The upper bone swings 70° in a third of a second and stops; this is the frame just after the stop, the flesh still lagging behind the bone before it settles into the static pose.",
        recipe: recipe!("skeleton"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "surface_axial",
        title: "Axial deformation along a surface",
        cite: "§2.2.2 (Crespin 1999)",
        caption: "A coarse sheet under the sphere as the reference (left) is curled down (right): every point keeps its offset from its closest point on the sheet, in the sheet's frames blended across its triangles, and rides along.",
        recipe: recipe!("surface_axial"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "blendeform",
        title: "Blendeforming",
        cite: "§2.2.3, eq. 18–19, figure 13 (Mason–Wyvill 2001)",
        caption: "Two parallel planes and one height point pushing the streamlines along z (orange: its bundle). Left: a height of 0.8, above d_max = 3√3/16, and the lower plane passes through the upper one. Right: 0.32, below d_max: however they bend, the planes never meet.",
        recipe: recipe!("blendeform"),
        base: Base::TwoPlanes,
        wireframe: false,
        left: Left::Recipe(recipe!("blendeform_foldover")),
    },
    Entry {
        id: "blendeform_curve",
        title: "Blendeforming with a control curve",
        cite: "§2.2.3, figure 14",
        caption: "A control curve across the plane with height and radial control points: the heights rise and the radius of influence widens along it, interpolated between its points, and the bundle of streamlines stays foldover-free.",
        recipe: recipe!("blendeform_curve"),
        base: Base::Plane,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "soffd",
        title: "Surface-oriented FFD",
        cite: "§2.3.1, eq. 20–21, figure 15 (Singh–Kokkevis 2000)",
        caption: "A coarse reference surface bound around the shape (left) and its driver posed (right): the upper half bent over, the lower one bulged. Every point follows the driver's patch frames, weighted by 1/(1 + d^l) with its distance to each patch of the reference.",
        recipe: recipe!("soffd"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry { id: "sweeper_translate", title: "Sweeper: translation", cite: "§2.5.6, eq. 48–51, figure 27 (Angelidis et al. 2004)", caption: "A ball tool pulled out of the sphere: the inside of the tool moves rigidly, the coating of thickness λ follows smoothly, in steps that never fold.", recipe: recipe!("sweeper_translate"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "masked", title: "A masked gesture", cite: "§1.1, eq. 3 (the modeler's mask brush)", caption: "A grab pulls the sphere's side out under a mask painted over the upper half of the grabbed part: where the mask is 1 space stays, bit for bit; below it the pull acts fully, and between it fades.", recipe: recipe!("masked"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "compose", title: "A gesture: sweepers composed", cite: "§1.1, eq. 1; §2.5.6", caption: "A grab as the modeler records it: one sweeper per frame of the drag, the tool following the mouse along a bent path.", recipe: recipe!("compose"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "sweeper_rotate", title: "Sweeper: rotation", cite: "§2.5.6, eq. 56–57, figure 27", caption: "The tool turns 70° about an axis below it and bends the top of the sphere over.", recipe: recipe!("sweeper_rotate"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "sweeper_scale", title: "Sweeper: scaling", cite: "§2.5.6, eq. 53–54, figure 27", caption: "The tool grows by a factor 1.8 about its centre, on the sphere's surface.", recipe: recipe!("sweeper_scale"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "sweeper_mesh", title: "Sweeper with a mesh tool", cite: "§2.5.6 (mesh tools)", caption: "A closed triangle mesh (a cube) as the tool: φ follows the signed distance to its surface.", recipe: recipe!("sweeper_mesh"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "sweepers", title: "Simultaneous sweepers with a mirror", cite: "§2.5.6, eq. 60–62, figure 28", caption: "Two tools and their mirror images by the plane x = 0, blended by eq. 60.", recipe: recipe!("sweepers"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "sweepers_additive", title: "Additive blending of sweepers", cite: "§2.5.6, eq. 59, figure 29", caption: "The same two overlapping pulls added as in eq. 59: where the tools overlap the motion doubles (compare the normalised blending below).", recipe: recipe!("sweepers_additive"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "sweepers_normalized", title: "Normalised blending of sweepers", cite: "§2.5.6, eq. 60, figure 29", caption: "Eq. 60 normalises the weights where the tools overlap: the pull keeps its length.", recipe: recipe!("sweepers_normalized"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "swirl", title: "Swirl", cite: "§2.5.7, eq. 64, figure 31 (Angelidis et al. 2004)", caption: "A rotation of 120° about an axis through c, fading with the distance to c: every sphere about c turns rigidly, so volume is preserved exactly.", recipe: recipe!("swirl"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "swirling_sweeper", title: "Swirling-sweeper", cite: "§2.5.7, eq. 65–67, figures 32–33", caption: "A pull made of 8 swirls on a circle, in 7 steps (eq. 67): the shape gets thinner as it stretches, its volume constant.", recipe: recipe!("swirling_sweeper"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry { id: "swirling_sweeper_3", title: "Swirling-sweeper with 3 swirls", cite: "§2.5.7, figure 32", caption: "With only 3 swirls on the circle, their discrete number shows.", recipe: recipe!("swirling_sweeper_3"), base: Base::Sphere, wireframe: false, left: Left::Base },
    Entry {
        id: "ffd",
        title: "Free-form deformation",
        cite: "§2.4.1, eq. 22–23, figure 16 (Sederberg–Parry 1986)",
        caption: "A 3×3×3 Bernstein lattice whose control points are moved: the top layer shifted and lifted, the middle corners pulled in.",
        recipe: recipe!("ffd"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "ffd_bspline",
        title: "FFD with cubic B-splines",
        cite: "§2.4.1 (Griessmair–Purgathofer 1989)",
        caption: "A 6×6×8 lattice of uniform cubic B-splines: four control points pushed out move only the spans around them.",
        recipe: recipe!("ffd_bspline"),
        base: Base::Superellipsoid,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "effd",
        title: "Extended FFD",
        cite: "§2.4.2, eq. 24, figure 17 (Coquillart 1990)",
        caption: "Nine curved cells of 4³ control points hug the sphere's top, joined where they share corners; the central cell's upper points pushed down, the side cells' raised: an imprint.",
        recipe: recipe!("effd"),
        base: Base::SphereTop,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "sffd",
        title: "FFD on a lattice of arbitrary topology",
        cite: "§2.4.4 (MacCracken–Joy 1996)",
        caption: "27 hexahedra and a pyramid on top, refined twice by volumetric subdivision (the pyramid's apex makes type-4 cells); the eight inner control points are moved: the upper four raised and turned, the lower four drawn in.",
        recipe: recipe!("sffd"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "sfd",
        title: "Scalar-field guided deformation",
        cite: "§2.4.5, eq. 25–32, figure 18 (Hua–Qin 2004)",
        caption: "The sphere's vertices ride the level sets of a field morphing from the sphere's signed distance to a cube's; eq. 31 keeps the motion close to the neighbours' mean velocity.",
        recipe: recipe!("sfd"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "smooth",
        title: "Smoothing within dabs",
        cite: "beyond the survey (Taubin 1995; the modeler's smoothing brush)",
        caption: "Left: a mold of 32 lobes ridges the sphere. Right: three dabs down its front fair the ridges there with Taubin's λ|μ steps, without the shrinkage of Laplacian smoothing; away from the dabs no vertex moves.",
        recipe: recipe!("smooth"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::After(1),
    },
    Entry {
        id: "dmffd_repaired",
        title: "Foldover repair",
        cite: "§2.4.3 (Gain–Dodgson 2001), §2.5.1",
        caption: "Left: one direct-manipulation FFD pushing the top down and the bottom up past each other folds space, and the surface passes through itself. Right: split recursively into halves that pass the Gain–Dodgson test, the same constraints are met without a fold.",
        recipe: recipe!("dmffd_repaired"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Recipe(recipe!("dmffd_folding")),
    },
    Entry {
        id: "dmffd_space_time",
        title: "Space-time direct manipulation",
        cite: "§2.5.1, eq. 38 (Borrel–Bechmann 1991)",
        caption: "Timed constraints on the top of the sphere: up by 0.5 at t = 0.3, up and aside at t = 0.7, the bottom held at t = 0.5. The control vectors vary in time through a basis vanishing at t0 and tf, so the animation starts and ends on the sphere; this is the frame t = 0.4.",
        recipe: recipe!("dmffd_space_time"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "scodef",
        title: "Simple constrained deformations",
        cite: "§2.5.2, eq. 39–42, figures 19–20 (Borrel–Rappoport 1994)",
        caption: "Four point constraints, each moving its point by its vector with a radius of influence (circles); eq. 42 solves for the weights so that every constrained point lands exactly, and space beyond the spheres stays.",
        recipe: recipe!("scodef"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "rbf",
        title: "Radial basis functions",
        cite: "beside §2.5.2 (thin plate spline with an affine part; PyGeM's RBF)",
        caption: "Eleven control points: the box's corners held, the poles pulled apart and slid sideways, the +x equator pushed in. The interpolant meets every image exactly and carries affine motions exactly; unlike scodef it reaches all of space.",
        recipe: recipe!("rbf"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "idw",
        title: "Inverse distance weighting",
        cite: "beside §2.5.3 (Shepard 1968; PyGeM's IDW)",
        caption: "Ten control points, two of them moved (arrows), power 3: each point of space takes the mean of their motions weighted by 1/d³, so the moved points land exactly and the surface between flattens around each control point, the mark of Shepard's method.",
        recipe: recipe!("idw"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "dffd",
        title: "Dirichlet free-form deformation",
        cite: "§2.5.3, eq. 43, figure 20 (Moccozet–Magnenat-Thalmann 1997, Farin 1990)",
        caption: "Thirteen control points placed freely; left, the Voronoi cells that serve as the lattice (cut at the sphere's box). Right: four of them moved (arrows), each point of space following their vectors through its Sibson coordinates, made smooth by Farin's cubic construction.",
        recipe: recipe!("dffd"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "iffd",
        title: "Implicit free-form deformations",
        cite: "§2.5.4, eq. 44–45, figures 21–22 (Crespin 1999)",
        caption: "Three skeletons — a point, a segment and a curve — each a field modulating a translation, blended by the profile γ of eq. 45 so that the deformation stays continuous where the fields end.",
        recipe: recipe!("iffd"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "wires",
        title: "Wires",
        cite: "§2.5.5, figures 23 and 26 (Singh–Fiume 1998)",
        caption: "Two reference curves on the sphere (left) and their wires (right): one is pulled up into an arch, the other left in place holds the surface as an anchor (influence blending, m = 4).",
        recipe: recipe!("wires"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry {
        id: "wires_product",
        title: "Wires: two blendings at a crossing",
        cite: "§2.5.5, figures 24–25 (Singh–Fiume 1998)",
        caption: "Two crossing wires lifted by 0.3 over a plane. Left: weights |Δp_i|^m, m = 2 (figure 24); creases run along the diagonals, where the closest point jumps from one reference curve to the other. Right: weights Π_{j≠i} |Δp_j|^−m, m = −2 (figure 25), defined even where a wire leaves a point in place — which then holds it: only the neighbourhood both wires reach rises.",
        recipe: recipe!("wires_product"),
        base: Base::Plane,
        wireframe: false,
        left: Left::Recipe(recipe!("wires_displacement")),
    },
    Entry {
        id: "sweepers_crossing",
        title: "Wires against simultaneous sweepers",
        cite: "§2.5.5–2.5.6, eq. 60, figure 28",
        caption: "The same lift at a crossing. Left: two wires, summed displacement magnitudes (figure 24), with creases along the diagonals. Right: simultaneous sweepers, small balls along the same curves each moved up by 0.3, blended by eq. 60: smooth at the crossing.",
        recipe: recipe!("sweepers_crossing"),
        base: Base::Plane,
        wireframe: false,
        left: Left::Recipe(recipe!("wires_displacement")),
    },
    Entry {
        id: "adaptive_twist",
        title: "Adaptive surface: a twisted U-shape",
        cite: "§3.2, figure 35",
        caption: "Eighteen twists of 10° with the mesh refined and decimated between them; the sharp edges keep finer, elongated triangles.",
        recipe: recipe!("adaptive_twist"),
        base: Base::UShape,
        wireframe: true,
        left: Left::Base,
    },
    Entry {
        id: "double_punch",
        title: "Adaptive surface: two punches",
        cite: "§3.2, figure 36",
        caption: "Left, after a small punch: fine triangles in and around its dent. Right: a wide punch pressed onto the same place has flattened the dent, and its decimation has coarsened them (675 faces over the dent, then 217). Tools not drawn, as in the survey.",
        recipe: recipe!("double_punch"),
        base: Base::SphereTop,
        wireframe: true,
        left: Left::After(1),
    },
    Entry {
        id: "octopus",
        title: "Many simple gestures",
        cite: "§2.5.7 and §3.2, figures 30 and 34",
        caption: "A modeling session of 52 gestures from a sphere: swirling-sweeper pulls make the head and eight curling tentacles, two sweepers the eyes; the adaptive surface keeps the sampling even and the pulls keep the volume.",
        recipe: recipe!("octopus"),
        base: Base::Sphere,
        wireframe: false,
        left: Left::Base,
    },
    Entry { id: "blend", title: "Generic blending", cite: "§1.1, eq. 3", caption: "A twist weighted towards the top and a bend towards the bottom, applied simultaneously.", recipe: recipe!("blend"), base: Base::Superellipsoid, wireframe: false, left: Left::Base },
];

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
        }
    }

    fn view(self) -> View {
        match self {
            Self::Plane | Self::CutPlane => View { azimuth_deg: -60.0, elevation_deg: 35.0 },
            Self::TwoPlanes => View { azimuth_deg: -60.0, elevation_deg: 12.0 },
            Self::SphereTop => View { azimuth_deg: -60.0, elevation_deg: 55.0 },
            _ => View::default(),
        }
    }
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
    let space = Recipe {
        deform: recipe.deform.iter().filter(|s| !s.is_surface()).cloned().collect(),
        adaptive: None,
        start: None,
        mask: Vec::new(),
    };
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
                start: None,
                mask: Vec::new(),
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
    let color_before = [0.55, 0.62, 0.72];
    let color_after = [0.85, 0.55, 0.35];
    let overlay = |segments| Overlay { segments, color: [230, 120, 20] };
    let a = render(
        &[Layer { mesh: &before, color: color_before, wireframe: entry.wireframe }],
        &[overlay(rest)],
        &cam,
        Light::default(),
    );
    let b = render(
        &[Layer { mesh: &after, color: color_after, wireframe: entry.wireframe }],
        &[overlay(moved)],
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
pub fn index_html(entries: &[Entry]) -> String {
    let mut s = String::from(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>spacewarp gallery</title>\n<style>\nbody{font-family:system-ui,sans-serif;max-width:1700px;margin:2em auto;padding:0 1em;color:#222}\n.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(520px,1fr));gap:1.5em}\nfigure{margin:0}img{width:100%;border:1px solid #ccc}figcaption{font-size:.92em}\npre{background:#f4f4f4;padding:.5em;font-size:.8em;overflow:auto}\n</style></head><body>\n<h1>spacewarp gallery</h1>\n<p>Each technique of Angelidis &amp; Singh's survey <em>Space Deformations and their Application to Shape Modeling</em>, before (left) and after (right), with its control structure in orange. Regenerate with <code>spacewarp gallery DIR</code>.</p>\n<div class=\"grid\">\n",
    );
    for e in entries {
        s.push_str(&format!(
            "<figure id=\"{id}\"><img src=\"{id}.png\" alt=\"{title}\"><figcaption><strong>{title}</strong> — survey {cite}. {caption}<details><summary>recipe</summary><pre>{recipe}</pre></details></figcaption></figure>\n",
            id = e.id,
            title = html_escape(e.title),
            cite = html_escape(e.cite),
            caption = html_escape(e.caption),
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
    let entries: Vec<&Entry> = ENTRIES.iter().filter(|e| only.is_none_or(|k| k == e.id)).collect();
    if entries.is_empty() {
        let ids: Vec<&str> = ENTRIES.iter().map(|e| e.id).collect();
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
    let html = index_html(&entries.iter().map(|e| **e).collect::<Vec<_>>());
    spacewarp_mesh::io::write_atomic(&dir.join("index.html"), html.as_bytes()).map_err(|e| e.to_string())?;
    Ok(entries.iter().map(|e| e.id).collect())
}
