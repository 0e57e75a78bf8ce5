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

/// Reads `data` as `format`; what reads is written in every format and read back.
pub fn mesh(format: Format, data: &[u8]) {
    let Ok(mesh) = io::from_bytes(data, format, "fuzz") else {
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
