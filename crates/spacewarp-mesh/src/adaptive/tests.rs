//! The whole surface under steps and sessions: the invariants after every step.

use super::fixtures::*;
use super::*;
use crate::primitives;
use proptest::prelude::*;

/// Replays gestures (kind, h, length) on a level-3 icosphere, checking the
/// invariants after every step.
fn replay(gestures: &[(u8, f64, f64, f64, f64)]) -> Result<(), String> {
    let sphere = primitives::icosphere(1.0, 3);
    let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.15)).map_err(|e| e.to_string())?;
    for &(kind, x, y, z, len) in gestures {
        let h = DVec3::new(x, y, z).normalize_or(DVec3::Z);
        let d = (h + DVec3::new(z, x, y) * 0.5).normalize() * len;
        let f = gesture(kind, h, d, 0.35);
        let stepped = f.as_stepped().ok_or("not stepped")?;
        for k in 0..stepped.step_count() {
            let step = stepped.step(k).ok_or("no step")?;
            am.step(step);
            invariants(&am, step.support().as_ref()).map_err(|e| format!("gesture of kind {kind}, step {k}: {e}"))?;
        }
    }
    Ok(())
}

proptest! {
    // A fixed seed: the same cases on every run (CI must not depend on luck);
    // change it locally to explore.
    #![proptest_config(ProptestConfig { cases: 12, rng_seed: proptest::test_runner::RngSeed::Fixed(20261213), ..ProptestConfig::default() })]
    #[test]
    fn every_step_keeps_the_surface_valid(g in proptest::collection::vec((0u8..3, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.1f64..0.6), 3)) {
        replay(&g).map_err(TestCaseError::fail)?;
    }
}

/// A case a random seed found: with a vertex listed twice among a step's
/// touched vertices, its pre-step state was overwritten by the post-step one
/// and splits made coincident vertices. The touched list is now a set.
#[test]
fn no_coincident_vertices_after_an_extreme_pull() {
    replay(&[
        (0u8, 0.0, 0.6925023755945908, 0.0, 0.1),
        (1, 0.0034976114566365843, -0.6362393051519769, 0.9120738750433833, 0.47699666511128946),
    ])
    .unwrap();
}

/// A case a wider random search found: after the first step of a sweeper pull
/// of 0.55, a collapse that tilted a neighbouring face by almost 80° made one
/// pair of faces intersect. Collapses now tilt no face by more than 60°.
#[test]
fn no_self_intersection_after_a_long_sweeper_pull() {
    replay(&[
        (0u8, 0.7838757269982183, 0.28016062081755777, 0.0, 0.1),
        (1, 0.2883276729417561, -0.7123222893496356, 0.8476558777504845, 0.552146117342175),
    ])
    .unwrap();
}

/// A case a wider random search found (seed 28 of 24 cases): a collapse after
/// a swirl then a sweeper pull made two faces intersect. Collapses are now
/// checked against the faces around them with exact predicates.
#[test]
fn no_self_intersection_after_a_swirl_then_a_pull() {
    replay(&[
        (0u8, 0.0, -0.12362116987014155, -0.9529359172328064, 0.43592691697051317),
        (1, 0.7236378207778323, -0.4180645724577284, -0.4058955532860316, 0.1692898202450767),
    ])
    .unwrap();
}

/// The skeleton example (13 frames, the upper bone swinging 70°) on a
/// sphere larger than its lattice: each frame's step inverts the frame
/// before by Newton, which stalled near the lattice's top and gave NaN,
/// and the surface then split without end (20 GB). The steps now find
/// their rest points, and the surface stays finite, closed and of genus 0
/// with a bounded number of faces. (It may cross itself where the
/// lattice's extrapolation folds, as it does without the adaptive surface.)
#[test]
fn the_skeleton_example_on_a_sphere_larger_than_its_lattice_stays_finite() {
    let recipe =
        spacewarp::recipe::Recipe::from_toml(include_str!("../../../../examples/recipes/skeleton.toml")).unwrap();
    let sphere = crate::primitives::icosphere(1.0, 3);
    let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.24)).unwrap();
    let stats = am.deform(&recipe.build().unwrap());
    assert_eq!(stats.steps, 13);
    assert_eq!(am.first_non_finite(), None);
    let m = am.to_mesh();
    assert!(m.positions().iter().all(|p| p.is_finite()));
    let t = m.topology();
    assert!(t.is_closed() && t.is_manifold(&m));
    assert_eq!(m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64, 2);
    assert!(m.faces().len() < 4 * sphere.faces().len(), "{} faces", m.faces().len());
}

/// Survey §3.2, figure 35: the U-shape twisted in 18 steps of 10° keeps a
/// valid surface, and the edges along its sharp creases, which must collapse
/// once below L_min/20, do (they keep one end when the fictitious curve's
/// middle would tilt the faces).
#[test]
fn the_twisted_u_shape_stays_valid_with_no_edge_below_the_bound() {
    let recipe =
        spacewarp::recipe::Recipe::from_toml(include_str!("../../../../examples/recipes/adaptive_twist.toml")).unwrap();
    let params = AdaptiveParams::from_spec(recipe.adaptive.as_ref().unwrap());
    let mut am = AdaptiveMesh::new(&primitives::u_shape(32), params).unwrap();
    let before = am.face_count();
    am.deform(&recipe.build().unwrap());
    invariants(&am, None).unwrap();
    assert!(am.face_count() > before * 2, "{before} → {} faces", am.face_count());
}

#[test]
fn open_meshes_and_bad_parameters_are_refused() {
    assert!(AdaptiveMesh::new(&primitives::grid_plane(1.0, 4), AdaptiveParams::new(0.1)).is_err());
    assert!(AdaptiveMesh::new(&primitives::icosphere(1.0, 1), AdaptiveParams::new(-1.0)).is_err());
    let mut p = AdaptiveParams::new(0.1);
    p.edge_min = 0.2;
    assert!(AdaptiveMesh::new(&primitives::icosphere(1.0, 1), p).is_err());
}

/// Budgets below two faces are refused when the parameters are checked,
/// and a recipe's `[adaptive]` table sets both.
#[test]
fn budgets_are_validated_and_read_from_the_recipe() {
    for params in [
        AdaptiveParams { max_faces: 1, ..AdaptiveParams::new(0.1) },
        AdaptiveParams { step_faces: 0, ..AdaptiveParams::new(0.1) },
        AdaptiveParams { travel_max: 0.0, ..AdaptiveParams::new(0.1) },
        AdaptiveParams { travel_max: f64::NAN, ..AdaptiveParams::new(0.1) },
    ] {
        assert!(matches!(params.validate(), Err(AdaptiveError::Param { .. })), "{params:?}");
    }
    let recipe = spacewarp::recipe::Recipe::from_toml(
        "[adaptive]\nedge_max = 0.1\nmax_faces = 5000\nstep_faces = 300\ntravel_max = 0.5\n\n[[deform]]\nkind = \"twist\"\nangle_deg = 1.0\n",
    )
    .unwrap();
    let params = AdaptiveParams::from_spec(recipe.adaptive.as_ref().unwrap());
    assert_eq!((params.max_faces, params.step_faces, params.travel_max), (5000, 300, 0.5));
    let defaults = AdaptiveParams::new(0.1);
    assert_eq!((defaults.max_faces, defaults.step_faces), (DEFAULT_MAX_FACES, DEFAULT_STEP_FACES));
    assert_eq!(defaults.travel_max, DEFAULT_TRAVEL * 0.1);
}

#[test]
fn indices_agree_with_the_geometry_after_every_step() {
    use spacewarp::blend::Sweeper;
    use spacewarp::math::screw::AffineLog;
    use spacewarp::tool::{Field, Tool};
    let sphere = crate::primitives::icosphere(1.0, 3);
    let mut am = AdaptiveMesh::new(&sphere, AdaptiveParams::new(0.15)).unwrap();
    assert_eq!(am.check_indices(), Ok(()));
    let h = DVec3::new(0.0035, -0.636, 0.912).normalize();
    let field = Field::new(Tool::ball(h, 0.175).unwrap(), 0.35).unwrap();
    let f = Sweeper::new(field, AffineLog::translation(h * 0.48), None, false).unwrap();
    for k in 0..f.steps().len() {
        let stats = am.step(&f.steps()[k]);
        assert_eq!(am.check_indices(), Ok(()), "step {k}: {stats:?}");
    }
    // A twist in one step: long faces, splits, collapses and flips.
    let recipe = "[[deform]]\nkind = \"twist\"\naxis = \"y\"\nrange = [-1.0, 1.0]\nangle_deg = 180.0\n";
    let twist = spacewarp::recipe::Recipe::from_toml(recipe).unwrap().build().unwrap();
    let stats = am.step(&twist);
    assert!(stats.splits > 0 && stats.collapses > 0, "{stats:?}");
    assert_eq!(am.check_indices(), Ok(()), "{stats:?}");
}

/// A compacted surface is, field for field, the surface that its mesh
/// makes ([`AdaptiveMesh::new`] of [`AdaptiveMesh::to_mesh`]), and a chain
/// of gestures continued on the compacted surface gives, bit for bit,
/// the meshes of a chain that makes a new surface for each gesture.
#[test]
fn a_compacted_surface_is_the_one_its_mesh_makes() {
    let state = |m: &AdaptiveMesh| {
        format!(
            "{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?}\n{:?} {} {} {}\n{}",
            m.pos,
            m.nrm,
            m.prev_pos,
            m.prev_nrm,
            m.vertex_alive,
            m.vertex_face,
            m.faces,
            m.face_alive,
            m.twin,
            m.dirty,
            m.live_faces,
            m.live_vertices,
            m.made,
            index::canonical(&m.grid, &m.boxes)
        )
    };
    let params = AdaptiveParams::new(0.15);
    let sphere = crate::primitives::icosphere(1.0, 3);
    let mut kept = AdaptiveMesh::new(&sphere, params).unwrap();
    let mut rebuilt = kept.clone();
    let gestures =
        [(0u8, 0.3, 0.5, 0.8, 0.4), (1, 0.31, 0.52, 0.79, 0.5), (2, -0.6, 0.1, 0.7, 0.3), (1, 0.9, 0.1, 0.1, 0.5)];
    let (mut collapses, mut splits) = (0, 0);
    for (g, &(kind, x, y, z, len)) in gestures.iter().enumerate() {
        let h = DVec3::new(x, y, z).normalize();
        let d = (h + DVec3::new(z, x, y) * 0.5).normalize() * len;
        let f = super::tests::gesture(kind, h, d, 0.35);
        let stats = kept.deform(f.as_ref());
        (collapses, splits) = (collapses + stats.collapses, splits + stats.splits);
        rebuilt.deform(f.as_ref());
        assert!(kept.stopped().is_none());
        let mesh = kept.to_mesh();
        let fresh = AdaptiveMesh::new(&mesh, params).unwrap();
        kept.compact();
        assert_eq!(state(&kept), state(&fresh), "gesture {g}");
        assert_eq!(kept.to_mesh().positions(), mesh.positions(), "gesture {g}");
        assert_eq!(kept.check_indices(), Ok(()));
        rebuilt = AdaptiveMesh::new(&rebuilt.to_mesh(), params).unwrap();
        let (a, b) = (kept.to_mesh(), rebuilt.to_mesh());
        assert!(a.positions() == b.positions() && a.faces() == b.faces() && a.normals() == b.normals(), "gesture {g}");
    }
    assert!(collapses > 0 && splits > 0, "the gestures refine and decimate");
}
