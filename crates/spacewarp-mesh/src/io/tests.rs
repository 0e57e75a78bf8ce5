use super::*;
use crate::primitives;
use glam::DVec3;

fn sample() -> Mesh {
    let mut m = primitives::icosphere(1.3, 1);
    // Coordinates that need all 17 digits.
    let (p, n, f) = m.clone().into_parts();
    let p: Vec<DVec3> = p.into_iter().map(|q| q * (1.0 + 1e-13) + DVec3::new(0.1, -1.0 / 3.0, 1e-7)).collect();
    m = Mesh::new(p, f).unwrap().with_normals(n.unwrap()).unwrap();
    m
}

fn round_trip(format: Format, options: WriteOptions) -> Mesh {
    let bytes = to_bytes(&sample(), format, options).unwrap();
    from_bytes(&bytes, format, "test").unwrap()
}

#[test]
fn exact_formats_round_trip_bit_for_bit() {
    let m = sample();
    for (format, options) in [
        (Format::Obj, WriteOptions::default()),
        (Format::Off, WriteOptions::default()),
        (Format::Ply, WriteOptions { ascii: true, ..Default::default() }),
        (Format::Ply, WriteOptions::default()),
        (Format::Ply, WriteOptions { big_endian: true, ..Default::default() }),
    ] {
        let back = round_trip(format, options);
        assert_eq!(back.positions(), m.positions(), "{format:?} {options:?}");
        assert_eq!(back.faces(), m.faces(), "{format:?}");
        let (a, b) = (back.normals().unwrap(), m.normals().unwrap());
        for (x, y) in a.iter().zip(b) {
            assert!((*x - *y).length() < 1e-15, "{format:?}");
        }
    }
    let xyz = round_trip(Format::Xyz, WriteOptions::default());
    assert_eq!(xyz.positions(), m.positions());
    assert!(xyz.is_point_set() && xyz.normals().is_some());
}

#[test]
fn single_precision_formats_round_trip_to_f32() {
    let m = sample();
    for (format, ascii) in [(Format::Stl, false), (Format::Stl, true), (Format::Glb, false)] {
        let back = round_trip(format, WriteOptions { ascii, ..Default::default() });
        assert_eq!(back.faces().len(), m.faces().len(), "{format:?}");
        assert_eq!(back.vertex_count(), m.vertex_count(), "{format:?}: welded back to shared vertices");
        // Same triangles, up to f32 rounding.
        for f in 0..m.faces().len() {
            for (a, b) in back.triangle(f).iter().zip(m.triangle(f)) {
                assert!((*a - b).length() < 1e-6, "{format:?}");
            }
        }
    }
    assert!(round_trip(Format::Glb, WriteOptions::default()).normals().is_some());
}

#[test]
fn point_sets_round_trip_in_point_formats() {
    let pts = Mesh::points(vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(-0.1, 1e-300, 7.5)]).unwrap();
    for format in [Format::Ply, Format::Xyz, Format::Obj, Format::Off, Format::Glb] {
        let bytes = to_bytes(&pts, format, WriteOptions::default()).unwrap();
        let back = from_bytes(&bytes, format, "p").unwrap();
        assert!(back.is_point_set(), "{format:?}");
        assert_eq!(back.vertex_count(), 2);
    }
    assert!(to_bytes(&pts, Format::Stl, WriteOptions::default()).is_err());
}

fn err(text: &[u8], format: Format) -> ReadError {
    from_bytes(text, format, "bad").unwrap_err()
}

#[test]
fn text_errors_name_the_line() {
    let e = err(b"v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n", Format::Obj);
    assert_eq!(e.location, Location::Line(3), "{e}");
    assert!(e.to_string().starts_with("bad:3:"), "{e}");
    let e = err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", Format::Obj);
    assert_eq!(e.location, Location::Line(4), "{e}");
    let e = err(b"v 0 0 0\nv nan 0 0\n", Format::Obj);
    assert_eq!(e.location, Location::Line(2), "{e}");
    let e = err(b"v 0 0 inf\n", Format::Obj);
    assert!(e.to_string().contains("not finite"), "{e}");
    let e = err(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", Format::Off);
    assert_eq!(e.location, Location::Line(6), "{e}");
    let e = err(b"1 2 3\n4 5\n", Format::Xyz);
    assert_eq!(e.location, Location::Line(2), "{e}");
    let e = err(b"x,y,z\n1,2,3\n4,5,NaN\n", Format::Xyz);
    assert_eq!(e.location, Location::Line(3), "{e}");
    let e = err(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 one\n", Format::Ply);
    assert_eq!(e.location, Location::Line(9), "{e}");
    let e = err(b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n", Format::Stl);
    assert_eq!(e.location, Location::Line(5), "{e}");
    assert!(from_bytes(b"# nothing\n", Format::Xyz, "e").is_err());
}

#[test]
fn binary_errors_name_the_byte() {
    let full = to_bytes(&sample(), Format::Ply, WriteOptions::default()).unwrap();
    let cut = &full[..full.len() - 7];
    let e = err(cut, Format::Ply);
    assert!(matches!(e.location, Location::Byte(_)), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");
    let stl = to_bytes(&sample(), Format::Stl, WriteOptions::default()).unwrap();
    let e = err(&stl[..stl.len() - 60], Format::Stl);
    assert!(matches!(e.location, Location::Byte(_)) && e.to_string().contains("truncated"), "{e}");
    let e = err(&stl[..40], Format::Stl);
    assert!(e.to_string().contains("truncated"), "{e}");
    // NaN in binary STL.
    let mut bad = stl.clone();
    bad[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(err(&bad, Format::Stl).to_string().contains("not finite"));
    // Face index out of range in binary PLY.
    let tri = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]]).unwrap();
    let mut ply = to_bytes(&tri, Format::Ply, WriteOptions::default()).unwrap();
    let n = ply.len();
    ply[n - 4..].copy_from_slice(&9i32.to_le_bytes());
    assert!(err(&ply, Format::Ply).to_string().contains("vertex 9"));
    assert!(err(b"glTF garbage", Format::Glb).to_string().contains("glTF"));
}

/// A GLB container around a JSON chunk.
fn glb(json: &str) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut out = Vec::new();
    for w in [0x4654_6C67_u32, 2, (12 + 8 + j.len()) as u32, j.len() as u32, 0x4E4F_534A] {
        out.extend_from_slice(&w.to_le_bytes());
    }
    out.extend_from_slice(&j);
    out
}

#[test]
fn gltf_documents_that_name_missing_parts_say_which() {
    for (json, says) in [
        (r#"{"asset":{"version":"2.0"},"nodes":[{"mesh":3}]}"#, "nodes[0].mesh: Index out of bounds"),
        (r#"{"asset":{"version":"2.0"},"scene":4}"#, "scene: Index out of bounds"),
        (r#"{"asset":{"version":"2.0"},"bufferViews":[{"buffer":4,"byteLength":12}]}"#, "bufferViews[0].buffer"),
        (
            r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":2}}]}]}"#,
            "mesh 0, primitive 0 names accessor 2, but there are 0",
        ),
    ] {
        let m = err(&glb(json), Format::Glb).to_string();
        assert!(m.contains(says), "{m}");
        assert_eq!(m.matches("invalid glTF").count(), 1, "{m}");
    }
}

#[test]
fn files_are_written_atomically_and_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.ply");
    write(&sample(), &path, WriteOptions::default()).unwrap();
    assert_eq!(read(&path).unwrap().positions(), sample().positions());
    let entries = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(entries, 1, "no temporary file left behind");
    let empty = dir.path().join("e.obj");
    std::fs::write(&empty, b"").unwrap();
    let e = read(&empty).unwrap_err();
    assert!(e.to_string().contains("e.obj") && e.to_string().contains("empty"), "{e}");
    assert!(read(&dir.path().join("m.unknown")).is_err());
    assert!(write(&sample(), &dir.path().join("missing/x.obj"), WriteOptions::default()).is_err());
}
