//! Convex polytopes cut by planes: the Voronoi cells of DFFD (survey §2.5.3)
//! are boxes clipped by the bisector planes of the other control points, and
//! their stolen volumes clipped once more. Written here because Rust's
//! maintained Delaunay crates are planar; see [`crate::blend::Dffd`] for how
//! the cells are used and why no predicates are needed.

use crate::math::real::atan2;
use crate::Aabb;
use glam::DVec3;

/// One face of a Voronoi cell: a convex loop of the cell's vertices,
/// counter-clockwise seen from outside, and the cell across it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Face {
    pub(crate) vertices: Vec<u32>,
    pub(crate) neighbour: Option<u32>,
}

/// A convex Voronoi cell.
#[derive(Clone, Debug, PartialEq, Default)]
pub(crate) struct Cell {
    pub(crate) vertices: Vec<DVec3>,
    pub(crate) faces: Vec<Face>,
}

/// A convex polyhedron under construction: faces as loops of positions.
#[derive(Clone, Debug)]
pub(crate) struct Polytope {
    pub(crate) faces: Vec<(Vec<DVec3>, Option<u32>)>,
}

impl Polytope {
    pub(crate) fn cuboid(b: &Aabb) -> Self {
        let (lo, hi) = (b.min(), b.max());
        let c = |i: usize| DVec3::new([lo.x, hi.x][i & 1], [lo.y, hi.y][(i >> 1) & 1], [lo.z, hi.z][(i >> 2) & 1]);
        // Outward counter-clockwise loops of the 8 corners (bit 0: x, 1: y, 2: z).
        let loops = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
        Self { faces: loops.iter().map(|l| (l.iter().map(|&i| c(i)).collect(), None)).collect() }
    }

    /// Keeps the part where n·y ≤ d; the new face is labelled `label`.
    pub(crate) fn clip(&mut self, n: DVec3, d: f64, eps: f64, label: u32) {
        let outside = self.faces.iter().flat_map(|f| f.0.iter()).any(|p| n.dot(*p) - d > eps);
        if !outside {
            return;
        }
        let mut cut: Vec<DVec3> = Vec::new();
        let mut faces = Vec::with_capacity(self.faces.len() + 1);
        for (face, label) in &self.faces {
            let mut out = Vec::with_capacity(face.len() + 2);
            for (k, &a) in face.iter().enumerate() {
                let b = face[(k + 1) % face.len()];
                let (sa, sb) = (n.dot(a) - d, n.dot(b) - d);
                if sa <= eps {
                    out.push(a);
                    if sa >= -eps {
                        cut.push(a);
                    }
                }
                if (sa < -eps && sb > eps) || (sa > eps && sb < -eps) {
                    let q = a + (b - a) * (sa / (sa - sb));
                    out.push(q);
                    cut.push(q);
                }
            }
            dedup_loop(&mut out, eps);
            if out.len() >= 3 && vector_area(&out).length() > eps * eps {
                faces.push((out, *label));
            }
        }
        dedup_points(&mut cut, eps);
        if cut.len() >= 3 {
            let centre = cut.iter().copied().sum::<DVec3>() / cut.len() as f64;
            let e1 = n.any_orthonormal_vector();
            let e2 = n.cross(e1);
            let angle = |p: &DVec3| atan2((*p - centre).dot(e2), (*p - centre).dot(e1));
            cut.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
            if vector_area(&cut).length() > eps * eps {
                faces.push((cut, Some(label)));
            }
        }
        self.faces = faces;
    }

    /// The largest distance from `p` to a vertex.
    pub(crate) fn radius(&self, p: DVec3) -> f64 {
        self.faces.iter().flat_map(|f| f.0.iter()).map(|q| (*q - p).length()).fold(0.0, f64::max)
    }

    /// The cell with shared vertices (merged within `eps`).
    pub(crate) fn into_cell(self, eps: f64) -> Cell {
        let mut cell = Cell::default();
        for (face, neighbour) in self.faces {
            let vertices = face
                .into_iter()
                .map(|p| {
                    let found = cell.vertices.iter().position(|q| (*q - p).length() <= eps);
                    found.unwrap_or_else(|| {
                        cell.vertices.push(p);
                        cell.vertices.len() - 1
                    }) as u32
                })
                .collect();
            cell.faces.push(Face { vertices, neighbour });
        }
        cell
    }
}

pub(crate) fn vector_area(poly: &[DVec3]) -> DVec3 {
    let o = poly[0];
    poly.windows(2).map(|w| (w[0] - o).cross(w[1] - o)).sum::<DVec3>() * 0.5
}

pub(crate) fn dedup_loop(poly: &mut Vec<DVec3>, eps: f64) {
    poly.dedup_by(|a, b| (*a - *b).length() <= eps);
    while poly.len() > 1 && (poly[0] - poly[poly.len() - 1]).length() <= eps {
        poly.pop();
    }
}

pub(crate) fn dedup_points(points: &mut Vec<DVec3>, eps: f64) {
    let mut kept: Vec<DVec3> = Vec::with_capacity(points.len());
    for p in points.drain(..) {
        if kept.iter().all(|q| (*q - p).length() > eps) {
            kept.push(p);
        }
    }
    *points = kept;
}
