//! VTK unstructured grids, legacy (`.vtk`) and XML (`.vtu`), through `vtkio`.

use super::forward::{Collect, Put, Stop};
use super::{legacy, CellKind, Cells, Shape, VolumeFormat};
use crate::io::Location;
use glam::DVec3;
use vtkio::model::{CellType, DataSet, IOBuffer, Piece, VertexNumbers, Vtk};

/// The parsed file, its points to be replaced on writing.
#[derive(Clone, Debug)]
pub(crate) struct VtkSource {
    vtk: Vtk,
    /// A legacy file written in ASCII (else binary).
    ascii: bool,
    /// Each piece's number of points, in order.
    piece_points: Vec<usize>,
    /// A legacy file's bytes, written back with only its points changed
    /// ([`legacy`]); `None` for a mesh made in memory or read from XML.
    legacy: Option<Vec<u8>>,
}

type Fault = (Location, String);

fn fault(message: impl Into<String>) -> Fault {
    (Location::File, message.into())
}

/// Every VTK cell type, for name lookups.
pub(crate) const ALL: &[CellType] = {
    use CellType::*;
    &[
        Vertex,
        PolyVertex,
        Line,
        PolyLine,
        Triangle,
        TriangleStrip,
        Polygon,
        Pixel,
        Quad,
        Tetra,
        Voxel,
        Hexahedron,
        Wedge,
        Pyramid,
        QuadraticEdge,
        QuadraticTriangle,
        QuadraticQuad,
        QuadraticTetra,
        QuadraticHexahedron,
        QuadraticWedge,
        QuadraticPyramid,
        BiquadraticQuad,
        TriquadraticHexahedron,
        QuadraticLinearQuad,
        QuadraticLinearWedge,
        BiquadraticQuadraticWedge,
        BiquadraticQuadraticHexahedron,
        BiquadraticTriangle,
        CubicLine,
        ConvexPointSet,
        Polyhedron,
        ParametricCurve,
        ParametricSurface,
        ParametricTriSurface,
        ParametricQuadSurface,
        ParametricTetraRegion,
        ParametricHexRegion,
        HigherOrderEdge,
        HigherOrderTriangle,
        HigherOrderQuad,
        HigherOrderPolygon,
        HigherOrderTetrahedron,
        HigherOrderWedge,
        HigherOrderPyramid,
        HigherOrderHexahedron,
        LagrangeCurve,
        LagrangeTriangle,
        LagrangeQuadrilateral,
        LagrangeTetrahedron,
        LagrangeHexahedron,
        LagrangeWedge,
        LagrangePyramid,
        BezierCurve,
        BezierTriangle,
        BezierQuadrilateral,
        BezierTetrahedron,
        BezierHexahedron,
        BezierWedge,
        BezierPyramid,
    ]
};

/// VTK's wedge lists its first triangle the other way from Gmsh's.
const VTK_WEDGE: [usize; 6] = [0, 2, 1, 3, 5, 4];
/// VTK's voxel orders its corners along x, then y, then z.
const VTK_VOXEL: [usize; 8] = [0, 1, 3, 2, 4, 5, 7, 6];

/// A VTK cell type's kind: meshio's names where meshio has them.
pub(crate) fn kind(t: CellType) -> CellKind {
    use CellType::*;
    let (name, shape) = match t {
        Vertex => ("vertex", Shape::Vertex),
        Line => ("line", Shape::Line),
        Triangle => ("triangle", Shape::Triangle),
        Polygon => ("polygon", Shape::Polygon),
        Pixel => ("pixel", Shape::Quad),
        Quad => ("quad", Shape::Quad),
        Tetra => ("tetra", Shape::Tetra),
        Voxel => return CellKind::new("voxel", Shape::Hexahedron).with_corners(&VTK_VOXEL),
        Hexahedron => ("hexahedron", Shape::Hexahedron),
        Wedge => return CellKind::new("wedge", Shape::Wedge).with_corners(&VTK_WEDGE),
        Pyramid => ("pyramid", Shape::Pyramid),
        QuadraticEdge => ("line3", Shape::Line),
        QuadraticTriangle => ("triangle6", Shape::Triangle),
        QuadraticQuad => ("quad8", Shape::Quad),
        QuadraticTetra => ("tetra10", Shape::Tetra),
        QuadraticHexahedron => ("hexahedron20", Shape::Hexahedron),
        QuadraticWedge => return CellKind::new("wedge15", Shape::Wedge).with_corners(&VTK_WEDGE),
        QuadraticPyramid => ("pyramid13", Shape::Pyramid),
        BiquadraticQuad => ("quad9", Shape::Quad),
        TriquadraticHexahedron => ("hexahedron27", Shape::Hexahedron),
        QuadraticLinearQuad => ("quad6", Shape::Quad),
        QuadraticLinearWedge => return CellKind::new("wedge12", Shape::Wedge).with_corners(&VTK_WEDGE),
        BiquadraticQuadraticWedge => return CellKind::new("wedge18", Shape::Wedge).with_corners(&VTK_WEDGE),
        BiquadraticQuadraticHexahedron => ("hexahedron24", Shape::Hexahedron),
        BiquadraticTriangle => ("triangle7", Shape::Triangle),
        CubicLine => ("line4", Shape::Line),
        LagrangeTetrahedron => ("VTK_LAGRANGE_TETRAHEDRON", Shape::Tetra),
        LagrangeHexahedron => ("VTK_LAGRANGE_HEXAHEDRON", Shape::Hexahedron),
        LagrangeWedge => {
            return CellKind::new("VTK_LAGRANGE_WEDGE", Shape::Wedge).with_corners(&VTK_WEDGE);
        }
        LagrangePyramid => ("VTK_LAGRANGE_PYRAMID", Shape::Pyramid),
        BezierTetrahedron => ("VTK_BEZIER_TETRAHEDRON", Shape::Tetra),
        BezierHexahedron => ("VTK_BEZIER_HEXAHEDRON", Shape::Hexahedron),
        BezierWedge => return CellKind::new("VTK_BEZIER_WEDGE", Shape::Wedge).with_corners(&VTK_WEDGE),
        BezierPyramid => ("VTK_BEZIER_PYRAMID", Shape::Pyramid),
        other => return CellKind::new(format!("VTK {other:?}"), Shape::Other),
    };
    CellKind::new(name, shape)
}

/// The kind of a meshio cell name (VTK's node order).
pub(crate) fn kind_of_name(name: &str) -> Option<CellKind> {
    cell_type(name).map(kind)
}

/// The VTK cell type of a meshio cell name.
pub(crate) fn cell_type(name: &str) -> Option<CellType> {
    ALL.iter().copied().find(|&t| kind(t).name == name)
}

/// Cells of one piece, from VTK's vertex numbers; nodes offset by `base`.
fn push_cells(
    cells: &mut Cells,
    numbers: &VertexNumbers,
    types: &[CellType],
    base: usize,
    piece: usize,
) -> Result<(), Fault> {
    let bad = |m: String| fault(format!("piece {piece}: {m}"));
    let mut kinds = Vec::with_capacity(types.len());
    for &t in types {
        kinds.push(cells.kind_index(&kind(t)));
    }
    match numbers {
        VertexNumbers::Legacy { num_cells, vertices } => {
            if *num_cells as usize != types.len() {
                return Err(bad(format!("{num_cells} cells but {} cell types", types.len())));
            }
            let mut at = 0usize;
            for (i, &k) in kinds.iter().enumerate() {
                let n = *vertices.get(at).ok_or_else(|| bad(format!("the cell list ends before cell {i}")))? as usize;
                let nodes = vertices
                    .get(at + 1..at + 1 + n)
                    .ok_or_else(|| bad(format!("the cell list ends inside cell {i}")))?;
                cells.push(k, nodes.iter().map(|&v| v as usize + base));
                at += 1 + n;
            }
        }
        VertexNumbers::XML { connectivity, offsets } => {
            // Offsets end each cell; some files lead with a 0.
            let ends = if offsets.len() == types.len() + 1 && offsets.first() == Some(&0) {
                &offsets[1..]
            } else {
                &offsets[..]
            };
            if ends.len() != types.len() {
                return Err(bad(format!("{} cell offsets but {} cell types", ends.len(), types.len())));
            }
            let mut start = 0usize;
            for (i, (&k, &end)) in kinds.iter().zip(ends).enumerate() {
                let end = end as usize;
                let nodes = connectivity
                    .get(start..end)
                    .ok_or_else(|| bad(format!("cell {i}'s offset {end} is out of order or past the connectivity")))?;
                cells.push(k, nodes.iter().map(|&v| v as usize + base));
                start = end;
            }
        }
    }
    Ok(())
}

/// Reads a VTK file. A legacy file's points and cells are read by the
/// forward reader that also writes it back and streams it (so the three
/// agree, and its faults name a line or byte), and the whole file through
/// `vtkio` too, which checks its data sections and converts it to XML.
pub(crate) fn read(bytes: &[u8], format: VolumeFormat) -> Result<(Vec<DVec3>, Cells, VtkSource), Fault> {
    let forward = if format == VolumeFormat::VtkLegacy {
        let mut c = Collect::new();
        legacy::pass(bytes, bytes.len(), None, &mut c, &mut |_| {}).map_err(Stop::into_fault)?;
        Some(c)
    } else {
        None
    };
    let parsed = std::panic::catch_unwind(|| match format {
        VolumeFormat::Vtu => Vtk::parse_xml(bytes),
        _ => Vtk::parse_legacy_be(bytes),
    });
    let vtk = match parsed {
        Ok(Ok(v)) => v,
        Ok(Err(e)) => return Err(fault(format!("not a readable VTK {} file: {e}", name(format)))),
        Err(_) => return Err(fault(format!("not a readable VTK {} file", name(format)))),
    };
    let ascii = format == VolumeFormat::VtkLegacy && legacy_is_ascii(bytes);
    let DataSet::UnstructuredGrid { pieces, .. } = &vtk.data else {
        return Err(fault(
            "spacewarp reads VTK unstructured grids (DATASET UNSTRUCTURED_GRID, <UnstructuredGrid>); \
             this file holds another data set",
        ));
    };
    let (mut points, mut cells, mut piece_points) = (Vec::new(), Cells::new(), Vec::new());
    for (i, piece) in pieces.iter().enumerate() {
        let Piece::Inline(p) = piece else {
            return Err(fault(format!("piece {i} is in another file: give the pieces inline")));
        };
        let coords = p
            .points
            .cast_into::<f64>()
            .ok_or_else(|| fault(format!("piece {i}: the points are not numbers spacewarp reads")))?;
        if coords.len() % 3 != 0 {
            return Err(fault(format!("piece {i}: {} point coordinates, not a multiple of 3", coords.len())));
        }
        let base = points.len();
        push_cells(&mut cells, &p.cells.cell_verts, &p.cells.types, base, i)?;
        check_data(&p.data.point, coords.len() / 3, "point", i)?;
        check_data(&p.data.cell, p.cells.types.len(), "cell", i)?;
        points.extend(coords.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])));
        piece_points.push(coords.len() / 3);
    }
    if let Some(c) = forward {
        if c.points.len() != points.len() || c.cells.len() != cells.len() {
            return Err(fault(format!(
                "the file reads as {} points and {} cells one way and {} and {} the other: \
                 its sections are not laid out as the legacy format has them",
                c.points.len(),
                c.cells.len(),
                points.len(),
                cells.len()
            )));
        }
        return Ok((c.points, c.cells, VtkSource { vtk, ascii, piece_points, legacy: Some(bytes.to_vec()) }));
    }
    Ok((points, cells, VtkSource { vtk, ascii, piece_points, legacy: None }))
}

/// That each data array of a piece has a value per point (or cell) and
/// component: one that has not would be written back unreadable. Field data
/// and lookup tables have sizes of their own.
fn check_data(data: &[vtkio::model::Attribute], count: usize, what: &str, piece: usize) -> Result<(), Fault> {
    for a in data {
        let vtkio::model::Attribute::DataArray(d) = a else { continue };
        if matches!(d.elem, vtkio::model::ElementType::LookupTable) {
            continue;
        }
        let want = count * d.elem.num_comp() as usize;
        if d.data.len() != want {
            return Err(fault(format!(
                "piece {piece}: {what} data `{}` has {} values, not {want} ({} per {what}, {count} {what}s)",
                d.name,
                d.data.len(),
                d.elem.num_comp()
            )));
        }
    }
    Ok(())
}

fn name(format: VolumeFormat) -> &'static str {
    match format {
        VolumeFormat::Vtu => "XML (.vtu)",
        _ => "legacy (.vtk)",
    }
}

/// Whether a legacy file's third line says ASCII.
fn legacy_is_ascii(bytes: &[u8]) -> bool {
    bytes.split(|&b| b == b'\n').nth(2).is_some_and(|l| String::from_utf8_lossy(l).trim().eq_ignore_ascii_case("ascii"))
}

impl VtkSource {
    /// A new unstructured grid of one piece, without data.
    pub(crate) fn new(points: usize, types: Vec<CellType>, connectivity: Vec<u64>, offsets: Vec<u64>) -> Self {
        use vtkio::model::{Attributes, ByteOrder, Cells as VtkCells, UnstructuredGridPiece, Version};
        let vtk = Vtk {
            version: Version::Auto,
            title: "unstructured grid".into(),
            byte_order: ByteOrder::LittleEndian,
            file_path: None,
            data: DataSet::inline(UnstructuredGridPiece {
                points: vec![0.0f64; 3 * points].into(),
                cells: VtkCells { cell_verts: VertexNumbers::XML { connectivity, offsets }, types },
                data: Attributes::new(),
            }),
        };
        Self { vtk, ascii: false, piece_points: vec![points], legacy: None }
    }

    /// The file with `points` in place of its own, in `format`.
    pub(crate) fn write(&self, points: &[DVec3], format: VolumeFormat) -> Result<Vec<u8>, String> {
        if let (Some(bytes), VolumeFormat::VtkLegacy) = (&self.legacy, format) {
            let total: usize = self.piece_points.iter().sum();
            if points.len() != total {
                return Err(format!("{} points for the file's {total}", points.len()));
            }
            let mut out = Vec::with_capacity(bytes.len());
            legacy::pass(&bytes[..], bytes.len(), Some(&mut out), &mut Put(points), &mut |_| {})
                .map_err(|s| s.into_fault().1)?;
            return Ok(out);
        }
        let mut vtk = self.vtk.clone();
        let DataSet::UnstructuredGrid { pieces, .. } = &mut vtk.data else {
            return Err("the data set is no longer an unstructured grid".into());
        };
        let mut at = 0usize;
        for (piece, &n) in pieces.iter_mut().zip(&self.piece_points) {
            let Piece::Inline(p) = piece else { continue };
            let ours = points.get(at..at + n).ok_or("fewer points than the file's")?;
            p.points = match p.points {
                IOBuffer::F32(_) => {
                    ours.iter().flat_map(|q| q.to_array().map(|c| c as f32)).collect::<Vec<f32>>().into()
                }
                _ => ours.iter().flat_map(|q| q.to_array()).collect::<Vec<f64>>().into(),
            };
            at += n;
        }
        if format == VolumeFormat::VtkLegacy {
            // A legacy header's title line may not be empty (XML files have none).
            if vtk.title.trim().is_empty() {
                vtk.title = "unstructured grid".into();
            }
            let big = pieces.iter().any(|p| match p {
                Piece::Inline(p) => match &p.cells.cell_verts {
                    VertexNumbers::XML { connectivity, offsets } => {
                        connectivity.len() + offsets.len() > u32::MAX as usize
                            || connectivity.iter().any(|&v| v > u64::from(u32::MAX))
                    }
                    VertexNumbers::Legacy { .. } => false,
                },
                _ => false,
            });
            if big {
                return Err("too many cells or points for a legacy VTK file: write .vtu".into());
            }
        }
        let result = match format {
            VolumeFormat::Vtu => {
                let mut out = Vec::new();
                vtk.write_xml(&mut out).map(|()| out)
            }
            _ if self.ascii => {
                let mut out = String::new();
                vtk.write_legacy_ascii(&mut out).map(|()| out.into_bytes())
            }
            _ => {
                let mut out = Vec::new();
                vtk.write_legacy(&mut out).map(|()| out)
            }
        };
        result.map_err(|e| format!("cannot encode the VTK file: {e}"))
    }
}
