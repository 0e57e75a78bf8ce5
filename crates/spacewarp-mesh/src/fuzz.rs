//! The fuzz targets' bodies, as plain functions: `fuzz/` runs them under
//! libFuzzer (`fuzz/run.sh`), and a normal test runs them on every file of
//! the committed corpus (`tests/fuzz_corpus.rs`), so that a finding, once
//! fixed and its input committed, stays fixed on stable Rust.
//!
//! Each returns normally on any input: errors are the expected outcome of bad
//! bytes; a panic, a hang or a blow-up of memory is a finding.

use crate::io::{self, Format, WriteOptions};
use glam::DVec3;
use spacewarp::recipe::{Recipe, Stage};
use spacewarp::Deformation;

/// A few points of space to deform, inside and around the unit cube.
fn probe_points() -> Vec<DVec3> {
    let mut v = Vec::new();
    for x in [-1.5, -0.5, 0.0, 0.5, 1.0] {
        for y in [-0.7, 0.3] {
            v.push(DVec3::new(x, y, 0.25 * x + 0.4));
        }
    }
    v
}

/// Reads `data` as `format`; what reads is written in every format and read
/// back. Point files are also streamed ([`crate::stream`]) by the identity:
/// the chunked reader must agree with the whole-file one.
pub fn mesh(format: Format, data: &[u8]) {
    let whole = io::from_bytes(data, format, "fuzz");
    if matches!(format, Format::Ply | Format::Xyz | Format::Las) {
        streamed(format, data, whole.as_ref().ok());
    }
    let Ok(mesh) = whole else {
        return;
    };
    for to in [Format::Obj, Format::Ply, Format::Stl, Format::Off, Format::Glb, Format::Xyz] {
        for ascii in [false, true] {
            if let Ok(bytes) = io::to_bytes(&mesh, to, WriteOptions { ascii, big_endian: false }) {
                let back = io::from_bytes(&bytes, to, "fuzz");
                // What is written must read again (with as many vertices, but
                // STL and XYZ keep faces or vertices only).
                if let (Ok(back), Format::Obj | Format::Ply | Format::Off | Format::Glb) = (&back, to) {
                    assert_eq!(back.positions().len(), mesh.positions().len(), "{to:?} changed the vertex count");
                }
            }
        }
    }
}

/// Parses `data` as a recipe, builds it, and applies its space stages to a
/// few points (and their inverse where it has one).
pub fn recipe(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(recipe) = Recipe::from_toml(text) else {
        return;
    };
    let _ = recipe.to_toml();
    let _ = recipe.handles();
    let Ok(stages) = recipe.stages() else {
        return;
    };
    for stage in stages {
        if let Stage::Space(f) = stage {
            let mut pts = probe_points();
            f.apply_slice(&mut pts);
            for p in probe_points() {
                let _ = f.jacobian(p);
            }
            if let Some(inv) = f.inverse() {
                inv.apply_slice(&mut pts);
            }
        }
    }
}

/// Parses `data` as a PyGeM `.prm` file, builds its FFD and applies it.
pub fn prm(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(prm) = spacewarp::Prm::parse(text) else {
        return;
    };
    if prm.mu.len() <= 4096 {
        let back = spacewarp::Prm::parse(&prm.to_text());
        assert!(back.is_ok_and(|b| b == prm), "a written .prm file does not read back the same");
    }
    if let Ok(ffd) = prm.to_ffd() {
        let mut pts = probe_points();
        ffd.apply_slice(&mut pts);
    }
}

/// Streams `data` (a file in `format`) through the identity into the same
/// format, in chunks of 3 points: where the whole-file reader read `whole`,
/// the stream gives its positions, bit for bit; where it failed, the stream
/// fails too.
fn streamed(format: Format, data: &[u8], whole: Option<&crate::Mesh>) {
    let Ok(dir) = tempfile::tempdir() else { return };
    let input = dir.path().join(format!("in.{}", format.extension()));
    let output = dir.path().join(format!("out.{}", format.extension()));
    if std::fs::write(&input, data).is_err() || !crate::stream::streams(&input) {
        return;
    }
    let identity = spacewarp::combine::Compose::new(Vec::new());
    let options = crate::stream::Options { chunk: 3, ..Default::default() };
    let result = crate::stream::deform_file(&input, &output, &identity, options, &|_| {});
    // Both read, or both refuse; except that a LAS writer may refuse records
    // that its reader took (a return number the file's version cannot hold).
    if whole.is_some() && format == Format::Las && matches!(result, Err(crate::stream::StreamError::Write(_))) {
        return;
    }
    assert_eq!(
        whole.is_some(),
        result.is_ok(),
        "the stream and the whole-file reader disagree (the stream: {:?})",
        result.as_ref().err().map(ToString::to_string)
    );
    let (Some(mesh), Ok(summary)) = (whole, result) else { return };
    assert_eq!(summary.points, mesh.vertex_count() as u64, "the stream read another number of points");
    let back = io::read(&output);
    assert!(back.is_ok(), "the streamed file does not read back: {:?}", back.err());
    let Ok(back) = back else { return };
    // A PLY coordinate keeps its type: a decimal in an ascii float property
    // is rounded to single precision when written.
    let same_bits = |a: f64, b: f64| a.to_bits() == b.to_bits() || (format == Format::Ply && a as f32 == b as f32);
    let same = back
        .positions()
        .iter()
        .zip(mesh.positions())
        .all(|(a, b)| same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z));
    // LAS positions are re-quantised: exact for the files of the tests, not
    // for a header whose offset dwarfs its scale.
    let exact = same || format == Format::Las;
    assert!(exact && back.vertex_count() == mesh.vertex_count(), "the stream moved points that the identity keeps");
}

/// Reads `data` as a volume mesh of `format`; what reads is certified, and
/// written in its own format reads again with the same points and cells (the
/// Gmsh parser that reads is the one that streams).
#[cfg(feature = "volume")]
pub fn volume(format: crate::volume::VolumeFormat, data: &[u8]) {
    use crate::volume::VolumeMesh;
    let name = std::path::Path::new("fuzz");
    let Ok(mesh) = VolumeMesh::from_bytes(data, format, name) else {
        return;
    };
    let _ = mesh.certificate();
    let bytes = mesh.to_bytes(format);
    assert!(bytes.is_ok(), "what reads is written: {bytes:?}");
    let Ok(bytes) = bytes else { return };
    let back = VolumeMesh::from_bytes(&bytes, format, name);
    assert!(back.is_ok(), "what is written reads: {:?}", back.as_ref().err());
    let Ok(back) = back else { return };
    assert_eq!(back.points(), mesh.points());
    assert_eq!(back.cell_count(), mesh.cell_count());
    for i in 0..mesh.cell_count() {
        assert_eq!(back.cell(i), mesh.cell(i), "cell {i}");
    }
    // What reads whole streams, to the bytes the whole-file path writes (a
    // stream checks less: it copies the data sections without reading them).
    let Ok(dir) = tempfile::tempdir() else { return };
    let ext = match format {
        crate::volume::VolumeFormat::Gmsh => "msh",
        crate::volume::VolumeFormat::VtkLegacy => "vtk",
        crate::volume::VolumeFormat::Vtu => "vtu",
    };
    let (input, output) = (dir.path().join(format!("in.{ext}")), dir.path().join(format!("out.{ext}")));
    if !crate::volume::streams(&input) || std::fs::write(&input, data).is_err() {
        return;
    }
    let identity = spacewarp::Identity;
    let streamed = crate::volume::deform_file(&input, &output, &identity, &mut |_| true, &|_| {});
    assert!(streamed.is_ok(), "what reads whole streams: {:?}", streamed.err().map(|e| e.to_string()));
    assert_eq!(std::fs::read(&output).ok(), Some(bytes), "the stream writes what the whole-file path writes");
}
