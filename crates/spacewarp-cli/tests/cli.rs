//! End-to-end tests of the `spacewarp` command.
#![allow(clippy::disallowed_methods)] // inputs and references by the platform's libm

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn sw() -> Command {
    Command::cargo_bin("spacewarp").unwrap()
}

fn recipes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn info_json(path: &Path) -> serde_json::Value {
    let out = sw().arg("info").arg(path).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn primitive_then_info_reports_every_field() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s.ply");
    sw().args(["primitive", "icosphere", "--level", "3", "-o"]).arg(&s).assert().success();
    let j = info_json(&s);
    for key in [
        "vertices",
        "faces",
        "bbox_min",
        "bbox_max",
        "area",
        "volume",
        "edge_length_min",
        "edge_length_mean",
        "edge_length_max",
        "closed",
        "manifold",
        "self_intersections",
    ] {
        assert!(j.get(key).is_some(), "missing {key}: {j}");
    }
    assert_eq!(j["vertices"], 642);
    assert_eq!(j["faces"], 1280);
    assert_eq!(j["closed"], true);
    assert_eq!(j["manifold"], true);
    assert_eq!(j["self_intersections"], 0);
    let v = j["volume"].as_f64().unwrap();
    assert!((v - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.05, "{v}");
    sw().arg("info").arg(&s).assert().success().stdout(predicate::str::contains("manifold"));
    for shape in [
        vec!["superellipsoid", "--segments", "16", "--rings", "8"],
        vec!["uv-sphere"],
        vec!["plane"],
        vec!["box"],
        vec!["u-shape"],
    ] {
        let out = dir.path().join(format!("{}.obj", shape[0]));
        sw().arg("primitive").args(&shape).arg("-o").arg(&out).assert().success();
        assert!(info_json(&out)["faces"].as_u64().unwrap() > 0);
    }
}

#[test]
fn every_example_recipe_applies_to_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("base.ply");
    sw().args(["primitive", "superellipsoid", "--segments", "24", "--rings", "24", "-o"]).arg(&base).assert().success();
    let before = std::fs::read(&base).unwrap();
    let mut n = 0;
    for entry in std::fs::read_dir(recipes_dir()).unwrap() {
        let recipe = entry.unwrap().path();
        if recipe.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        n += 1;
        let stem = recipe.file_stem().unwrap().to_str().unwrap().to_string();
        let adaptive = std::fs::read_to_string(&recipe).unwrap().contains("[adaptive]");
        for ext in ["obj", "ply", "stl", "off", "glb", "xyz"] {
            let out = dir.path().join(format!("{stem}.{ext}"));
            sw().arg("apply").arg(&recipe).arg(&base).arg("-o").arg(&out).assert().success();
            let j = info_json(&out);
            if adaptive {
                // The adaptive surface changes the sampling, not the topology.
                if ext != "xyz" {
                    assert_eq!(j["closed"], true, "{stem}.{ext}");
                    assert_eq!(j["euler_characteristic"], 2, "{stem}.{ext}");
                }
            } else {
                assert_eq!(j["vertices"], 24 * 23 + 2, "{stem}.{ext}");
            }
        }
    }
    assert!(n >= 25, "found {n} recipes");
    assert_eq!(std::fs::read(&base).unwrap(), before, "the input is never modified");
}

#[test]
fn mesh_tools_are_read_relative_to_the_recipe() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("tools")).unwrap();
    let tool = dir.path().join("tools/cube.off");
    sw().args(["primitive", "box", "--half-extents", "0.2,0.2,0.2", "--divisions", "2", "-o"])
        .arg(&tool)
        .assert()
        .success();
    let recipe = write(dir.path(), "r.toml", "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"mesh\", file = \"tools/cube.off\" }\nlambda = 0.3\nmotion = { translate = [0.0, 0.0, 0.5] }\n");
    let pts = write(dir.path(), "p.xyz", "0 0 0\n0.1 0.1 0.1\n3 3 3\n");
    let out = dir.path().join("q.xyz");
    sw().arg("apply").arg(&recipe).arg(&pts).arg("-o").arg(&out).assert().success();
    let text = std::fs::read_to_string(&out).unwrap();
    let z: Vec<f64> = text.lines().map(|l| l.split_whitespace().nth(2).unwrap().parse().unwrap()).collect();
    assert!((z[0] - 0.5).abs() < 1e-12 && (z[1] - 0.6).abs() < 1e-12 && z[2] == 3.0, "{z:?}");
    let missing = write(dir.path(), "m.toml", "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"mesh\", file = \"nope.obj\" }\nmotion = { translate = [0.0, 0.0, 0.5] }\n");
    sw().arg("apply")
        .arg(&missing)
        .arg(&pts)
        .arg("-o")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("nope.obj"));
}

#[test]
fn adaptive_apply_refines_a_long_pull() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("s.ply");
    // Edges of about 0.08: the pull stretches those in its support past 0.12.
    sw().args(["primitive", "icosphere", "--level", "4", "-o"]).arg(&base).assert().success();
    let recipe = write(
        dir.path(),
        "pull.toml",
        "[[deform]]\nkind = \"swirling_sweeper\"\nfrom = [0.0, 0.0, 1.0]\ntranslate = [0.0, 0.0, 1.2]\nradius = 0.4\n",
    );
    let plain = dir.path().join("plain.ply");
    let fine = dir.path().join("fine.ply");
    sw().arg("apply").arg(&recipe).arg(&base).arg("-o").arg(&plain).assert().success();
    sw().arg("apply").arg(&recipe).arg(&base).arg("-o").arg(&fine).args(["--edge-max", "0.12"]).assert().success();
    let (p, f) = (info_json(&plain), info_json(&fine));
    assert_eq!(p["vertices"], 2562);
    assert!(f["vertices"].as_u64().unwrap() > 2562, "{f}");
    assert!(f["edge_length_max"].as_f64().unwrap() <= 0.12 + 1e-9, "{f}");
    assert!(p["edge_length_max"].as_f64().unwrap() > 0.12, "{p}");
    assert_eq!(f["closed"], true);
    assert_eq!(f["self_intersections"], 0);
    // Point sets and open meshes cannot be adaptive.
    let pts = write(dir.path(), "p.xyz", "0 0 1\n0 0 0.9\n");
    sw().arg("apply").arg(&recipe).arg(&pts).arg("-o").arg(dir.path().join("q.xyz")).arg("--adaptive").assert().code(2);
    sw().arg("apply").arg(&recipe).arg(&base).arg("-o").arg(&fine).args(["--edge-max", "-1"]).assert().code(2);
}

/// A taper of 10⁵ (edges stretched past 1024 L_max) or of 10³⁰⁰, twice
/// (vertices beyond the grid's reach), a twist of 1.43·10¹⁰ degrees (a motion
/// no surface follows: it ran for ever) or a step past a budget, under the
/// adaptive surface: exit 2 at once, with the recipe's name, the entry where
/// known and the reason, and nothing written (the second ran for minutes,
/// every vertex in one cell of the grid).
#[test]
fn an_adaptive_run_the_surface_cannot_follow_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let taper = |s: &str| format!("[[deform]]\nkind = \"taper\"\nscale = [{s}, {s}]\n");
    let start = "[start]\nicosphere = { radius = 1.0, level = 2 }\n\n";
    let cases = [
        ("stretch.toml", format!("{start}{}", taper("1e5")), "stretched an edge at vertex"),
        ("far.toml", format!("{start}{}{}", taper("1e300"), taper("1e300")), "beyond the adaptive surface's reach"),
        // The second entry twists by 1.43·10¹⁰ degrees: refused, naming it.
        (
            "wound.toml",
            format!(
                "{start}{}[[deform]]\nkind = \"twist\"\naxis = \"y\"\nrange = [-1.0, 1.0]\nangle_deg = 1.43e10\n",
                taper("1.1")
            ),
            "deform[1]: a motion the adaptive surface cannot follow",
        ),
        // A budget of 64 new faces a step, passed by a 360° twist.
        (
            "budget.toml",
            format!(
                "{start}[adaptive]\nedge_max = 0.3\nstep_faces = 64\n\n[[deform]]\nkind = \"twist\"\naxis = \"y\"\nrange = [-1.0, 1.0]\nangle_deg = 360.0\n"
            ),
            "deform[0]: the adaptive surface's refinement would make more faces than `adaptive.step_faces` = 64",
        ),
    ];
    for (name, text, reason) in cases {
        let recipe = write(dir.path(), name, &text);
        let out = dir.path().join(name).with_extension("obj");
        sw().arg("apply")
            .arg(&recipe)
            .arg("-o")
            .arg(&out)
            .arg("--adaptive")
            .assert()
            .code(2)
            .stderr(predicate::str::contains(name).and(predicate::str::contains(reason)));
        assert!(!out.exists(), "{name}: nothing is written");
        // Without the adaptive surface the taper of 10⁵ runs.
        if name == "stretch.toml" {
            sw().arg("apply").arg(&recipe).arg("-o").arg(&out).assert().success();
        }
    }
}

#[test]
fn twist_by_recipe_keeps_distance_to_axis() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("p.xyz");
    std::fs::write(&base, "# points\n1 0 0\n0 2 0.5\n0.5,0.5,1\n").unwrap();
    let out = dir.path().join("q.xyz");
    sw().arg("apply").arg(recipes_dir().join("twist.toml")).arg(&base).arg("-o").arg(&out).assert().success();
    let text = std::fs::read_to_string(&out).unwrap();
    let pts: Vec<Vec<f64>> = text.lines().map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect()).collect();
    assert_eq!(pts.len(), 3);
    // z = 0.5 is three quarters up [-1, 1]: 135 degrees.
    let a = 135f64.to_radians();
    assert!((pts[1][0] - (-2.0 * a.sin())).abs() < 1e-12 && (pts[1][1] - 2.0 * a.cos()).abs() < 1e-12, "{pts:?}");
}

#[test]
fn bad_recipes_exit_2_name_the_problem_and_leave_the_output_alone() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("b.obj");
    sw().args(["primitive", "icosphere", "--level", "1", "-o"]).arg(&base).assert().success();
    let out = write(dir.path(), "out.obj", "keep me\n");
    let cases = [
        ("unknown.toml", "[[deform]]\nkind = \"twirl\"\nangle_deg = 3.0\n", "twirl"),
        ("missing.toml", "[[deform]]\nkind = \"twist\"\n", "angle_deg"),
        ("extra.toml", "[[deform]]\nkind = \"twist\"\nangle_deg = 3.0\nspin = 1\n", "spin"),
        ("range.toml", "[[deform]]\nkind = \"translate_deflector\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\ntranslation = [2.0, 0.0, 0.0]\n", "deform[0].translation"),
        ("negative.toml", "[[deform]]\nkind = \"inflate\"\ncenter = [0.0, 0.0, 0.0]\ntool = { shape = \"sphere\", radius = -1.0 }\n", "deform[0].tool.radius"),
        ("syntax.toml", "[[deform]\nkind = \"twist\"\n", "line 1"),
        ("nan.toml", "[[deform]]\nkind = \"twist\"\nangle_deg = nan\n", "finite"),
    ];
    for (name, text, needle) in cases {
        let r = write(dir.path(), name, text);
        sw().arg("apply")
            .arg(&r)
            .arg(&base)
            .arg("-o")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(name).and(predicate::str::contains(needle)));
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me\n", "{name}");
    }
    // Overwriting the input is refused.
    sw().arg("apply").arg(recipes_dir().join("twist.toml")).arg(&base).arg("-o").arg(&base).assert().code(2);
    // An unknown output extension is refused before any work.
    sw().arg("apply")
        .arg(recipes_dir().join("twist.toml"))
        .arg(&base)
        .arg("-o")
        .arg(dir.path().join("x.doc"))
        .assert()
        .code(2);
}

#[test]
fn bad_meshes_exit_2_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = write(dir.path(), "out.ply", "keep me\n");
    let recipe = recipes_dir().join("twist.toml");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("nan.obj", b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n".to_vec(), "nan.obj:3"),
        ("inf.xyz", b"0 0 0\n1 inf 0\n".to_vec(), "inf.xyz:2"),
        ("index.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n".to_vec(), "index.off:6"),
        ("token.obj", b"v 0 0 0\nv 1 zero 0\n".to_vec(), "token.obj:2"),
        ("empty.stl", Vec::new(), "empty"),
        ("truncated.stl", { let mut b = vec![0u8; 84]; b[80] = 5; b.extend(vec![0u8; 60]); b }, "truncated"),
        ("truncated.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nend_header\n\x00\x00".to_vec(), "byte"),
    ];
    for (name, bytes, needle) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, &bytes).unwrap();
        sw().arg("apply")
            .arg(&recipe)
            .arg(&p)
            .arg("-o")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(needle));
        sw().arg("info").arg(&p).assert().code(2);
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me\n", "{name}");
    }
}

#[test]
fn render_writes_a_png_and_rejects_bad_options() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s.glb");
    sw().args(["primitive", "icosphere", "--level", "2", "-o"]).arg(&s).assert().success();
    let png = dir.path().join("s.png");
    sw().arg("render")
        .arg(&s)
        .arg("-o")
        .arg(&png)
        .args(["--size", "120x90", "--view", "30,-10", "--wireframe"])
        .assert()
        .success();
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (120, 90));
    sw().arg("render").arg(&s).arg("-o").arg(&png).args(["--size", "huge"]).assert().code(2);
    sw().arg("render").arg(&s).arg("-o").arg(&png).args(["--view", "1,2,3"]).assert().code(2);
}

#[test]
fn gallery_kinds_schema_bench() {
    let dir = tempfile::tempdir().unwrap();
    sw().arg("gallery").arg(dir.path()).args(["--only", "twist", "--size", "96"]).assert().success();
    assert!(dir.path().join("twist.png").exists());
    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert!(html.contains("twist.png") && html.contains("§2.1.1"));
    sw().arg("gallery").arg(dir.path()).args(["--only", "nothing"]).assert().code(2);

    let kinds = sw().arg("kinds").output().unwrap();
    let text = String::from_utf8(kinds.stdout).unwrap();
    for k in spacewarp::recipe::KINDS {
        assert!(text.lines().any(|l| l == *k), "kinds lacks {k}");
    }
    assert!(text.contains("angle_deg"));
    sw().args(["kinds", "nope"]).assert().code(2);

    let schema = sw().arg("schema").output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&schema.stdout).unwrap();
    assert_eq!(v["title"], "Recipe");

    let bench =
        sw().args(["bench", "--kind", "taper", "--points", "2000", "--threads", "1", "--json"]).output().unwrap();
    assert!(bench.status.success());
    let j: serde_json::Value = serde_json::from_slice(&bench.stdout).unwrap();
    assert_eq!(j["kind"], "taper");
    assert_eq!(j["points"], 2000);
    assert_eq!(j["threads"], 1);
    assert!(j["points_per_second"].as_f64().unwrap() > 0.0 && j["seconds"].as_f64().unwrap() > 0.0);
    sw().args(["bench", "--kind", "nope"]).assert().code(2);
    // Every point kernel runs; surface deformations are left out, and asking for one is a usage error.
    let all = sw().args(["bench", "--points", "200", "--threads", "1", "--json"]).output().unwrap();
    assert!(all.status.success(), "{}", String::from_utf8_lossy(&all.stderr));
    assert!(String::from_utf8_lossy(&all.stdout).lines().count() > 30);
    sw().args(["bench", "--kind", "sfd"]).assert().code(2).stderr(predicate::str::contains("deforms a surface"));

    // Any recipe, on a file's points, beside a copy of them.
    let recipes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes");
    let cloud = dir.path().join("cloud.xyz");
    std::fs::write(&cloud, "0 0 0\n0.5 0.1 0.2\n-0.3 0.4 0.9\n").unwrap();
    let bench = sw()
        .args(["bench", "--threads", "1", "--json", "--recipe"])
        .arg(recipes.join("ffd_pygem.toml"))
        .arg("--input")
        .arg(&cloud)
        .output()
        .unwrap();
    assert!(bench.status.success(), "{}", String::from_utf8_lossy(&bench.stderr));
    let j: serde_json::Value = serde_json::from_slice(&bench.stdout).unwrap();
    assert_eq!(j["points"], 3);
    assert_eq!(j["kind"], "ffd");
    assert!(j["recipe"].as_str().unwrap().ends_with("ffd_pygem.toml"));
    let (copy, secs, ratio) =
        (j["copy_seconds"].as_f64().unwrap(), j["seconds"].as_f64().unwrap(), j["ratio_to_copy"].as_f64().unwrap());
    // The ratio is the median of each run's kernel time over the copy timed just before it.
    assert!(copy > 0.0 && secs > 0.0 && ratio > 0.0 && ratio.is_finite(), "{j}");
    assert!(["avx512", "avx2", "baseline"].contains(&j["simd"].as_str().unwrap()), "{j}");
    sw().arg("bench").arg("--recipe").arg(recipes.join("sfd.toml")).assert().code(2);
    sw().arg("bench").arg("--recipe").arg(dir.path().join("missing.toml")).assert().code(2);
    sw().arg("bench").arg("--recipe").arg(recipes.join("twist.toml")).args(["--kind", "twist"]).assert().code(2);
}

#[test]
fn usage_errors_exit_2_and_help_works() {
    sw().arg("frobnicate").assert().code(2);
    sw().arg("apply").assert().code(2);
    for sub in ["apply", "primitive", "info", "render", "gallery", "kinds", "schema", "bench"] {
        sw().arg(sub).arg("--help").assert().success();
    }
}

/// A reader that stops early (`spacewarp kinds | head -1`) ends the command quietly, not in a panic.
#[test]
fn a_closed_pipe_ends_output_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let mut child = Command::new(assert_cmd::cargo::cargo_bin("spacewarp"))
        .arg("schema")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    // The reader is dropped here: the rest of the schema goes to a closed pipe.
    let out = child.wait_with_output().unwrap();
    assert_eq!(first.trim(), "{");
    assert!(out.status.success(), "{:?}", out.status);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}

#[test]
fn sfd_mesh_tools_load_and_sfd_refuses_point_sets() {
    let dir = tempfile::tempdir().unwrap();
    let tool = dir.path().join("cube.off");
    sw().args(["primitive", "box", "--half-extents", "0.6,0.6,0.6", "--divisions", "2", "-o"])
        .arg(&tool)
        .assert()
        .success();
    let recipe = write(
        dir.path(),
        "sfd.toml",
        "[[deform]]\nkind = \"sfd\"\nsteps = 4\nfield = { type = \"offset\", tool = { shape = \"mesh\", file = \"cube.off\" }, offset = 0.1 }\n",
    );
    let sphere = dir.path().join("s.ply");
    sw().args(["primitive", "icosphere", "--level", "2", "-o"]).arg(&sphere).assert().success();
    let out = dir.path().join("o.ply");
    // The mesh tool named by file is read (it used to be skipped, and the SFD refused as empty).
    sw().arg("apply").arg(&recipe).arg(&sphere).arg("-o").arg(&out).assert().success();
    // A point set has no vertex neighbours: SFD refuses it, naming the entry.
    let pts = write(dir.path(), "p.xyz", "0 0 1\n1 0 0\n");
    sw().arg("apply")
        .arg(&recipe)
        .arg(&pts)
        .arg("-o")
        .arg(dir.path().join("q.xyz"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("deform[0]").and(predicate::str::contains("point set")));
}

#[test]
fn adaptive_errors_name_the_recipe_and_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let recipe =
        write(dir.path(), "a.toml", "[adaptive]\nedge_max = -1.0\n\n[[deform]]\nkind = \"twist\"\nangle_deg = 30.0\n");
    let sphere = dir.path().join("s.ply");
    sw().args(["primitive", "icosphere", "--level", "1", "-o"]).arg(&sphere).assert().success();
    let assert = sw().arg("apply").arg(&recipe).arg(&sphere).arg("-o").arg(dir.path().join("o.ply")).assert().code(2);
    let err = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
    assert!(err.contains("a.toml") && err.contains("adaptive.edge_max") && !err.contains("s.ply"), "{err}");
}

#[test]
fn apply_inverse_undoes_the_recipe_and_names_what_cannot_be_inverted() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = write(
        dir.path(),
        "r.toml",
        "[[deform]]\nkind = \"twist\"\nangle_deg = 70.0\n[[deform]]\nkind = \"taper\"\nscale = [1.0, 0.6]\n[[deform]]\nkind = \"shear\"\noffset = 0.3\n",
    );
    let pts = write(dir.path(), "p.xyz", "0.1 0.2 0.3\n-0.4 0.2 0.9\n0.3 -0.3 0.5\n");
    let (mid, back) = (dir.path().join("m.xyz"), dir.path().join("b.xyz"));
    sw().arg("apply").arg(&recipe).arg(&pts).arg("-o").arg(&mid).assert().success();
    sw().arg("apply").arg(&recipe).arg(&mid).arg("-o").arg(&back).arg("--inverse").assert().success();
    let read = |p: &Path| -> Vec<f64> {
        std::fs::read_to_string(p).unwrap().split_whitespace().map(|t| t.parse().unwrap()).collect()
    };
    let (a, b, m) = (read(&pts), read(&back), read(&mid));
    assert!(a.iter().zip(&m).any(|(x, y)| (x - y).abs() > 1e-3), "the recipe moves the points");
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9), "{a:?} {b:?}");
    let no_inverse = write(
        dir.path(),
        "n.toml",
        "[[deform]]\nkind = \"twist\"\nangle_deg = 10.0\n[[deform]]\nkind = \"scodef\"\nconstraints = [[0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.5]]\n",
    );
    sw().arg("apply")
        .arg(&no_inverse)
        .arg(&pts)
        .arg("-o")
        .arg(&back)
        .arg("--inverse")
        .assert()
        .code(2)
        .stderr(predicate::str::contains("deform[1]").and(predicate::str::contains("scodef")));
}

#[test]
fn render_turns_y_up_files_upright() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s.obj");
    sw().args(["primitive", "superellipsoid", "--segments", "16", "--rings", "16", "-o"]).arg(&s).assert().success();
    let png = dir.path().join("s.png");
    for up in ["x", "y", "z"] {
        sw().arg("render").arg(&s).arg("-o").arg(&png).args(["--size", "64", "--up", up]).assert().success();
    }
    sw().arg("render").arg(&s).arg("-o").arg(&png).args(["--up", "w"]).assert().code(2);
}

/// A modeler session names its start shape in `[start]`: `apply` then needs
/// no input, and gives what the library's runner gives, bit for bit.
#[test]
fn a_session_with_a_start_table_applies_without_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session.toml");
    let text = format!(
        "[start.icosphere]\nlevel = 3\n\n[adaptive]\nedge_max = 0.25\n\n{}",
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes/compose.toml"))
            .unwrap()
    );
    std::fs::write(&session, &text).unwrap();
    let out = dir.path().join("out.obj");
    sw().arg("apply").arg(&session).arg("-o").arg(&out).assert().success();
    let written = spacewarp_mesh::io::read(&out).unwrap();
    let recipe = spacewarp::recipe::Recipe::from_toml(&text).unwrap();
    let start = spacewarp_mesh::primitives::icosphere(1.0, 3);
    let params = spacewarp_mesh::run::adaptive_params(&recipe, &start, false, None).unwrap();
    let expected = spacewarp_mesh::run::apply(&start, &recipe, params, || {}).unwrap();
    assert_eq!(written.positions(), expected.positions());
    assert_eq!(written.faces(), expected.faces());
    assert!(written.vertex_count() > start.vertex_count(), "the adaptive surface refined the pulled top");

    // Without [start] and without an input: a usage error naming the recipe.
    let plain = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes/twist.toml");
    sw().arg("apply")
        .arg(&plain)
        .arg("-o")
        .arg(dir.path().join("x.obj"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("twist.toml").and(predicate::str::contains("[start]")));
    // A start out of range names its field.
    std::fs::write(&session, "[start.icosphere]\nlevel = 40\n\n[[deform]]\nkind = \"twist\"\nangle_deg = 10.0\n")
        .unwrap();
    sw().arg("apply")
        .arg(&session)
        .arg("-o")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("start.icosphere.level"));
}

#[test]
fn point_files_stream_to_the_same_bits_as_the_whole_file_path() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes/twist.toml");
    let cloud = spacewarp::testing::cloud(5000, glam::DVec3::ZERO, 1.0);
    let input = dir.path().join("cloud.ply");
    spacewarp_mesh::io::write(
        &spacewarp_mesh::Mesh::points(cloud).unwrap(),
        &input,
        spacewarp_mesh::io::WriteOptions::default(),
    )
    .unwrap();
    let before = std::fs::read(&input).unwrap();
    // Into PLY the points stream; into OBJ they load whole.
    for out in ["streamed.ply", "whole.obj", "streamed.xyz"] {
        sw().arg("apply").arg(&recipe).arg(&input).arg("-o").arg(dir.path().join(out)).assert().success();
    }
    let read = |n: &str| spacewarp_mesh::io::read(&dir.path().join(n)).unwrap().positions().to_vec();
    assert_eq!(read("streamed.ply"), read("whole.obj"));
    assert_eq!(read("streamed.xyz"), read("whole.obj"));
    assert_eq!(std::fs::read(&input).unwrap(), before, "the input changed");
    // A LAS output needs a LAS input; a bad point file names its line.
    sw().arg("apply")
        .arg(&recipe)
        .arg(dir.path().join("streamed.xyz"))
        .arg("-o")
        .arg(dir.path().join("o.las"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("from LAS inputs only"));
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x,y,z\n1,2,3\n1,2\n").unwrap();
    sw().arg("apply")
        .arg(&recipe)
        .arg(&bad)
        .arg("-o")
        .arg(dir.path().join("o.ply"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("bad.csv:3"));
    assert!(!dir.path().join("o.ply").exists());
}

/// A taper that scales the plane z = 1 by 10^300: a point 10^10 from the axis
/// there leaves the range of floating-point numbers. The same refusal as
/// Python's, Blender's and the modeler's, naming the point and its input.
#[test]
fn a_point_sent_to_infinity_is_refused_naming_it_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = write(
        dir.path(),
        "overflow.toml",
        "[[deform]]\nkind = \"taper\"\naxis = \"z\"\nrange = [-1.0, 1.0]\nscale = [1.0, 1e300]\n",
    );
    let named = "point 2 (counted from 0), at [10000000000, 0, 1], to [inf, 0, 1], which is not finite";
    // A point file (streamed) and a mesh (read whole), into files that must survive.
    let points = write(dir.path(), "in.xyz", "0.1 0.2 0.3\n0 0 1\n1e10 0 1\n0.5 0.5 -2\n");
    let mesh = write(dir.path(), "in.obj", "v 0.1 0.2 0.3\nv 0 0 1\nv 1e10 0 1\nv 0.5 0.5 -2\nf 1 2 3\nf 1 3 4\n");
    for (input, output) in [(&points, "out.xyz"), (&mesh, "out.obj"), (&mesh, "out.ply")] {
        let out = write(dir.path(), output, "keep me\n");
        sw().arg("apply")
            .arg(&recipe)
            .arg(input)
            .arg("-o")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains("overflow.toml").and(predicate::str::contains(named)));
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me\n", "{output}");
    }
}

/// `spacewarp apply RECIPE INPUT -o OUTPUT`, to be asserted.
fn apply_volume(
    recipe: impl AsRef<std::ffi::OsStr>,
    input: impl AsRef<std::ffi::OsStr>,
    output: impl AsRef<std::ffi::OsStr>,
) -> Command {
    let mut c = sw();
    c.arg("apply").arg(recipe).arg(input).arg("-o").arg(output);
    c
}

/// The box [-1, 1]³ of n³ hexahedra: its (n + 1)³ points' lines (`x y z`,
/// x fastest) and each hexahedron's 8 corners, counted from 0.
fn box_grid(n: usize) -> (String, Vec<[usize; 8]>) {
    let m = n + 1;
    let c = |i: usize| -1.0 + 2.0 * i as f64 / n as f64;
    let mut points = String::new();
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                points += &format!("{:?} {:?} {:?}\n", c(i), c(j), c(k));
            }
        }
    }
    let id = |i: usize, j: usize, k: usize| i + m * (j + m * k);
    let mut hexes = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let q = [id(i, j, k), id(i + 1, j, k), id(i + 1, j + 1, k), id(i, j + 1, k)];
                hexes.push([q[0], q[1], q[2], q[3], q[0] + m * m, q[1] + m * m, q[2] + m * m, q[3] + m * m]);
            }
        }
    }
    (points, hexes)
}

/// The corners of a hexahedron, `base` added, separated by spaces.
fn corners(h: &[usize; 8], base: usize) -> String {
    h.iter().map(|v| (v + base).to_string()).collect::<Vec<_>>().join(" ")
}

/// A Gmsh 4.1 ASCII box [-1, 1]³ of n³ hexahedra, with a physical name and
/// node data that must come through untouched.
fn gmsh_box(n: usize) -> String {
    let m = n + 1;
    let (points, hexes) = box_grid(n);
    let mut s =
        String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"fluid\"\n$EndPhysicalNames\n");
    s += &format!("$Nodes\n1 {0} 1 {0}\n3 1 0 {0}\n", m * m * m);
    for t in 1..=m * m * m {
        s += &format!("{t}\n");
    }
    s += &points;
    s += &format!("$EndNodes\n$Elements\n1 {0} 1 {0}\n3 1 5 {0}\n", n * n * n);
    for (e, h) in hexes.iter().enumerate() {
        s += &format!("{} {}\n", e + 1, corners(h, 1));
    }
    s += "$EndElements\n$NodeData\n1\n\"p\"\n1\n0.0\n3\n0\n1\n1\n1 42.0\n$EndNodeData\n";
    s
}

/// The box of [`gmsh_box`] as a VTK legacy ASCII file, with point data that
/// must come through untouched.
fn vtk_box(n: usize) -> String {
    let m = n + 1;
    let (points, hexes) = box_grid(n);
    let mut s =
        format!("# vtk DataFile Version 4.2\nbox\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n", m * m * m);
    s += &points;
    s += &format!("CELLS {} {}\n", hexes.len(), 9 * hexes.len());
    for h in &hexes {
        s += &format!("8 {}\n", corners(h, 0));
    }
    s += &format!("CELL_TYPES {}\n", hexes.len());
    s += &"12\n".repeat(hexes.len());
    s += &format!("POINT_DATA {}\nSCALARS p double 1\nLOOKUP_TABLE default\n", m * m * m);
    s += &"42.5\n".repeat(m * m * m);
    s
}

/// A VTK legacy file streams as a Gmsh one does: refused where it folds,
/// naming the first cell, written where it does not, its data as it came.
#[test]
fn a_vtk_legacy_volume_mesh_streams_and_is_certified() {
    let dir = tempfile::tempdir().expect("temp dir");
    let text = vtk_box(8);
    let input = write(dir.path(), "box.vtk", &text);
    let folded = dir.path().join("folded.vtk");
    apply_volume(recipes_dir().join("dmffd_folding.toml"), &input, &folded)
        .assert()
        .code(2)
        .stdout(predicate::str::contains("before: least scaled Jacobian 1.000000, 0 inverted"))
        .stderr(predicate::str::contains(
            "112 inverted or flat cells (0 before); the first is cell 73 (counted from 0, a hexahedron)",
        ));
    assert!(!folded.exists());
    let repaired = dir.path().join("repaired.vtk");
    apply_volume(recipes_dir().join("dmffd_repaired.toml"), &input, &repaired)
        .assert()
        .success()
        .stdout(predicate::str::contains("after:  least scaled Jacobian 0.097333, 0 inverted"));
    let out = std::fs::read_to_string(&repaired).unwrap_or_default();
    let from_cells = |t: &str| t.find("CELLS").map(|i| t[i..].to_string());
    assert_eq!(from_cells(&out), from_cells(&text), "cells, types and data byte for byte");
    assert_eq!(info_json(&repaired)["inverted_cells"], 0);
    assert_eq!(std::fs::read_to_string(&input).ok(), Some(text), "the input is left alone");
    let bad = write(dir.path(), "bad.vtk", &vtk_box(2).replace("CELL_TYPES 8\n12", "CELL_TYPES 8\n99"));
    apply_volume(recipes_dir().join("twist.toml"), &bad, dir.path().join("out.vtk"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("bad.vtk:43: cell 0 (counted from 0) has type 99, not a VTK cell type"));
}

#[test]
fn volume_meshes_are_certified_and_a_folding_morph_is_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = write(dir.path(), "box.msh", &gmsh_box(8));
    let info = info_json(&input);
    assert_eq!(info["cells_by_type"]["hexahedron"], 512);
    assert_eq!(info["points"], 729);
    assert_eq!(info["inverted_cells"], 0);
    assert!((info["scaled_jacobian_min"].as_f64().unwrap_or(0.0) - 1.0).abs() < 1e-12);
    // The direct-manipulation FFD that folds space inverts cells: refused,
    // naming the first, and nothing is written.
    let folded = dir.path().join("folded.msh");
    apply_volume(recipes_dir().join("dmffd_folding.toml"), &input, &folded)
        .assert()
        .code(2)
        .stdout(predicate::str::contains("before: least scaled Jacobian 1.000000, 0 inverted"))
        .stderr(
            predicate::str::contains("inverted or flat cells (0 before); the first is cell")
                .and(predicate::str::contains("a hexahedron").and(predicate::str::contains("--allow-inverted"))),
        );
    assert!(!folded.exists());
    apply_volume(recipes_dir().join("dmffd_folding.toml"), &input, &folded).arg("--allow-inverted").assert().success();
    let f = info_json(&folded);
    assert!(f["inverted_cells"].as_u64().unwrap_or(0) > 0, "{f}");
    // Gain–Dodgson's repair meets the same constraints without a fold.
    let repaired = dir.path().join("repaired.msh");
    apply_volume(recipes_dir().join("dmffd_repaired.toml"), &input, &repaired).assert().success().stdout(
        predicate::str::contains("after:  least scaled Jacobian").and(predicate::str::contains(", 0 inverted")),
    );
    let r = info_json(&repaired);
    assert_eq!(r["inverted_cells"], 0, "{r}");
    let text = std::fs::read_to_string(&repaired).unwrap_or_default();
    assert!(
        text.contains("$PhysicalNames\n1\n3 1 \"fluid\"\n$EndPhysicalNames\n")
            && text.ends_with("1 42.0\n$EndNodeData\n")
    );
    assert_eq!(std::fs::read_to_string(&input).ok(), Some(gmsh_box(8)), "the input is left alone");
    // A volume mesh goes to a volume format, and the airfoil grid is valid.
    apply_volume(recipes_dir().join("twist.toml"), &input, dir.path().join("x.vtu"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("written to its own format"));
    apply_volume(recipes_dir().join("twist.toml"), &input, dir.path().join("x.ply")).assert().code(2);
    let grid = dir.path().join("airfoil.vtu");
    sw().args(["primitive", "airfoil-grid", "-o"]).arg(&grid).assert().success();
    let a = info_json(&grid);
    assert_eq!((a["cells_by_type"]["hexahedron"].as_u64(), a["inverted_cells"].as_u64()), (Some(9216), Some(0)));
    // The example morph cambers the section and folds no cell.
    let cambered = dir.path().join("cambered.vtu");
    let example = recipes_dir().join("ffd_airfoil.toml");
    sw().arg("apply").arg(&example).arg(&grid).arg("-o").arg(&cambered).assert().success();
    let c = info_json(&cambered);
    assert_eq!(c["inverted_cells"], 0);
    let (before, after) =
        (a["scaled_jacobian_min"].as_f64().unwrap_or(0.0), c["scaled_jacobian_min"].as_f64().unwrap_or(0.0));
    assert!(after > 0.5 * before && after < before, "{before} -> {after}");
    assert!(c["bbox_max"] == a["bbox_max"] && c["bbox_min"] == a["bbox_min"], "the far field does not move");
    let bad = write(dir.path(), "bad.msh", &gmsh_box(2).replace("-1.0 -1.0 -1.0", "-1.0 nan -1.0"));
    sw().arg("info").arg(&bad).assert().code(2).stderr(predicate::str::contains("bad.msh:38: y is not finite"));
}
