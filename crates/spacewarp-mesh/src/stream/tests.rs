use super::*;
use crate::io::{self, Format, Location, WriteOptions};
use spacewarp::recipe::Recipe;
use spacewarp::Deformation;
use std::path::Path;

/// A twist, a bend, and a ball sweeper whose support holds some of the points
/// only (points outside it must keep their bits).
fn recipe() -> Recipe {
    Recipe::from_toml(
        r#"
[[deform]]
kind = "twist"
range = [-1.0, 1.0]
angle_deg = 75.0

[[deform]]
kind = "bend"
range = [-0.5, 0.5]
angle_deg = 40.0

[[deform]]
kind = "sweeper"
tool = { shape = "ball", center = [0.6, 0.0, 0.0], radius = 0.5 }
motion = { translate = [0.2, 0.1, 0.0] }
"#,
    )
    .unwrap()
}

fn points(n: usize) -> Vec<DVec3> {
    spacewarp::testing::cloud(n, DVec3::new(0.1, -0.05, 0.0), 1.1)
}

/// The in-memory result: the whole file read, deformed and kept in memory.
fn in_memory(path: &Path) -> Mesh {
    let mesh = io::read(path).unwrap();
    crate::run::apply(&mesh, &recipe(), None, || {}).unwrap()
}

fn stream(input: &Path, output: &Path, chunk: usize, write: WriteOptions) -> Result<Summary, StreamError> {
    let f = recipe().build().unwrap();
    deform_file(input, output, &f, Options { chunk, write }, &|_| {})
}

fn bits(p: &[DVec3]) -> Vec<[u64; 3]> {
    p.iter().map(|q| q.to_array().map(f64::to_bits)).collect()
}

/// Chunk sizes that split the file into one point, a few uneven parts, and one part.
const CHUNKS: [usize; 4] = [1, 7, 100, 1 << 20];

#[test]
fn ply_xyz_in_every_encoding_stream_to_the_in_memory_result_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = Mesh::points(points(333)).unwrap();
    let normals: Vec<DVec3> = mesh.positions().iter().map(|p| (*p + DVec3::X).normalize()).collect();
    let with_normals = mesh.clone().with_normals(normals).unwrap();
    let cases = [
        ("le.ply", &mesh, WriteOptions::default()),
        ("be.ply", &mesh, WriteOptions { big_endian: true, ..Default::default() }),
        ("ascii.ply", &mesh, WriteOptions { ascii: true, ..Default::default() }),
        ("normals.ply", &with_normals, WriteOptions::default()),
        ("plain.xyz", &mesh, WriteOptions::default()),
        ("normals.xyz", &with_normals, WriteOptions::default()),
    ];
    for (name, m, options) in cases {
        let input = dir.path().join(name);
        io::write(m, &input, options).unwrap();
        let expected = in_memory(&input);
        assert!(expected.positions().iter().zip(m.positions()).any(|(a, b)| a != b));
        for out_ext in ["ply", "xyz"] {
            for chunk in CHUNKS {
                let output = dir.path().join(format!("out-{chunk}-{name}.{out_ext}"));
                let summary = stream(&input, &output, chunk, WriteOptions::default()).unwrap();
                assert_eq!(summary.points, 333);
                let back = io::read(&output).unwrap();
                assert_eq!(bits(back.positions()), bits(expected.positions()), "{name} -> {out_ext}, chunk {chunk}");
                match (back.normals(), expected.normals()) {
                    (Some(a), Some(b)) => assert_eq!(bits(a), bits(b), "{name}: normals"),
                    (None, None) => {}
                    _ => panic!("{name}: normals lost or invented"),
                }
            }
        }
        // The same bytes as the whole-file writer where the layouts agree.
        if name == "plain.xyz" || name == "le.ply" || name == "normals.ply" {
            let streamed = dir.path().join(format!("same-{name}"));
            stream(&input, &streamed, 10, WriteOptions::default()).unwrap();
            let whole = io::to_bytes(&expected, Format::from_path(&input).unwrap(), WriteOptions::default()).unwrap();
            let streamed = std::fs::read(&streamed).unwrap();
            if name.ends_with(".xyz") {
                assert_eq!(streamed, whole, "{name}");
            } else {
                // The PLY bodies agree; the headers' comments may differ.
                let body = |b: &[u8]| b[io::ply::parse_header(b).unwrap().body_start..].to_vec();
                assert_eq!(body(&streamed), body(&whole), "{name}");
            }
        }
    }
}

/// A PLY point set with colours, a float x, y, z and a confidence, as a
/// scanner writes it.
fn scanner_ply(encoding: &str, pts: &[DVec3]) -> Vec<u8> {
    let mut h = format!(
        "ply\nformat {encoding} 1.0\ncomment scanner 7\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty double confidence\n\
         element face 0\nproperty list uchar int vertex_indices\nend_header\n",
        pts.len()
    )
    .into_bytes();
    for (i, p) in pts.iter().enumerate() {
        let (r, g, b, c) = ((i % 256) as u8, (i * 7 % 256) as u8, 200u8, i as f64 / 3.0);
        if encoding == "ascii" {
            h.extend_from_slice(format!("{} {} {} {r} {g} {b} {c}\n", p.x as f32, p.y as f32, p.z as f32).as_bytes());
        } else {
            for v in [p.x as f32, p.y as f32, p.z as f32] {
                h.extend_from_slice(&v.to_le_bytes());
            }
            h.extend_from_slice(&[r, g, b]);
            h.extend_from_slice(&c.to_le_bytes());
        }
    }
    h
}

#[test]
fn a_ply_keeps_its_other_properties_and_rounds_float_coordinates_to_single_precision() {
    let dir = tempfile::tempdir().unwrap();
    let pts = points(200);
    for encoding in ["binary_little_endian", "ascii"] {
        let input = dir.path().join(format!("scan-{encoding}.ply"));
        std::fs::write(&input, scanner_ply(encoding, &pts)).unwrap();
        let expected = in_memory(&input);
        for (chunk, out) in [(1, WriteOptions::default()), (64, WriteOptions { ascii: true, ..Default::default() })] {
            let output = dir.path().join(format!("out-{chunk}-{encoding}.ply"));
            stream(&input, &output, chunk, out).unwrap();
            let bytes = std::fs::read(&output).unwrap();
            let header = io::ply::parse_header(&bytes).unwrap();
            assert!(header.comments.iter().any(|c| c == "comment scanner 7"));
            let names: Vec<String> = header.elements[0]
                .props
                .iter()
                .map(|p| match p {
                    Property::Scalar(s, n) => format!("{} {n}", s.name()),
                    Property::List(..) => "list".into(),
                })
                .collect();
            assert_eq!(
                names,
                ["float x", "float y", "float z", "uchar red", "uchar green", "uchar blue", "double confidence"]
            );
            // The rest of each vertex is as it was; x, y, z are the in-memory
            // result rounded to float.
            let layout = ply_layout(&output).unwrap().unwrap();
            let mut source = Source::open(&output).unwrap();
            let mut values = Vec::new();
            while let Some(c) = source.next(50).unwrap() {
                values.extend(c.values);
            }
            assert_eq!(layout.props.len(), 7);
            for (i, row) in values.chunks_exact(7).enumerate() {
                // A float in binary is the f32; in text, the f32's shortest decimal.
                let single = |v: f64| {
                    let f = v as f32;
                    if out.ascii {
                        f.to_string().parse::<f64>().unwrap()
                    } else {
                        f64::from(f)
                    }
                };
                let e = expected.positions()[i];
                assert_eq!(row[..3], [single(e.x), single(e.y), single(e.z)], "vertex {i}");
                let (r, g, c) = ((i % 256) as f64, (i * 7 % 256) as f64, i as f64 / 3.0);
                assert_eq!(row[3..], [r, g, 200.0, c], "vertex {i}");
            }
        }
    }
}

#[cfg(feature = "las")]
mod las_files {
    use super::*;

    /// Files found by fuzzing, whose claims the `las` and `laz` crates would
    /// follow (155 TB; a chunk table past the end, read differently from a
    /// file and from a buffer; items of the wrong size, decoded for minutes
    /// or into 3 GB; 1.8 GB; 1 GB; two panics):
    /// refused from their headers, by the whole-file reader and by the
    /// stream alike.
    #[test]
    fn hostile_laz_claims_are_refused_before_decoding() {
        let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/las");
        let dir = tempfile::tempdir().unwrap();
        for (file, says) in [
            ("regression-oom-evlr-length", "claims 155344672129024 bytes where the file has 199"),
            (
                "regression-laz-cursor-and-file-disagree",
                "the LAZ chunk table is at byte 25614222880670136, past the end",
            ),
            ("regression-hang-laz-chunk-table-past-the-end", "gives its item of type 7 72 bytes (that type has 8)"),
            (
                "regression-panic-laz-variable-chunks-no-table",
                "chunks are of variable size, and the chunk table lists none",
            ),
            ("regression-hang-laz-item-size", "gives its item of type 7 26887 bytes (that type has 8)"),
            (
                "regression-oom-laz-items-shorter-than-record",
                "items make 38-byte points where the header's point records are 294",
            ),
            (
                "regression-slow-laz-items-shorter-than-record",
                "items make 38-byte points where the header's point records are 294",
            ),
            ("regression-oom-laz-chunk-point-count", "claims 1852142712 points where the header declares 4"),
            ("regression-oom-laz-layer-size", "claims 1073741833 bytes for its layer 1"),
            ("regression-panic-laz-no-items", "lists 0 compressed items"),
        ] {
            let path = dir.path().join(format!("{file}.laz"));
            std::fs::copy(corpus.join(file), &path).unwrap();
            let whole = io::read(&path).map(|_| ()).unwrap_err().to_string();
            assert!(whole.contains(says), "{file}: {whole}");
            let streamed = stream(&path, &dir.path().join("out.laz"), 7, WriteOptions::default()).unwrap_err();
            assert!(streamed.to_string().contains(says), "{file}: {streamed}");
        }
    }

    /// A LAZ file (found by fuzzing) whose garbage decodes as a long chain of
    /// GPS time sequence switches, each a call deeper in the `laz` crate:
    /// an error, not a stack overflow (an abort), on the test's small stack.
    #[test]
    fn a_deep_gps_time_chain_is_an_error() {
        let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/las");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("in.laz");
        std::fs::copy(corpus.join("regression-stack-overflow-gps-time-switches"), &path).unwrap();
        let whole = io::read(&path).map(|_| ()).unwrap_err().to_string();
        assert!(whole.contains("at point 0"), "{whole}");
        let streamed = std::thread::Builder::new()
            .stack_size(1 << 20)
            .spawn(move || stream(&path, &path.with_extension("ply"), 3, WriteOptions::default()).map(|_| ()))
            .unwrap()
            .join()
            .unwrap();
        assert!(streamed.is_err());
    }

    /// A LAS 1.2 file (found by fuzzing) with a point of return number 6,
    /// which LAS 1.2 cannot hold: it reads, and streams into PLY; the LAS
    /// writer refuses it with the points named, and leaves no output.
    #[test]
    fn a_record_the_las_writer_refuses_is_named() {
        let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/las");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("in.las");
        std::fs::copy(corpus.join("regression-las12-return-number-6"), &path).unwrap();
        let whole = io::read(&path).unwrap();
        let ply = dir.path().join("out.ply");
        stream(&path, &ply, 7, WriteOptions::default()).unwrap();
        assert_eq!(io::read(&ply).unwrap().vertex_count(), whole.vertex_count());
        let las = dir.path().join("out.las");
        let e = stream(&path, &las, 7, WriteOptions::default()).unwrap_err();
        assert!(matches!(e, StreamError::Write(_)), "{e}");
        let m = e.to_string();
        assert!(m.contains("out.las") && m.contains("has return number 6, which a LAS 1.2 file cannot hold"), "{m}");
        assert!(!las.exists());
    }

    /// A LAS 1.4 file of point format 8 (GPS time, RGB, NIR) with extra
    /// attributes in every field, or its LAZ.
    fn write_las(path: &Path, pts: &[DVec3], compressed: bool) {
        let mut b = las::Builder::from((1, 4));
        b.point_format = las::point::Format::new(8).unwrap();
        b.point_format.is_compressed = compressed;
        b.transforms = las::Vector {
            x: las::Transform { scale: 1e-6, offset: 0.25 },
            y: las::Transform { scale: 2e-6, offset: -3.0 },
            z: las::Transform { scale: 1e-6, offset: 10.0 },
        };
        let header = b.into_header().unwrap();
        let mut w = las::Writer::from_path(path, header).unwrap();
        for (i, p) in pts.iter().enumerate() {
            let point = las::Point {
                x: p.x + 0.25,
                y: p.y - 3.0,
                z: p.z + 10.0,
                intensity: (i * 13 % 65536) as u16,
                return_number: 1 + (i % 3) as u8,
                number_of_returns: 3,
                classification: las::point::Classification::new((i % 10) as u8).unwrap(),
                scan_angle: (i % 90) as f32,
                user_data: (i % 251) as u8,
                point_source_id: 7,
                gps_time: Some(1e9 + i as f64 * 0.001),
                color: Some(las::Color { red: i as u16, green: 2 * i as u16, blue: 3 }),
                nir: Some(99),
                ..Default::default()
            };
            w.write_point(point).unwrap();
        }
        w.close().unwrap();
    }

    fn records(path: &Path) -> (las::Header, Vec<Vec<u8>>) {
        let mut r = las::Reader::from_path(path).unwrap();
        let data = r.read_all().unwrap();
        let len = data.record_len();
        (r.header().clone(), data.raw_bytes().chunks_exact(len).map(<[u8]>::to_vec).collect())
    }

    #[test]
    fn las_and_laz_keep_every_attribute_and_requantise_x_y_z_with_the_files_scale() {
        let dir = tempfile::tempdir().unwrap();
        let pts = points(300);
        for (name, compressed) in [("in.las", false), ("in.laz", true)] {
            let input = dir.path().join(name);
            write_las(&input, &pts, compressed);
            // Read whole, the positions are scale · X + offset.
            let expected = in_memory(&input);
            let (in_header, in_records) = records(&input);
            let quantum = io::las::Quantum::of(&in_header);
            for (chunk, out) in [(1, "out.las"), (7, "out.laz"), (1 << 20, "all.las")] {
                let output = dir.path().join(format!("{chunk}-{name}-{out}"));
                stream(&input, &output, chunk, WriteOptions::default()).unwrap();
                let (header, recs) = records(&output);
                assert_eq!(header.point_format().to_u8().unwrap(), 8);
                assert_eq!(header.point_format().is_compressed, out.ends_with(".laz"));
                assert_eq!(header.transforms(), in_header.transforms());
                assert_eq!(header.number_of_points(), 300);
                assert_eq!(recs.len(), 300);
                for (i, (rec, orig)) in recs.iter().zip(&in_records).enumerate() {
                    assert_eq!(rec[12..], orig[12..], "{name} -> {out}: the attributes of point {i}");
                    let mut want = orig.clone();
                    quantum.encode(expected.positions()[i], &mut want).unwrap();
                    assert_eq!(rec[..12], want[..12], "{name} -> {out}: X, Y, Z of point {i}");
                }
                // The bounds are those of the moved points.
                let b = header.bounds();
                let back = io::read(&output).unwrap();
                let bb = back.bounding_box().unwrap();
                assert!((b.min.x - bb.min().x).abs() < 1e-5 && (b.max.z - bb.max().z).abs() < 1e-5);
            }
            // LAS to PLY keeps the positions, exactly as read.
            let ply = dir.path().join(format!("{name}.ply"));
            stream(&input, &ply, 11, WriteOptions::default()).unwrap();
            assert_eq!(bits(io::read(&ply).unwrap().positions()), bits(expected.positions()));
        }
    }

    #[test]
    fn a_point_that_leaves_the_range_of_the_files_integers_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.las");
        write_las(&input, &points(40), false);
        let output = dir.path().join("out.las");
        std::fs::write(&output, b"kept").unwrap();
        // x · 10⁴ leaves ±2³¹ steps of 10⁻⁶ (±2147).
        let big = Compose::new(vec![Box::new(Scale(1e4))]);
        let e = deform_file(&input, &output, &big, Options::default(), &|_| {}).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("out.las") && m.contains("point ") && m.contains("scale 0.000001"), "{m}");
        assert_eq!(std::fs::read(&output).unwrap(), b"kept");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2, "a temporary file was left");
    }

    #[test]
    fn a_las_file_is_written_from_a_las_input_only() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.xyz");
        std::fs::write(&input, "1 2 3\n").unwrap();
        let e = stream(&input, &dir.path().join("out.las"), 10, WriteOptions::default()).unwrap_err();
        assert!(e.to_string().contains("from LAS inputs only"), "{e}");
    }

    #[test]
    fn a_las_file_shorter_than_its_header_says_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.las");
        write_las(&input, &points(100), false);
        let bytes = std::fs::read(&input).unwrap();
        std::fs::write(&input, &bytes[..bytes.len() - 500]).unwrap();
        let output = dir.path().join("out.ply");
        let e = stream(&input, &output, 16, WriteOptions::default()).unwrap_err();
        assert!(matches!(e, StreamError::Read(_)), "{e}");
        assert!(e.to_string().contains("in.las"), "{e}");
        assert!(!output.exists());
    }
}

/// Scales space about the origin: sends far points out of a file's range.
#[derive(Debug)]
struct Scale(f64);

impl Deformation for Scale {
    fn apply(&self, p: DVec3) -> DVec3 {
        p * self.0
    }
    fn jacobian(&self, _: DVec3) -> glam::DMat3 {
        glam::DMat3::from_diagonal(DVec3::splat(self.0))
    }
}

#[test]
fn malformed_inputs_name_the_line_or_byte_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("out.ply");
    let xyz = dir.path().join("bad.xyz");
    std::fs::write(&xyz, "x,y,z\n1,2,3\n4,5,6\n7,8\n").unwrap();
    let e = stream(&xyz, &output, 1, WriteOptions::default()).unwrap_err();
    let StreamError::Read(r) = &e else { panic!("{e}") };
    assert_eq!(r.location, Location::Line(4), "{e}");

    let ply = dir.path().join("short.ply");
    let mut bytes = io::to_bytes(&Mesh::points(points(10)).unwrap(), Format::Ply, WriteOptions::default()).unwrap();
    bytes.truncate(bytes.len() - 5);
    std::fs::write(&ply, &bytes).unwrap();
    let e = stream(&ply, &output, 4, WriteOptions::default()).unwrap_err();
    let StreamError::Read(r) = &e else { panic!("{e}") };
    assert!(matches!(r.location, Location::Byte(_)) && r.message.contains("truncated"), "{e}");

    let nan = dir.path().join("nan.xyz");
    std::fs::write(&nan, "1 2 3\n1 NaN 3\n").unwrap();
    let e = stream(&nan, &output, 4, WriteOptions::default()).unwrap_err();
    assert!(e.to_string().contains("nan.xyz:2"), "{e}");
    assert!(!output.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3, "a temporary file was left");
}

#[test]
fn a_point_sent_to_infinity_is_named_and_the_old_output_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.xyz");
    std::fs::write(&input, "1 2 3\n1e300 0 0\n").unwrap();
    let output = dir.path().join("out.xyz");
    std::fs::write(&output, "old\n").unwrap();
    let f = Compose::new(vec![Box::new(Scale(1e10))]);
    let e = deform_file(&input, &output, &f, Options { chunk: 1, ..Options::default() }, &|_| {}).unwrap_err();
    let StreamError::NonFinite(e) = e else { panic!("{e}") };
    assert_eq!((e.index, e.input), (1, DVec3::new(1e300, 0.0, 0.0)), "{e}");
    assert!(e.output.x.is_infinite());
    assert_eq!(std::fs::read_to_string(&output).unwrap(), "old\n");
}

#[test]
fn what_streams_and_what_loads_whole() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("sphere.ply");
    io::write(&crate::primitives::icosphere(1.0, 1), &mesh, WriteOptions::default()).unwrap();
    let cloud = dir.path().join("cloud.ply");
    io::write(&Mesh::points(points(5)).unwrap(), &cloud, WriteOptions::default()).unwrap();
    assert!(!streams(&mesh), "a mesh with faces loads whole");
    assert!(streams(&cloud));
    assert!(streams(Path::new("any.xyz")) && streams(Path::new("a.CSV")));
    assert!(!streams(Path::new("m.obj")) && !streams(Path::new("m.stl")));
    assert_eq!(streams(Path::new("scan.laz")), cfg!(feature = "las"));
}

#[test]
fn progress_reaches_the_input_size() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.ply");
    io::write(&Mesh::points(points(1000)).unwrap(), &input, WriteOptions::default()).unwrap();
    let size = std::fs::metadata(&input).unwrap().len();
    let seen = std::sync::Mutex::new(Vec::new());
    let f = recipe().build().unwrap();
    deform_file(&input, &dir.path().join("o.ply"), &f, Options { chunk: 100, ..Options::default() }, &|b| {
        seen.lock().unwrap().push(b);
    })
    .unwrap();
    let seen = seen.into_inner().unwrap();
    assert_eq!(seen.len(), 10);
    assert!(seen.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(*seen.last().unwrap(), size);
}
