//! The cell-quality certificate: each volume cell's orientation and scaled
//! Jacobian at its corners, the standard measure of mesh-quality tools
//! (Knupp, "Achieving finite element mesh quality via optimization of the
//! Jacobian matrix norm and associated quantities", 2000; the Verdict
//! library's definitions, Stimpson et al. 2007).
//!
//! At a corner with edge vectors e₁, e₂, e₃ to its three neighbours (in the
//! cell's right-handed order) the Jacobian is det[e₁ e₂ e₃]; scaled, it is
//! that determinant over |e₁||e₂||e₃|, times the factor that makes the ideal
//! cell's value 1. A cell's scaled Jacobian is the least over its corners:
//!
//! * tetrahedron (Verdict's form): √2 · 6V / the largest product of the three
//!   edge lengths at a corner; 1 for the regular tetrahedron;
//! * hexahedron: the least normalised determinant over the 8 corners and the
//!   centre (the three principal axes); 1 for a cube;
//! * wedge (prism): the least over the 6 corners, times 2/√3; 1 for a right
//!   prism on an equilateral triangle;
//! * pyramid: the least over the 4 base corners, times √2; 1 for the pyramid
//!   whose 8 edges are equal.
//!
//! A value ≤ 0 means an inverted or flat cell: a finite-element or
//! finite-volume solver cannot use it. Higher-order cells are measured on their
//! corner nodes, which come first in both VTK's and Gmsh's orderings. Points,
//! lines and faces (the boundary cells of a Gmsh volume mesh) have no
//! orientation in space and are not measured.
//!
//! Corners are in Gmsh's node order, which is VTK's except for the wedge
//! (VTK lists its first triangle clockwise seen from the second) and VTK's
//! voxel; a [`super::CellKind`] says where each corner is in its cell.

use glam::DVec3;

/// The linear shape a cell's corners form.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Shape {
    /// A point.
    Vertex,
    /// A segment.
    Line,
    /// A triangle.
    Triangle,
    /// A quadrilateral.
    Quad,
    /// A polygon of any number of corners.
    Polygon,
    /// A tetrahedron: corners 0, 1, 2 counter-clockwise seen from 3.
    Tetra,
    /// A pyramid: base 0, 1, 2, 3 counter-clockwise seen from the apex 4.
    Pyramid,
    /// A wedge (prism): triangles 0, 1, 2 and 3, 4, 5, with edges 0–3, 1–4, 2–5.
    Wedge,
    /// A hexahedron: faces 0, 1, 2, 3 and 4, 5, 6, 7, with edges 0–4, 1–5, …
    Hexahedron,
    /// Anything else (polyhedra, cells in parametric form): kept, not measured.
    Other,
}

impl Shape {
    /// The number of corner nodes of the linear shape (0 where it varies).
    #[must_use]
    pub fn corners(self) -> usize {
        match self {
            Self::Vertex => 1,
            Self::Line => 2,
            Self::Triangle => 3,
            Self::Quad | Self::Tetra => 4,
            Self::Pyramid => 5,
            Self::Wedge => 6,
            Self::Hexahedron => 8,
            Self::Polygon | Self::Other => 0,
        }
    }

    /// Whether the shape is a volume cell, measured by the certificate.
    #[must_use]
    pub fn is_volume(self) -> bool {
        matches!(self, Self::Tetra | Self::Pyramid | Self::Wedge | Self::Hexahedron)
    }
}

/// The neighbours of each hexahedron corner, in right-handed order.
const HEX: [[usize; 4]; 8] =
    [[0, 1, 3, 4], [1, 2, 0, 5], [2, 3, 1, 6], [3, 0, 2, 7], [4, 7, 5, 0], [5, 4, 6, 1], [6, 5, 7, 2], [7, 6, 4, 3]];
/// The same for a wedge.
const WEDGE: [[usize; 4]; 6] = [[0, 1, 2, 3], [1, 2, 0, 4], [2, 0, 1, 5], [3, 5, 4, 0], [4, 3, 5, 1], [5, 4, 3, 2]];
/// The same for a pyramid's base corners.
const PYRAMID: [[usize; 4]; 4] = [[0, 1, 3, 4], [1, 2, 0, 4], [2, 3, 1, 4], [3, 0, 2, 4]];

/// det[a b c] / (|a||b||c|), 0 when an edge has no length.
fn normalised_det(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let l = a.length() * b.length() * c.length();
    if l > 0.0 {
        a.cross(b).dot(c) / l
    } else {
        0.0
    }
}

/// The least normalised corner determinant over a table of corners.
fn least(p: &[DVec3], table: &[[usize; 4]]) -> f64 {
    table
        .iter()
        .map(|&[o, a, b, c]| normalised_det(p[a] - p[o], p[b] - p[o], p[c] - p[o]))
        .fold(f64::INFINITY, f64::min)
}

/// The scaled Jacobian of a cell of `shape` whose corners are `p` (at least
/// [`Shape::corners`] of them, in Gmsh's order); `None` for a shape the
/// certificate does not measure or too few corners. NaN coordinates give NaN.
#[must_use]
pub fn scaled_jacobian(shape: Shape, p: &[DVec3]) -> Option<f64> {
    if !shape.is_volume() || p.len() < shape.corners() {
        return None;
    }
    Some(match shape {
        Shape::Tetra => {
            let six_v = (p[1] - p[0]).cross(p[2] - p[0]).dot(p[3] - p[0]);
            let l = |i: usize, j: usize| (p[i] - p[j]).length();
            let products = [
                l(0, 1) * l(0, 2) * l(0, 3),
                l(1, 0) * l(1, 2) * l(1, 3),
                l(2, 0) * l(2, 1) * l(2, 3),
                l(3, 0) * l(3, 1) * l(3, 2),
            ];
            let most = products.iter().copied().fold(0.0, f64::max);
            if most > 0.0 {
                std::f64::consts::SQRT_2 * six_v / most
            } else if six_v.is_nan() {
                f64::NAN
            } else {
                0.0
            }
        }
        Shape::Hexahedron => {
            let x1 = (p[1] - p[0]) + (p[2] - p[3]) + (p[5] - p[4]) + (p[6] - p[7]);
            let x2 = (p[3] - p[0]) + (p[2] - p[1]) + (p[7] - p[4]) + (p[6] - p[5]);
            let x3 = (p[4] - p[0]) + (p[5] - p[1]) + (p[6] - p[2]) + (p[7] - p[3]);
            least(p, &HEX).min(normalised_det(x1, x2, x3))
        }
        Shape::Wedge => least(p, &WEDGE) * 2.0 / 3f64.sqrt(),
        Shape::Pyramid => least(p, &PYRAMID) * std::f64::consts::SQRT_2,
        _ => return None,
    })
}

/// What the certificate says of a set of cells, gathered a cell at a time
/// (so a file can be certified as it streams).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// The number of cells measured.
    pub measured: usize,
    /// The least scaled Jacobian over the measured cells (`None` if none).
    pub min: Option<f64>,
    /// The number of inverted or flat cells (scaled Jacobian ≤ 0, or NaN).
    pub inverted: usize,
    /// The first of them, by index.
    pub first_inverted: Option<usize>,
    /// Its scaled Jacobian.
    pub first_value: Option<f64>,
}

impl Summary {
    /// Counts cell `i`, of scaled Jacobian `s` (`None`: not measured).
    pub fn add(&mut self, i: usize, s: Option<f64>) {
        let Some(s) = s else { return };
        self.measured += 1;
        self.min = Some(self.min.map_or(s, |m| if s.is_nan() || m.is_nan() { f64::NAN } else { m.min(s) }));
        if s.is_nan() || s <= 0.0 {
            self.inverted += 1;
            if self.first_inverted.is_none() {
                self.first_inverted = Some(i);
                self.first_value = Some(s);
            }
        }
    }
}

/// The certificate of a set of cells: each one's scaled Jacobian, and the
/// summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Certificate {
    /// The scaled Jacobian of each cell, `None` for those not measured.
    pub scaled: Vec<Option<f64>>,
    /// The count, the least value and the inverted cells.
    pub summary: Summary,
}

impl Certificate {
    /// The certificate of the cells `cells()` (shape and node indices) over `points`.
    /// A node index past the points counts the cell as not measured.
    #[must_use]
    pub fn of<'a>(points: &[DVec3], cells: impl Iterator<Item = (Shape, &'a [usize])>) -> Self {
        let mut corners = Vec::with_capacity(8);
        let scaled: Vec<Option<f64>> = cells
            .map(|(shape, nodes)| {
                corners.clear();
                for &n in nodes.iter().take(shape.corners()) {
                    corners.push(*points.get(n)?);
                }
                scaled_jacobian(shape, &corners)
            })
            .collect();
        Self::from_scaled(scaled)
    }

    /// The certificate of cells whose scaled Jacobians are `scaled` (`None`: not measured).
    #[must_use]
    pub fn from_scaled(scaled: Vec<Option<f64>>) -> Self {
        let mut summary = Summary::default();
        for (i, s) in scaled.iter().enumerate() {
            summary.add(i, *s);
        }
        Self { scaled, summary }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> [DVec3; 8] {
        [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
        ]
    }

    #[test]
    fn ideal_cells_score_one() {
        let sj = |s, p: &[DVec3]| scaled_jacobian(s, p).unwrap_or(f64::NAN);
        assert!((sj(Shape::Hexahedron, &cube()) - 1.0).abs() < 1e-15);
        // The regular tetrahedron.
        let t = [
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(-1.0, 1.0, -1.0),
            DVec3::new(-1.0, -1.0, 1.0),
        ];
        let t = if (t[1] - t[0]).cross(t[2] - t[0]).dot(t[3] - t[0]) > 0.0 { t } else { [t[0], t[2], t[1], t[3]] };
        assert!((sj(Shape::Tetra, &t) - 1.0).abs() < 1e-14);
        // The right prism on an equilateral triangle, unit edges.
        let h = 3f64.sqrt() / 2.0;
        let tri = [DVec3::ZERO, DVec3::X, DVec3::new(0.5, h, 0.0)];
        let w = [tri[0], tri[1], tri[2], tri[0] + DVec3::Z, tri[1] + DVec3::Z, tri[2] + DVec3::Z];
        assert!((sj(Shape::Wedge, &w) - 1.0).abs() < 1e-14);
        // The pyramid with 8 unit edges.
        let a = std::f64::consts::FRAC_1_SQRT_2;
        let pyr = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y, DVec3::new(0.5, 0.5, a)];
        assert!((sj(Shape::Pyramid, &pyr) - 1.0).abs() < 1e-14);
    }

    /// A cube sheared by x += s z: the corners' edges (1,0,0), (0,1,0),
    /// (s,0,1) give 1/√(1 + s²), and so does the centre.
    #[test]
    fn sheared_hexahedron() {
        for s in [0.3, 1.0, 4.0] {
            let p = cube().map(|q| q + DVec3::X * s * q.z);
            let v = scaled_jacobian(Shape::Hexahedron, &p).unwrap_or(f64::NAN);
            assert!((v - 1.0 / (1.0 + s * s).sqrt()).abs() < 1e-15, "{s}: {v}");
        }
    }

    /// A tetrahedron pressed flat is 0; pressed through itself it is negative,
    /// and the certificate counts both and names the first.
    #[test]
    fn flattened_and_inverted_tetrahedra() {
        let tet = |z: f64| [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.2, 0.2, z)];
        let sj = |z| scaled_jacobian(Shape::Tetra, &tet(z)).unwrap_or(f64::NAN);
        assert_eq!(sj(0.0), 0.0);
        assert!(sj(-0.5) < 0.0 && sj(0.5) > 0.0);
        // The corner tetrahedron: 6V = 1, the largest product √2·√2·1 = 2.
        let corner = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let v = scaled_jacobian(Shape::Tetra, &corner).unwrap_or(f64::NAN);
        assert!((v - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
        let mut points = tet(0.5).to_vec();
        points.push(DVec3::new(0.2, 0.2, 0.0));
        points.push(DVec3::new(0.2, 0.2, -1.0));
        let cells: Vec<(Shape, Vec<usize>)> = vec![
            (Shape::Triangle, vec![0, 1, 2]),
            (Shape::Tetra, vec![0, 1, 2, 3]),
            (Shape::Tetra, vec![0, 1, 2, 4]),
            (Shape::Tetra, vec![0, 1, 2, 5]),
        ];
        let c = Certificate::of(&points, cells.iter().map(|(s, n)| (*s, n.as_slice())));
        assert_eq!((c.summary.measured, c.summary.inverted, c.summary.first_inverted), (3, 2, Some(2)));
        assert_eq!(c.scaled[0], None);
        assert!(c.summary.min.is_some_and(|m| m < 0.0));
    }

    /// Pushing the apex of a pyramid through its base, or a hexahedron's top
    /// face through its bottom, makes the cell negative.
    #[test]
    fn inverted_pyramid_and_hexahedron() {
        let pyr = |z| [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y, DVec3::new(0.5, 0.5, z)];
        assert!(scaled_jacobian(Shape::Pyramid, &pyr(-0.5)).is_some_and(|v| v < 0.0));
        let mut hex = cube();
        hex[6].z = -0.5;
        assert!(scaled_jacobian(Shape::Hexahedron, &hex).is_some_and(|v| v < 0.0));
        // Only one corner folded: the certificate still sees it.
        let mut hex = cube();
        hex[6] = DVec3::new(0.2, 0.2, 0.8);
        assert!(scaled_jacobian(Shape::Hexahedron, &hex).is_some_and(|v| v < 0.0));
    }

    /// The scaled Jacobian does not change under rotation, translation and
    /// uniform scaling.
    #[test]
    fn invariant_under_similarity() {
        let r = glam::DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
        let mut p = cube();
        p[6] += DVec3::new(0.3, -0.2, 0.4);
        let moved = p.map(|q| r * q * 2.5 + DVec3::new(3.0, -1.0, 2.0));
        let a = scaled_jacobian(Shape::Hexahedron, &p).unwrap_or(f64::NAN);
        let b = scaled_jacobian(Shape::Hexahedron, &moved).unwrap_or(f64::NAN);
        assert!((a - b).abs() < 1e-14 && a > 0.0 && a < 1.0, "{a} {b}");
    }
}
