//! The adaptive surface on coarse start meshes (survey §3.2): artists start
//! from a few dozen vertices. The two punches of figure 36 on icospheres of
//! levels 1–5 (edges from about 1.05 down to 0.04) refine only around the
//! tools, and the work follows the surface the tools reach: the result has a
//! size bounded by the support's area over L_max², not by how coarse the start
//! mesh is, and stays closed, manifold and free of self-intersections.

use spacewarp::recipe::Recipe;
use spacewarp_mesh::adaptive::AdaptiveParams;
use spacewarp_mesh::{measure, primitives, run};

#[test]
fn two_punches_on_coarse_and_fine_spheres_stay_bounded_and_clean() {
    let path = format!("{}/../../examples/recipes/double_punch.toml", env!("CARGO_MANIFEST_DIR"));
    let recipe = Recipe::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap();
    let params = recipe.adaptive.as_ref().map(AdaptiveParams::from_spec);
    for level in 1..=5 {
        let sphere = primitives::icosphere(1.0, level);
        let mut splits = 0_usize;
        let out = run::apply(&sphere, &recipe, params, || splits += 1).unwrap();
        let added = out.vertex_count().saturating_sub(sphere.vertex_count());
        // The tools reach a cap of radius about 0.6: at L_max = 0.08 that is a few
        // thousand vertices, whatever the start mesh (before the fix, level 1
        // did not finish: fans of slivers grew around the far ends of long edges).
        assert!(added < 12_000, "level {level}: {added} vertices added");
        let topo = out.topology();
        assert!(topo.is_closed() && topo.is_manifold(&out), "level {level}");
        assert_eq!(measure::self_intersections(&out), 0, "level {level}");
        assert!(out.positions().iter().all(|p| p.is_finite()));
    }
}
