use super::*;
use glam::DMat3;
use vtkio::model::{
    Attribute, Attributes, CellType, Cells as VtkCells, DataSet, UnstructuredGridPiece, VertexNumbers, Vtk,
};

/// A shift and a shear: an affine map whose images are easy to check.
#[derive(Debug)]
struct Shear;

impl spacewarp::Deformation for Shear {
    fn apply(&self, p: DVec3) -> DVec3 {
        DVec3::new(p.x + 0.5 * p.z + 0.25, p.y - 0.125, p.z * 2.0)
    }
    fn jacobian(&self, _p: DVec3) -> DMat3 {
        DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(0.5, 0.0, 2.0))
    }
}

fn path(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(name)
}

/// Every VTK cell type but the polyhedron (whose legacy form needs a face
/// list), one cell each, with as many nodes as the type has (or 5 where it
/// varies), over 150 points; point and cell data.
fn vtk_every_cell(f32_points: bool) -> Vtk {
    let fixed = |t: CellType| -> usize {
        use CellType::*;
        match t {
            Vertex => 1,
            Line => 2,
            Triangle => 3,
            Pixel | Quad | Tetra => 4,
            Pyramid => 5,
            Wedge | QuadraticTriangle | QuadraticLinearQuad => 6,
            BiquadraticTriangle => 7,
            Voxel | Hexahedron | QuadraticQuad => 8,
            BiquadraticQuad => 9,
            QuadraticTetra => 10,
            QuadraticLinearWedge => 12,
            QuadraticPyramid => 13,
            QuadraticWedge => 15,
            BiquadraticQuadraticWedge => 18,
            QuadraticHexahedron => 20,
            BiquadraticQuadraticHexahedron => 24,
            TriquadraticHexahedron => 27,
            QuadraticEdge => 3,
            CubicLine => 4,
            _ => 5,
        }
    };
    let types: Vec<CellType> = vtk::ALL.iter().copied().filter(|&t| t != CellType::Polyhedron).collect();
    let n_points = 150u32;
    let mut vertices = Vec::new();
    for (i, &t) in types.iter().enumerate() {
        let n = fixed(t) as u32;
        vertices.push(n);
        vertices.extend((0..n).map(|k| (i as u32 * 3 + k) % n_points));
    }
    let coords: Vec<f64> = (0..n_points * 3).map(|i| f64::from(i) * 0.37 - 20.0).collect();
    let points = if f32_points { coords.iter().map(|&c| c as f32).collect::<Vec<f32>>().into() } else { coords.into() };
    let data = Attributes {
        point: vec![Attribute::scalars("pressure", 1).with_data((0..n_points).map(f64::from).collect::<Vec<f64>>())],
        cell: vec![Attribute::scalars("zone", 1).with_data((0..types.len() as i32).collect::<Vec<i32>>())],
    };
    Vtk {
        version: vtkio::model::Version::new_legacy(4, 2),
        title: "every cell".into(),
        byte_order: vtkio::model::ByteOrder::BigEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points,
            cells: VtkCells { cell_verts: VertexNumbers::Legacy { num_cells: types.len() as u32, vertices }, types },
            data,
        }),
    }
}

fn vtk_bytes(v: Vtk, format: VolumeFormat, ascii: bool) -> Vec<u8> {
    let mut out = Vec::new();
    match format {
        VolumeFormat::Vtu => v.write_xml(&mut out).map(|()| out).unwrap_or_default(),
        _ if ascii => {
            let mut s = String::new();
            v.write_legacy_ascii(&mut s).map(|()| s.into_bytes()).unwrap_or_default()
        }
        _ => v.write_legacy(&mut out).map(|()| out).unwrap_or_default(),
    }
}

/// The piece of a parsed file.
fn piece(bytes: &[u8], format: VolumeFormat) -> UnstructuredGridPiece {
    let v = match format {
        VolumeFormat::Vtu => Vtk::parse_xml(bytes),
        _ => Vtk::parse_legacy_be(bytes),
    }
    .expect("written file parses");
    match v.data {
        DataSet::UnstructuredGrid { mut pieces, .. } => match pieces.remove(0) {
            vtkio::model::Piece::Inline(p) => *p,
            _ => panic!("not inline"),
        },
        _ => panic!("not an unstructured grid"),
    }
}

/// Every cell type through legacy ASCII, legacy binary and XML, with f64 and
/// f32 points, into each of the VTK formats: the same cells and types, the
/// same point and cell data, and the points moved.
#[test]
fn vtk_round_trips_every_cell_type() {
    for f32_points in [false, true] {
        for (from, ascii) in
            [(VolumeFormat::VtkLegacy, true), (VolumeFormat::VtkLegacy, false), (VolumeFormat::Vtu, false)]
        {
            let original = vtk_every_cell(f32_points);
            let input = vtk_bytes(original.clone(), from, ascii);
            let mut mesh = VolumeMesh::from_bytes(&input, from, &path("every.vtk")).expect("reads");
            assert_eq!(mesh.cell_count(), 58);
            assert_eq!(mesh.points().len(), 150);
            let counts = mesh.cell_counts();
            for name in [
                "tetra",
                "hexahedron",
                "wedge",
                "pyramid",
                "voxel",
                "tetra10",
                "hexahedron27",
                "VTK_LAGRANGE_HEXAHEDRON",
            ] {
                assert_eq!(counts.get(name), Some(&1), "{name}: {counts:?}");
            }
            let before = mesh.points().to_vec();
            mesh.deform(&Shear).expect("finite");
            for to in [VolumeFormat::VtkLegacy, VolumeFormat::Vtu] {
                let out = mesh.to_bytes(to).expect("writes");
                let p = piece(&out, to);
                let want = piece(&vtk_bytes(original.clone(), VolumeFormat::VtkLegacy, true), VolumeFormat::VtkLegacy);
                assert_eq!(p.cells.types, want.cells.types);
                assert_eq!(p.cells.cell_verts.clone().into_xml(), want.cells.cell_verts.clone().into_xml());
                assert_eq!(values(&p.data), values(&want.data), "{from:?} ascii {ascii} -> {to:?}");
                if to == from {
                    assert_eq!(p.data, piece(&input, from).data, "{from:?} ascii {ascii}: the attributes as they came");
                }
                let got = p.points.cast_into::<f64>().expect("numbers");
                assert_eq!(matches!(p.points, IOBufferKind::F32(_)), f32_points, "precision kept");
                for (i, b) in before.iter().enumerate() {
                    let w = spacewarp::Deformation::apply(&Shear, *b);
                    let g = DVec3::new(got[3 * i], got[3 * i + 1], got[3 * i + 2]);
                    let tol = if f32_points { 1e-5 * w.length().max(1.0) } else { 0.0 };
                    assert!((g - w).length() <= tol, "{from:?} -> {to:?}: point {i}: {g} != {w}");
                }
                // And the written file reads back to the same mesh.
                let again = VolumeMesh::from_bytes(&out, to, &path("again")).expect("reads back");
                assert_eq!(again.cells, mesh.cells);
            }
            assert!(mesh.to_bytes(VolumeFormat::Gmsh).is_err());
        }
    }
}

use vtkio::model::IOBuffer as IOBufferKind;

/// The names and values of a piece's point and cell data.
fn values(a: &Attributes) -> Vec<(String, Vec<f64>)> {
    a.point
        .iter()
        .chain(&a.cell)
        .map(|x| match x {
            Attribute::DataArray(d) => (d.name.clone(), d.data.cast_into::<f64>().unwrap_or_default()),
            Attribute::Field { name, .. } => (name.clone(), vec![]),
        })
        .collect()
}

/// A file whose points are the corners of cells of known quality, in VTK's
/// order: a cube, a cube sheared by x += z, and a VTK wedge (first triangle
/// clockwise seen from the second) that is ideal.
#[test]
fn certificate_of_a_vtk_file() {
    let h = 3f64.sqrt() / 2.0;
    let mut coords = vec![];
    let cube = [
        [0., 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
        [0., 0., 1.],
        [1., 0., 1.],
        [1., 1., 1.],
        [0., 1., 1.],
    ];
    for c in cube {
        coords.extend(c);
    }
    for c in cube {
        coords.extend([c[0] + c[2], c[1], c[2]]);
    }
    for c in [[0., 0., 0.], [0.5, h, 0.], [1., 0., 0.], [0., 0., 1.], [0.5, h, 1.], [1., 0., 1.]] {
        coords.extend(c);
    }
    let mut vertices = vec![8];
    vertices.extend(0..8);
    vertices.push(8);
    vertices.extend(8..16);
    vertices.push(6);
    vertices.extend(16..22);
    vertices.extend([3, 0, 1, 2]);
    let v = Vtk {
        version: vtkio::model::Version::new_legacy(4, 2),
        title: "quality".into(),
        byte_order: vtkio::model::ByteOrder::BigEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: coords.into(),
            cells: VtkCells {
                cell_verts: VertexNumbers::Legacy { num_cells: 4, vertices },
                types: vec![CellType::Hexahedron, CellType::Hexahedron, CellType::Wedge, CellType::Triangle],
            },
            data: Attributes::new(),
        }),
    };
    let bytes = vtk_bytes(v, VolumeFormat::VtkLegacy, true);
    let mut mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::VtkLegacy, &path("q.vtk")).expect("reads");
    let c = mesh.certificate();
    assert_eq!((c.summary.measured, c.summary.inverted), (3, 0));
    let s: Vec<f64> = c.scaled.iter().flatten().copied().collect();
    assert!((s[0] - 1.0).abs() < 1e-15 && (s[1] - 0.5f64.sqrt()).abs() < 1e-15 && (s[2] - 1.0).abs() < 1e-14, "{s:?}");
    assert_eq!(c.scaled[3], None);
    // A reflection inverts every cell.
    let mirrored: Vec<DVec3> = mesh.points().iter().map(|p| DVec3::new(-p.x, p.y, p.z)).collect();
    mesh.set_points(mirrored).expect("finite");
    let c = mesh.certificate();
    assert_eq!((c.summary.inverted, c.summary.first_inverted), (3, Some(0)));
}

/// A Gmsh 4.1 ASCII file with entities, physical names, two node blocks
/// (sparse tags, one parametric), elements of several dimensions and node data.
const GMSH: &str = "$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
2
2 1 \"wall\"
3 2 \"fluid\"
$EndPhysicalNames
$Entities
0 0 1 1
1 0.0 0.0 0.0 1.0 1.0 0.0 1 1 0
1 0.0 0.0 0.0 1.0 1.0 1.0 1 2 1 1
$EndEntities
$Nodes
2 9 1 40
2 1 1 4
1
2
3
40
0.0 0.0 0.0 0.0 0.0
1.0 0.0 0.0 1.0 0.0
1.0 1.0 0.0 1.0 1.0
0.0 1.0 0.0 0.0 1.0
3 1 0 5
5
6
7
8
9
0.0 0.0 1.0
1.0 0.0 1.0
1.0 1.0 1.0
0.0 1.0 1.0
0.5 0.5 2.0
$EndNodes
$Elements
4 5 1 5
2 1 2 1
1 1 2 3
3 1 5 1
2 1 2 3 40 5 6 7 8
3 1 7 1
3 5 6 7 8 9
3 1 4 2
4 1 2 40 5
5 2 3 40 7
$EndElements
$NodeData
1
\"temperature\"
1
0.0
3
0
1
9
1 10.0
2 11.0
3 12.0
40 13.0
5 14.0
6 15.0
7 16.0
8 17.0
9 18.0
$EndNodeData
";

#[test]
fn gmsh_ascii_reads_and_writes_back_all_it_holds() {
    let mut mesh = VolumeMesh::from_bytes(GMSH.as_bytes(), VolumeFormat::Gmsh, &path("m.msh")).expect("reads");
    assert_eq!(mesh.points().len(), 9);
    assert_eq!(mesh.points()[3], DVec3::new(0.0, 1.0, 0.0));
    let counts = mesh.cell_counts();
    assert_eq!(counts.len(), 4);
    assert_eq!((counts["triangle"], counts["hexahedron"], counts["pyramid"], counts["tetra"]), (1, 1, 1, 2));
    // Node tag 40 is the fourth point.
    assert_eq!(
        mesh.cell(1).map(|(k, n)| (k.name.as_str(), n.to_vec())),
        Some(("hexahedron", vec![0, 1, 2, 3, 4, 5, 6, 7]))
    );
    let c = mesh.certificate();
    assert_eq!((c.summary.measured, c.summary.inverted), (4, 0));
    // Unmoved, the file is written back byte for byte (its numbers are
    // already in the shortest form).
    assert_eq!(mesh.to_bytes(VolumeFormat::Gmsh).expect("writes"), GMSH.as_bytes());
    mesh.deform(&Shear).expect("finite");
    let out = mesh.to_bytes(VolumeFormat::Gmsh).expect("writes");
    let text = String::from_utf8(out.clone()).expect("text");
    // Every other section is kept as it was, and the parametric coordinates too.
    let outside = |t: &str| {
        let a = t.find("$Nodes").unwrap_or(0);
        let b = t.find("$EndNodes").unwrap_or(0);
        (t[..a].to_string(), t[b..].to_string())
    };
    assert_eq!(outside(&text), outside(GMSH));
    assert!(text.contains("1.25 -0.125 0.0 1.0 0.0\n"), "{text}");
    let again = VolumeMesh::from_bytes(&out, VolumeFormat::Gmsh, &path("m.msh")).expect("reads back");
    for (a, b) in again.points().iter().zip(mesh.points()) {
        assert_eq!(a, b);
    }
    assert_eq!(again.cells, mesh.cells);
    assert!(mesh.to_bytes(VolumeFormat::Vtu).is_err());
}

/// The same mesh in binary (both byte orders, size_t of 8 and 4), every
/// element type of the table in one block each.
fn gmsh_binary(big_endian: bool, size_t: usize) -> (Vec<u8>, usize, Vec<usize>) {
    let mut b = Vec::new();
    let int = |b: &mut Vec<u8>, v: i32| b.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
    let size = |b: &mut Vec<u8>, v: u64| {
        if size_t == 8 {
            b.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
        } else {
            let v = v as u32;
            b.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
        }
    };
    let real = |b: &mut Vec<u8>, v: f64| b.extend(if big_endian { v.to_be_bytes() } else { v.to_le_bytes() });
    b.extend(format!("$MeshFormat\n4.1 1 {size_t}\n").as_bytes());
    int(&mut b, 1);
    b.extend(b"\n$EndMeshFormat\n$Nodes\n");
    let n = 130u64;
    for v in [1, n, 1, n] {
        size(&mut b, v);
    }
    int(&mut b, 3);
    int(&mut b, 1);
    int(&mut b, 0);
    size(&mut b, n);
    for t in 1..=n {
        size(&mut b, t);
    }
    for t in 0..n {
        for c in 0..3 {
            real(&mut b, (t * 3 + c) as f64 * 0.125 - 3.0);
        }
    }
    b.extend(b"\n$EndNodes\n$Elements\n");
    let types: Vec<i32> = (1..=31).chain([92, 93]).collect();
    for v in [types.len() as u64, types.len() as u64, 1, types.len() as u64] {
        size(&mut b, v);
    }
    let mut node_counts = vec![];
    for (i, &t) in types.iter().enumerate() {
        let (_, _, nodes) = gmsh::element_type(i64::from(t)).expect("in the table");
        node_counts.push(nodes);
        int(&mut b, 3);
        int(&mut b, 1);
        int(&mut b, t);
        size(&mut b, 1);
        size(&mut b, i as u64 + 1);
        for k in 0..nodes as u64 {
            size(&mut b, (i as u64 + k) % n + 1);
        }
    }
    b.extend(b"\n$EndElements\n$Comments\nkept as it is\n$EndComments\n");
    (b, n as usize, node_counts)
}

#[test]
fn gmsh_binary_round_trips_every_element_type() {
    for (big_endian, size_t) in [(false, 8), (true, 8), (false, 4)] {
        let (bytes, n, node_counts) = gmsh_binary(big_endian, size_t);
        let mut mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::Gmsh, &path("b.msh")).expect("reads");
        assert_eq!(mesh.points().len(), n);
        assert_eq!(mesh.cell_count(), node_counts.len());
        for (i, &k) in node_counts.iter().enumerate() {
            assert_eq!(mesh.cell(i).map(|c| c.1.len()), Some(k));
        }
        assert!(!mesh.cell_counts().keys().any(|k| k.starts_with("gmsh type") && !k.contains("incomplete")));
        assert_eq!(mesh.to_bytes(VolumeFormat::Gmsh).expect("writes"), bytes, "unmoved: the same bytes");
        let before = mesh.points().to_vec();
        mesh.deform(&Shear).expect("finite");
        let out = mesh.to_bytes(VolumeFormat::Gmsh).expect("writes");
        assert_eq!(out.len(), bytes.len());
        let again = VolumeMesh::from_bytes(&out, VolumeFormat::Gmsh, &path("b.msh")).expect("reads back");
        for (a, b) in again.points().iter().zip(&before) {
            assert_eq!(*a, spacewarp::Deformation::apply(&Shear, *b));
        }
        assert_eq!(again.cells, mesh.cells);
        assert!(out.ends_with(b"$Comments\nkept as it is\n$EndComments\n"));
    }
}

#[test]
fn bad_files_are_refused_with_their_place() {
    let err =
        |bytes: &[u8], format| VolumeMesh::from_bytes(bytes, format, &path("bad.msh")).err().map(|e| e.to_string());
    let nan = GMSH.replace("1.0 1.0 0.0 1.0 1.0", "1.0 nan 0.0 1.0 1.0");
    assert_eq!(err(nan.as_bytes(), VolumeFormat::Gmsh).as_deref(), Some("bad.msh:23: y is not finite: `nan`"));
    let tag = GMSH.replace("4 1 2 40 5\n", "4 1 2 41 5\n");
    assert_eq!(err(tag.as_bytes(), VolumeFormat::Gmsh).as_deref(), Some("bad.msh:46: node 41 is not in $Nodes"));
    let old = GMSH.replace("4.1 0 8", "2.2 0 8");
    assert!(err(old.as_bytes(), VolumeFormat::Gmsh).is_some_and(|e| e.contains("bad.msh:2:") && e.contains("4.1")));
    let cut = &GMSH[..GMSH.find("$Elements").unwrap_or(0) + 30];
    assert!(err(cut.as_bytes(), VolumeFormat::Gmsh).is_some_and(|e| e.contains("$EndElements")));
    let (bin, ..) = gmsh_binary(false, 8);
    assert!(
        err(&bin[..200], VolumeFormat::Gmsh).is_some_and(|e| e.contains("at byte")),
        "{:?}",
        err(&bin[..200], VolumeFormat::Gmsh)
    );
    assert!(err(b"", VolumeFormat::Gmsh).is_some_and(|e| e.contains("empty")));
    let poly = b"# vtk DataFile Version 2.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\n";
    assert!(err(poly, VolumeFormat::VtkLegacy).is_some_and(|e| e.contains("unstructured grids")));
    assert!(err(b"not a vtk file", VolumeFormat::VtkLegacy)
        .is_some_and(|e| e.starts_with("bad.msh:1: a VTK legacy file begins")));
    // Point data one value short (a fuzzer's find): refused, where it was written back unreadable.
    let short = "# vtk DataFile Version 4.2\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0 1 0 0 0 1 0 0 0 1\n\
                 CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nPOINT_DATA 3\nSCALARS t float 1\nLOOKUP_TABLE default\n0 1 2\n";
    assert_eq!(
        err(short.as_bytes(), VolumeFormat::VtkLegacy).as_deref(),
        Some("bad.msh: piece 0: point data `t` has 3 values, not 4 (1 per point, 4 points)")
    );
    let mut v = vtk_every_cell(false);
    if let DataSet::UnstructuredGrid { pieces, .. } = &mut v.data {
        if let vtkio::model::Piece::Inline(p) = &mut pieces[0] {
            p.points = vec![0.0f64, f64::NAN, 0.0].into();
        }
    }
    let bytes = vtk_bytes(v, VolumeFormat::Vtu, false);
    assert!(err(&bytes, VolumeFormat::Vtu).is_some_and(|e| e.contains("not finite") || e.contains("past the")));
}

/// A file, read from disk and written back through a temporary file; the
/// input is left as it was.
#[test]
fn files_on_disk() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("m.msh");
    std::fs::write(&input, GMSH).expect("written");
    let mut mesh = VolumeMesh::read(&input).expect("reads");
    mesh.deform(&Shear).expect("finite");
    let output = dir.path().join("out.msh");
    mesh.write(&output).expect("writes");
    assert_eq!(std::fs::read_to_string(&input).ok().as_deref(), Some(GMSH));
    assert_eq!(VolumeMesh::read(&output).expect("reads").points(), mesh.points());
    assert!(mesh.write(&dir.path().join("out.obj")).is_err());
    assert!(VolumeMesh::read(&dir.path().join("missing.vtu")).is_err());
}

/// A reflection in x: it inverts every cell.
#[derive(Debug)]
struct Mirror;

impl spacewarp::Deformation for Mirror {
    fn apply(&self, p: DVec3) -> DVec3 {
        DVec3::new(-p.x, p.y, p.z)
    }
    fn jacobian(&self, _p: DVec3) -> DMat3 {
        DMat3::from_diagonal(DVec3::new(-1.0, 1.0, 1.0))
    }
}

/// Sends every point above z = 1.5 to NaN.
#[derive(Debug)]
struct NanAbove;

impl spacewarp::Deformation for NanAbove {
    fn apply(&self, p: DVec3) -> DVec3 {
        if p.z > 1.5 {
            DVec3::NAN
        } else {
            p
        }
    }
    fn jacobian(&self, _p: DVec3) -> DMat3 {
        DMat3::IDENTITY
    }
}

/// The Gmsh files of these tests: ASCII, and binary in both byte orders and
/// both sizes of size_t.
fn gmsh_files() -> Vec<(&'static str, Vec<u8>)> {
    let mut files = vec![("ascii", GMSH.as_bytes().to_vec())];
    for (name, big_endian, size_t) in [("binary", false, 8), ("big-endian", true, 8), ("size_t 4", false, 4)] {
        files.push((name, gmsh_binary(big_endian, size_t).0));
    }
    files
}

/// Streamed, a file comes out as the whole-file path writes it, byte for
/// byte, with the same certificate before and after; the input is untouched.
#[test]
fn a_streamed_gmsh_file_is_the_whole_file_result() {
    let dir = tempfile::tempdir().expect("temp dir");
    for (name, bytes) in gmsh_files() {
        for f in [&Shear as &dyn spacewarp::Deformation, &Mirror] {
            let input = dir.path().join("in.msh");
            std::fs::write(&input, &bytes).expect("written");
            let output = dir.path().join("out.msh");
            let seen = std::cell::Cell::new(0u64);
            let report = deform_file(&input, &output, f, &mut |_| true, &|at| seen.set(at)).expect(name);
            assert!(report.written && seen.get() == bytes.len() as u64, "{name}");
            let mut mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::Gmsh, &input).expect("reads");
            let before = mesh.certificate();
            mesh.deform(f).expect("finite");
            let after = mesh.certificate();
            assert_eq!(std::fs::read(&output).ok(), mesh.to_bytes(VolumeFormat::Gmsh).ok(), "{name}");
            assert_eq!(std::fs::read(&input).ok().as_deref(), Some(&bytes[..]), "{name}: the input as it was");
            assert_eq!((report.before, report.after), (before.summary, after.summary), "{name}");
            assert_eq!((report.points, &report.cells), (mesh.points().len(), &mesh.cell_counts()), "{name}");
            let first = after.summary.first_inverted.and_then(|i| mesh.cell(i)).map(|(k, _)| k.name.clone());
            assert_eq!(report.first_inverted_kind, first, "{name}");
        }
    }
    // The reflection inverts the ASCII file's hexahedron, pyramid and tetrahedra.
    let input = dir.path().join("in.msh");
    std::fs::write(&input, GMSH).expect("written");
    let report = deform_file(&input, &dir.path().join("m.msh"), &Mirror, &mut |_| true, &|_| {}).expect("runs");
    assert_eq!((report.before.inverted, report.after.inverted, report.after.first_inverted), (0, 4, Some(1)));
    assert_eq!(report.first_inverted_kind.as_deref(), Some("hexahedron"));
}

/// What is refused leaves the output as it was: a result not accepted, a
/// point sent to NaN (named by its index in the whole file), a bad file.
#[test]
fn a_refused_stream_writes_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("in.msh");
    let output = dir.path().join("out.msh");
    std::fs::write(&output, "kept").expect("written");
    let kept = || std::fs::read_to_string(&output).ok().as_deref() == Some("kept");
    let leftovers = || std::fs::read_dir(dir.path()).map_or(0, Iterator::count);
    for (name, bytes) in gmsh_files() {
        std::fs::write(&input, &bytes).expect("written");
        let report = deform_file(&input, &output, &Mirror, &mut |r| r.after.inverted == 0, &|_| {});
        assert!(report.is_ok_and(|r| !r.written) && kept(), "{name}");
        let err = deform_file(&input, &output, &NanAbove, &mut |_| true, &|_| {});
        let mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::Gmsh, &input).expect("reads");
        let first = mesh.points().iter().position(|p| p.z > 1.5);
        match err {
            Err(crate::stream::StreamError::NonFinite(e)) => assert_eq!(Some(e.index), first, "{name}"),
            other => panic!("{name}: {other:?}"),
        }
        assert!(kept() && leftovers() == 2, "{name}");
    }
    let nan = GMSH.replace("1.0 1.0 0.0 1.0 1.0", "1.0 nan 0.0 1.0 1.0");
    std::fs::write(&input, nan).expect("written");
    let err = deform_file(&input, &output, &Shear, &mut |_| true, &|_| {}).map(|_| ()).map_err(|e| e.to_string());
    assert_eq!(err, Err(format!("{}:23: y is not finite: `nan`", input.display())));
    let (bin, ..) = gmsh_binary(false, 8);
    std::fs::write(&input, &bin[..200]).expect("written");
    let err = deform_file(&input, &output, &Shear, &mut |_| true, &|_| {}).map_err(|e| e.to_string());
    assert!(err.as_ref().is_err_and(|e| e.contains("at byte")), "{err:?}");
    assert!(kept() && leftovers() == 2);
    assert!(deform_file(&input, &dir.path().join("out.vtu"), &Shear, &mut |_| true, &|_| {}).is_err());
}

/// The VTK legacy files of these tests: every cell type, in versions 4.2
/// (counted cell lists) and 5.1 (offsets and connectivity), ASCII and
/// binary, with double and single precision points.
fn legacy_files() -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for f32_points in [false, true] {
        for (major, minor) in [(4, 2), (5, 1)] {
            for ascii in [true, false] {
                let mut v = vtk_every_cell(f32_points);
                v.version = vtkio::model::Version::new_legacy(major, minor);
                let name = format!("{major}.{minor} {} f32 {f32_points}", if ascii { "ascii" } else { "binary" });
                files.push((name, vtk_bytes(v, VolumeFormat::VtkLegacy, ascii)));
            }
        }
    }
    files
}

/// The forward reader of legacy files reads the points and cells `vtkio`
/// reads, in both cell forms and both encodings.
#[test]
fn the_forward_legacy_reader_reads_what_vtkio_reads() {
    for (name, bytes) in legacy_files() {
        let mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::VtkLegacy, &path("every.vtk")).expect("reads");
        let p = piece(&bytes, VolumeFormat::VtkLegacy);
        let coords = p.points.cast_into::<f64>().expect("numbers");
        let want: Vec<DVec3> = coords.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect();
        assert_eq!(mesh.points(), &want[..], "{name}");
        let (connectivity, offsets) = p.cells.cell_verts.into_xml();
        assert_eq!(mesh.cell_count(), p.cells.types.len(), "{name}");
        let mut start = 0usize;
        for (i, (&end, &t)) in offsets.iter().zip(&p.cells.types).enumerate() {
            let (kind, nodes) = mesh.cell(i).expect("a cell");
            let want: Vec<usize> = connectivity[start..end as usize].iter().map(|&v| v as usize).collect();
            assert_eq!((kind, nodes), (&vtk::kind(t), &want[..]), "{name}: cell {i}");
            start = end as usize;
        }
    }
}

/// Streamed, a legacy file comes out as the whole-file path writes it, byte
/// for byte, with the same certificate; a binary file changes only in its
/// coordinates' bytes, an ASCII one only in its points' lines, and the
/// identity gives a binary file back unchanged.
#[test]
fn a_streamed_vtk_legacy_file_is_the_whole_file_result() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("in.vtk");
    let output = dir.path().join("out.vtk");
    for (name, bytes) in legacy_files() {
        std::fs::write(&input, &bytes).expect("written");
        for f in [&Shear as &dyn spacewarp::Deformation, &Mirror] {
            let seen = std::cell::Cell::new(0u64);
            let report = deform_file(&input, &output, f, &mut |_| true, &|at| seen.set(at)).expect(&name);
            assert!(report.written && seen.get() == bytes.len() as u64, "{name}");
            let mut mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::VtkLegacy, &input).expect("reads");
            let before = mesh.certificate();
            mesh.deform(f).expect("finite");
            let after = mesh.certificate();
            let streamed = std::fs::read(&output).expect("written");
            assert_eq!(Some(&streamed), mesh.to_bytes(VolumeFormat::VtkLegacy).ok().as_ref(), "{name}");
            assert_eq!(std::fs::read(&input).ok().as_deref(), Some(&bytes[..]), "{name}: the input as it was");
            assert_eq!((report.before, report.after), (before.summary, after.summary), "{name}");
            assert_eq!((report.points, &report.cells), (mesh.points().len(), &mesh.cell_counts()), "{name}");
            // Everything from the cells on is the input's.
            let tail = |b: &[u8]| b.windows(6).position(|w| w == b"\nCELLS").map(|i| b[i..].to_vec());
            assert_eq!(tail(&streamed), tail(&bytes), "{name}");
            if name.contains("binary") {
                assert_eq!(streamed.len(), bytes.len(), "{name}");
            }
            // The written file reads back to the moved points (rounded to single precision in an f32 file).
            let again = VolumeMesh::from_bytes(&streamed, VolumeFormat::VtkLegacy, &output).expect("reads back");
            for (a, b) in again.points().iter().zip(mesh.points()) {
                let b = if name.contains("f32 true") { b.as_vec3().as_dvec3() } else { *b };
                assert_eq!(*a, b, "{name}");
            }
        }
        let identity = spacewarp::Identity;
        deform_file(&input, &output, &identity, &mut |_| true, &|_| {}).expect(&name);
        if name.contains("binary") {
            assert_eq!(
                std::fs::read(&output).ok().as_deref(),
                Some(&bytes[..]),
                "{name}: the identity keeps every byte"
            );
        }
    }
}

/// Refused or faulty, a legacy stream leaves the output as it was; a bad
/// file is named with its line.
#[test]
fn a_refused_legacy_stream_writes_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("in.vtk");
    let output = dir.path().join("out.vtk");
    std::fs::write(&output, "kept").expect("written");
    let kept = || std::fs::read_to_string(&output).ok().as_deref() == Some("kept");
    let leftovers = || std::fs::read_dir(dir.path()).map_or(0, Iterator::count);
    for (name, bytes) in legacy_files() {
        std::fs::write(&input, &bytes).expect("written");
        let report = deform_file(&input, &output, &Mirror, &mut |r| r.after.inverted == 0, &|_| {});
        assert!(report.is_ok_and(|r| !r.written && r.after.inverted > 0) && kept(), "{name}");
        let mesh = VolumeMesh::from_bytes(&bytes, VolumeFormat::VtkLegacy, &input).expect("reads");
        let first = mesh.points().iter().position(|p| p.z > 1.5);
        match deform_file(&input, &output, &NanAbove, &mut |_| true, &|_| {}) {
            Err(crate::stream::StreamError::NonFinite(e)) => assert_eq!(Some(e.index), first, "{name}"),
            other => panic!("{name}: {other:?}"),
        }
        let cut = &bytes[..bytes.len() / 2];
        std::fs::write(&input, cut).expect("written");
        assert!(deform_file(&input, &output, &Shear, &mut |_| true, &|_| {}).is_err(), "{name}");
        assert!(kept() && leftovers() == 2, "{name}");
    }
}

/// Bad legacy files, each refused with the place and what is wrong, by the
/// whole-file read and the stream alike.
#[test]
fn bad_legacy_files_are_refused_with_their_place() {
    let head =
        "# vtk DataFile Version 4.2\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0 1 0 0 0 1 0 0 0 1\n";
    let ok = format!("{head}CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n");
    assert!(VolumeMesh::from_bytes(ok.as_bytes(), VolumeFormat::VtkLegacy, &path("t.vtk")).is_ok());
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("bad.vtk");
    for (text, want) in [
        (ok.replace("0 1 0 0", "0 nan 0 0"), "bad.vtk:6: a point coordinate is not finite"),
        (ok.replace("4 0 1 2 3", "4 0 1 2 4"), "bad.vtk:8: cell 0 (counted from 0) names point 4, past the 4 points"),
        (ok.replace("CELLS 1 5", "CELLS 1 6"), "bad.vtk:8: the cell list holds 5 numbers, not the 6 its header says"),
        (
            ok.replace("CELL_TYPES 1\n10", "CELL_TYPES 1\n99"),
            "bad.vtk:10: cell 0 (counted from 0) has type 99, not a VTK cell type",
        ),
        (ok.replace("CELL_TYPES 1", "CELL_TYPES 2"), "bad.vtk:9: 2 cell types for 1 cells"),
        (
            ok.replace("POINTS 4 double", "POINTS 4 int"),
            "bad.vtk:5: points of type `int`: spacewarp reads float or double points",
        ),
        (ok.replace("ASCII", "TEXT"), "bad.vtk:3: the third line says `TEXT`: expected ASCII or BINARY"),
        (ok.replace("CELLS 1 5\n4 0 1 2 3\n", ""), "bad.vtk:7: expected CELLS after the points, found `CELL_TYPES`"),
        (head.to_string(), "bad.vtk:6: the file ends where CELLS was expected"),
        (
            format!(
                "{head}CELLS 2 4\nOFFSETS vtktypeint64\n0 5\nCONNECTIVITY vtktypeint64\n0 1 2 3\nCELL_TYPES 1\n10\n"
            ),
            "bad.vtk:9: cell 0's offset 5 is out of order or past the 4 nodes",
        ),
    ] {
        std::fs::write(&input, &text).expect("written");
        let whole = VolumeMesh::read(&input).map(|_| ()).map_err(|e| e.to_string());
        let streamed = deform_file(&input, &dir.path().join("out.vtk"), &Shear, &mut |_| true, &|_| {})
            .map(|_| ())
            .map_err(|e| e.to_string());
        let want = Err(format!("{}{}", input.display().to_string().trim_end_matches("bad.vtk"), want));
        assert_eq!(whole, want, "{text}");
        assert_eq!(streamed, want, "{text}");
    }
}
