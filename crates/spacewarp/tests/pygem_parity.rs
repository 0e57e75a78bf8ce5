//! The `rbf`, `idw` and `ffd` kinds against PyGeM's own outputs (computed by
//! PyGeM itself, stored with its parameters in
//! `crates/spacewarp-py/tests/pygem_reference/`).

use serde_json::{json, Value};
use spacewarp::recipe::Spec;
use spacewarp::Deformation;
use std::path::PathBuf;

fn cases(file: &str) -> Vec<Value> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../spacewarp-py/tests/pygem_reference").join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let v: Value = serde_json::from_str(&text).unwrap();
    v["cases"].as_array().unwrap().clone()
}

fn points(v: &Value) -> Vec<glam::DVec3> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| glam::DVec3::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()))
        .collect()
}

fn max_error(f: &dyn Deformation, case: &Value) -> f64 {
    let input = points(&case["input_points"]);
    let expect = points(&case["output_points"]);
    input.iter().zip(&expect).map(|(p, e)| (f.apply(*p) - *e).abs().max_element()).fold(0.0, f64::max)
}

fn build(spec: Value) -> Box<dyn Deformation> {
    let spec: Spec = serde_json::from_value(spec).unwrap();
    spec.build().unwrap()
}

#[test]
fn rbf_matches_pygem_for_every_kernel() {
    let all = cases("rbf_cases.json");
    assert_eq!(all.len(), 7);
    for case in &all {
        let p = &case["parameters"];
        let mut spec = json!({
            "kind": "rbf",
            "original": case["original_control_points"],
            "deformed": case["deformed_control_points"],
            "kernel": p["func"],
            "radius": p["radius"],
        });
        if let Some(k) = p["extra_parameter"].get("k") {
            spec["extra_parameter"] = k.clone();
        }
        let err = max_error(&*build(spec), case);
        assert!(err < 1e-9, "{}: {err:e}", case["name"]);
    }
}

#[test]
fn idw_matches_pygem_with_its_computed_weights_not_its_documented_ones() {
    for case in cases("idw_cases.json") {
        let spec = |weights: &str| {
            json!({
                "kind": "idw",
                "original": case["original_control_points"],
                "deformed": case["deformed_control_points"],
                "power": case["parameters"]["power"],
                "weights": weights,
            })
        };
        let err = max_error(&*build(spec("minkowski")), &case);
        assert!(err < 1e-12, "{}: {err:e}", case["name"]);
        // PyGeM's documentation (Shepard's weights) is not what it computes,
        // except where the two coincide (p = 1 against the 1-norm never does).
        let shepard = max_error(&*build(spec("shepard")), &case);
        assert!(shepard > 1e-6, "{}: shepard {shepard:e}", case["name"]);
    }
}

#[test]
fn ffd_matches_pygem_inside_and_outside_the_box() {
    for case in cases("ffd_cases.json") {
        let p = &case["parameters"];
        let [nx, ny, nz] = [0, 1, 2].map(|i| p["n_control_points"][i].as_u64().unwrap() as usize);
        let mut displacements = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    let mu = |c: &str| p[format!("array_mu_{c}")][i][j][k].as_f64().unwrap();
                    displacements.push(json!([i, j, k, mu("x"), mu("y"), mu("z")]));
                }
            }
        }
        let spec = json!({
            "kind": "ffd",
            "origin": p["box_origin"],
            "lengths": p["box_length"],
            "rotation_deg": p["rot_angle_deg"],
            "control_points": p["n_control_points"],
            "displacements": displacements,
        });
        let err = max_error(&*build(spec), &case);
        assert!(err < 1e-12, "{}: {err:e}", case["name"]);
    }
}
