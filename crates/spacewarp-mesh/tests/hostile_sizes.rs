//! Sizes that a file only claims, or that a recipe asks for, are refused
//! early with a message naming the line, byte or field; nothing is allocated
//! in proportion to them.

use spacewarp::recipe::Recipe;
use spacewarp_mesh::io::{from_bytes, Format};
use std::time::{Duration, Instant};

/// Generous: the point is "refused at once", not a figure (the closing notes
/// report measured times).
const QUICK: Duration = Duration::from_secs(2);

fn refused_quickly<T: std::fmt::Debug, E: std::fmt::Display>(f: impl FnOnce() -> Result<T, E>, expect: &str) {
    let t = Instant::now();
    let err = f().expect_err("must be refused").to_string();
    let took = t.elapsed();
    // With --nocapture: the measured time of each refusal.
    eprintln!("refused in {took:?}: {err}");
    assert!(took < QUICK, "took {took:?}: {err}");
    assert!(err.contains(expect), "`{err}` does not mention `{expect}`");
}

#[test]
fn headers_claiming_a_trillion_vertices() {
    refused_quickly(|| from_bytes(b"OFF\n1000000000000 1 0\n0 0 0\n", Format::Off, "big.off"), "1000000000000");
    let ply = b"ply\nformat ascii 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
    refused_quickly(|| from_bytes(ply, Format::Ply, "big.ply"), "vertex");
    let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    bin.extend_from_slice(&[0; 12]);
    refused_quickly(|| from_bytes(&bin, Format::Ply, "big.ply"), "vertex");
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&u32::MAX.to_le_bytes());
    refused_quickly(|| from_bytes(&stl, Format::Stl, "big.stl"), "triangle");
}

#[test]
fn a_ply_face_list_of_two_to_the_31_indices() {
    let mut d = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n".to_vec();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        d.extend_from_slice(&v.to_le_bytes());
    }
    d.extend_from_slice(&(1u32 << 31).to_le_bytes());
    d.extend_from_slice(&[0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    refused_quickly(|| from_bytes(&d, Format::Ply, "list.ply"), "face 0");
}

fn build(text: &str) -> Result<(), String> {
    let r = Recipe::from_toml(text).map_err(|e| e.to_string())?;
    r.stages().map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn recipes_asking_for_too_much() {
    refused_quickly(
        || {
            build("[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"ball\", center = [0, 0, 0], radius = 0.5 }\nmotion = { translate = [0.1, 0, 0] }\nsteps = 1000000000\n")
        },
        "deform[0].steps",
    );
    // 2⁴⁰ control points, every axis valid alone: refused for the total.
    refused_quickly(
        || build("[[deform]]\nkind = \"ffd\"\nbasis = \"bspline\"\ncontrol_points = [16384, 16384, 4096]\n"),
        "too large",
    );
    refused_quickly(
        || build("[[deform]]\nkind = \"ffd\"\nbasis = \"bspline\"\ncontrol_points = [1048576, 1048576, 2]\n"),
        "deform[0].control_points",
    );
    let mut nested = "{ kind = \"twist\", axis = \"z\", range = [0.0, 1.0], angle_deg = 10.0 }".to_string();
    for _ in 0..10_000 {
        nested = format!("{{ kind = \"blend\", weights = [1.0], children = [{nested}] }}");
    }
    refused_quickly(
        || build(&format!("[[deform]]\nkind = \"blend\"\nweights = [1.0]\nchildren = [{nested}]\n")),
        "line 4",
    );
    let constraints: Vec<String> =
        (0..1_000_000).map(|i| format!("[{}, 0.0, 0.0, 0.0, 0.0, 0.1, 0.5]", f64::from(i) * 1e-6)).collect();
    let big = format!("[[deform]]\nkind = \"scodef\"\nconstraints = [\n{}\n]\n", constraints.join(",\n"));
    refused_quickly(|| build(&big), "bytes");
    // Below the size limit, the constraints' own limit names the field.
    let some: Vec<String> =
        (0..5_000).map(|i| format!("[{}, 0.0, 0.0, 0.0, 0.0, 0.1, 0.5]", f64::from(i) * 1e-3)).collect();
    refused_quickly(
        || build(&format!("[[deform]]\nkind = \"scodef\"\nconstraints = [\n{}\n]\n", some.join(",\n"))),
        "deform[0].constraints",
    );
}

/// The skeleton example with `substeps`, `frame` and `cell` set.
fn skeleton(substeps: u64, frame: u64, cell: f64) -> String {
    let path = format!("{}/../../examples/recipes/skeleton.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).unwrap();
    let set = |text: String, key: &str, value: String| {
        let at = text.find(&format!("\n{key} = ")).unwrap_or_else(|| panic!("{key} is in the example")) + 1;
        let end = at + text[at..].find('\n').unwrap();
        format!("{}{key} = {value}{}", &text[..at], &text[end..])
    };
    let text = set(text, "substeps", substeps.to_string());
    let text = set(text, "frame", frame.to_string());
    set(text, "cell", cell.to_string())
}

#[test]
fn a_skeleton_simulation_asking_for_too_much() {
    // The example as it is builds: the edits below are what is refused.
    build(&skeleton(4, 13, 0.15)).unwrap();
    refused_quickly(|| build(&skeleton(1_000_000_000, 13, 0.15)), "deform[0].substeps");
    // 10⁴ frames of a lattice near 10⁵ nodes would keep 10⁹ positions (24 GB).
    refused_quickly(|| build(&skeleton(1, 10_000, 0.033)), "deform[0].frame");
}
