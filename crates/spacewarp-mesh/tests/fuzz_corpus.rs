//! Every fuzz target on every file of its committed corpus (`fuzz/corpus/`,
//! seeds and the inputs of past findings; the recipe target is seeded with
//! `examples/recipes/` too), on stable Rust: what `fuzz/run.sh` runs for
//! hours, this runs once per test run.

use spacewarp_mesh::io::Format;
use std::path::Path;

fn each(target: &str, f: impl Fn(&[u8])) {
    each_in(&format!("fuzz/corpus/{target}"), f);
}

fn each_in(rel: &str, f: impl Fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel);
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        let data = std::fs::read(&path).unwrap();
        let t = std::time::Instant::now();
        f(&data);
        // A generous bound: the fuzzer's own limit is 1 s, on unoptimised code here.
        assert!(t.elapsed().as_secs() < 20, "{}: {:?}", path.display(), t.elapsed());
        n += 1;
    }
    assert!(n > 0, "no corpus in {rel}");
}

#[test]
fn mesh_readers_survive_their_corpora() {
    for (target, format) in [
        ("obj", Format::Obj),
        ("ply", Format::Ply),
        ("stl", Format::Stl),
        ("off", Format::Off),
        ("glb", Format::Glb),
        ("xyz", Format::Xyz),
        ("las", Format::Las),
    ] {
        each(target, |d| spacewarp_mesh::fuzz::mesh(format, d));
    }
}

#[test]
fn volume_readers_survive_their_corpora() {
    use spacewarp_mesh::volume::VolumeFormat;
    for (target, format) in [("msh", VolumeFormat::Gmsh), ("vtk", VolumeFormat::VtkLegacy), ("vtu", VolumeFormat::Vtu)]
    {
        each(target, |d| spacewarp_mesh::fuzz::volume(format, d));
    }
}

#[test]
fn recipes_survive_their_corpus() {
    each("recipe", spacewarp_mesh::fuzz::recipe);
    each_in("examples/recipes", spacewarp_mesh::fuzz::recipe);
}

#[test]
fn prm_files_survive_their_corpus() {
    each("prm", spacewarp_mesh::fuzz::prm);
}
