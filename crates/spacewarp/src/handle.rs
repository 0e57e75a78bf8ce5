//! Handles: a technique's control structure in world coordinates, as a viewer
//! draws it and a modeler picks and drags it.
//!
//! Every recipe kind reports its handles ([`crate::recipe::Spec::handles`]):
//! axes, curves, lattices, tools, balls of influence, frames, planes. Each is
//! tagged with its [`Role`], so that a front end knows how to show it before
//! and after the deformation without knowing the kind: the command line's
//! gallery, the modeler and the Python package all draw from this one
//! description, never from a recipe's own rows.

use crate::math::real::{cos, sin};
use crate::Aabb;
use glam::DVec3;

/// What a handle is to the deformation, which says how to draw it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// The control structure at rest (a reference curve, a lattice before its
    /// points move): shown before the deformation; afterwards its
    /// [`Role::Deformed`] counterpart stands in its place.
    Reference,
    /// The control structure as the user moved it (a wire, a moved lattice):
    /// shown after the deformation.
    Deformed,
    /// Something the deformation carries along (a sweeper's tool, a twisted
    /// axis): drawn at rest before, and mapped by the deformation after.
    Tool,
    /// Fixed in space (a motion's path, a ball of influence, a constraint's
    /// arrow, a mirror plane): drawn as it is, before and after.
    Anchor,
}

/// The geometry of a handle, in world coordinates.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// One point (a constraint, a centre).
    Point(DVec3),
    /// A vector from a point (a displacement, a translation).
    Arrow {
        /// Where it starts.
        from: DVec3,
        /// Where it ends.
        to: DVec3,
    },
    /// An open polyline through the points (a sampled curve, an axis).
    Polyline(Vec<DVec3>),
    /// Separate segments (the edges of Voronoi cells, bones).
    Segments(Vec<[DVec3; 2]>),
    /// A control net of `counts` points, index (i·n_y + j)·n_z + k.
    Lattice {
        /// The points.
        points: Vec<DVec3>,
        /// Points along each of the three directions.
        counts: [usize; 3],
    },
    /// A parallelepiped: a corner and its three edge vectors.
    Box {
        /// The corner.
        origin: DVec3,
        /// The edges from it.
        edges: [DVec3; 3],
    },
    /// A ball (a tool, a radius of influence).
    Ball {
        /// The centre.
        center: DVec3,
        /// The radius.
        radius: f64,
    },
    /// An ellipsoid given by its centre and its three semi-axes as vectors.
    Ellipsoid {
        /// The centre.
        center: DVec3,
        /// The semi-axes.
        axes: [DVec3; 3],
    },
    /// A circle.
    Circle {
        /// The centre.
        center: DVec3,
        /// The normal of its plane (unit).
        normal: DVec3,
        /// The radius.
        radius: f64,
    },
    /// A frame: an origin and three axis vectors (lengths as drawn).
    Frame {
        /// The origin.
        origin: DVec3,
        /// The axes.
        axes: [DVec3; 3],
    },
    /// A plane, drawn as a square of half-side `size` about `point`.
    Plane {
        /// A point of the plane.
        point: DVec3,
        /// Its normal (unit).
        normal: DVec3,
        /// Half the side of the square drawn.
        size: f64,
    },
    /// A triangle mesh (a reference surface, a mesh tool).
    Mesh {
        /// The vertices.
        vertices: Vec<DVec3>,
        /// The triangles (indices out of range are skipped when drawn).
        faces: Vec<[u32; 3]>,
    },
}

/// One handle: its role, its geometry and the recipe field it comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct Handle {
    /// How it relates to the deformation.
    pub role: Role,
    /// Its geometry, in world coordinates.
    pub shape: Shape,
    /// The recipe field it stands for (`tool`, `wires[1].wire`, `constraints[0]`).
    pub label: String,
}

/// Segments per full circle when a handle is drawn.
const CIRCLE_SEGMENTS: usize = 96;

impl Handle {
    /// A handle of `role` and `shape`, standing for the recipe field `label`.
    #[must_use]
    pub fn new(role: Role, shape: Shape, label: impl Into<String>) -> Self {
        Self { role, shape, label: label.into() }
    }

    /// The handle with every point mapped by `f` (a placement, a mirror).
    #[must_use]
    pub fn map(&self, f: impl Fn(DVec3) -> DVec3) -> Self {
        let dir = |c: DVec3, v: DVec3| f(c + v) - f(c);
        let shape = match &self.shape {
            Shape::Point(p) => Shape::Point(f(*p)),
            Shape::Arrow { from, to } => Shape::Arrow { from: f(*from), to: f(*to) },
            Shape::Polyline(p) => Shape::Polyline(p.iter().map(|q| f(*q)).collect()),
            Shape::Segments(s) => Shape::Segments(s.iter().map(|[a, b]| [f(*a), f(*b)]).collect()),
            Shape::Lattice { points, counts } => {
                Shape::Lattice { points: points.iter().map(|q| f(*q)).collect(), counts: *counts }
            }
            Shape::Box { origin, edges } => Shape::Box { origin: f(*origin), edges: edges.map(|e| dir(*origin, e)) },
            Shape::Ball { center, radius } => {
                // A ball stays a ball under rigid maps; otherwise it becomes an ellipsoid.
                let axes = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| dir(*center, e * *radius));
                let rigid = axes.iter().all(|a| (a.length() - radius).abs() <= 1e-12 * radius.max(1.0));
                if rigid {
                    Shape::Ball { center: f(*center), radius: *radius }
                } else {
                    Shape::Ellipsoid { center: f(*center), axes }
                }
            }
            Shape::Ellipsoid { center, axes } => {
                Shape::Ellipsoid { center: f(*center), axes: axes.map(|a| dir(*center, a)) }
            }
            Shape::Circle { center, normal, radius } => Shape::Circle {
                center: f(*center),
                normal: dir(*center, *normal).normalize_or(*normal),
                radius: *radius,
            },
            Shape::Frame { origin, axes } => Shape::Frame { origin: f(*origin), axes: axes.map(|a| dir(*origin, a)) },
            Shape::Plane { point, normal, size } => {
                Shape::Plane { point: f(*point), normal: dir(*point, *normal).normalize_or(*normal), size: *size }
            }
            Shape::Mesh { vertices, faces } => {
                Shape::Mesh { vertices: vertices.iter().map(|q| f(*q)).collect(), faces: faces.clone() }
            }
        };
        Self { role: self.role, shape, label: self.label.clone() }
    }

    /// The handle as line segments, for drawing: circles in 96 pieces,
    /// balls and ellipsoids as their three principal circles.
    #[must_use]
    pub fn segments(&self) -> Vec<[DVec3; 2]> {
        match &self.shape {
            Shape::Point(p) => [DVec3::X, DVec3::Y, DVec3::Z].map(|e| [*p - 0.05 * e, *p + 0.05 * e]).to_vec(),
            Shape::Arrow { from, to } => vec![[*from, *to]],
            Shape::Polyline(p) => polyline(p),
            Shape::Segments(s) => s.clone(),
            Shape::Lattice { points, counts } => lattice_net(points, *counts),
            Shape::Box { origin, edges } => {
                let corners: Vec<DVec3> = (0..8)
                    .map(|c| {
                        *origin
                            + edges[0] * f64::from(c >> 2 & 1)
                            + edges[1] * f64::from(c >> 1 & 1)
                            + edges[2] * f64::from(c & 1)
                    })
                    .collect();
                lattice_net(&corners, [2, 2, 2])
            }
            Shape::Ball { center, radius } => {
                let r = *radius;
                ellipsoid(*center, [DVec3::X * r, DVec3::Y * r, DVec3::Z * r])
            }
            Shape::Ellipsoid { center, axes } => ellipsoid(*center, *axes),
            Shape::Circle { center, normal, radius } => {
                let (a, b) = normal.normalize_or(DVec3::Z).any_orthonormal_pair();
                circle(*center, a * *radius, b * *radius)
            }
            Shape::Frame { origin, axes } => axes.iter().map(|a| [*origin, *origin + *a]).collect(),
            Shape::Plane { point, normal, size } => {
                let (a, b) = normal.normalize_or(DVec3::Z).any_orthonormal_pair();
                let c = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)]
                    .map(|(s, t)| *point + *size * (s * a + t * b));
                polyline(&c)
            }
            Shape::Mesh { vertices, faces } => faces
                .iter()
                .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
                .filter_map(|(a, b)| Some([*vertices.get(a as usize)?, *vertices.get(b as usize)?]))
                .collect(),
        }
    }

    /// The box of the handle's drawn segments (None when it has none).
    #[must_use]
    pub fn bounds(&self) -> Option<Aabb> {
        Aabb::from_points(self.segments().into_iter().flatten())
    }
}

/// The segments between consecutive points.
#[must_use]
pub fn polyline(points: &[DVec3]) -> Vec<[DVec3; 2]> {
    points.windows(2).map(|w| [w[0], w[1]]).collect()
}

/// A closed curve c + cos t·a + sin t·b, in 96 segments.
fn circle(c: DVec3, a: DVec3, b: DVec3) -> Vec<[DVec3; 2]> {
    let at = |k: usize| {
        let t = std::f64::consts::TAU * k as f64 / CIRCLE_SEGMENTS as f64;
        c + cos(t) * a + sin(t) * b
    };
    (0..CIRCLE_SEGMENTS).map(|k| [at(k), at(k + 1)]).collect()
}

/// The three principal circles of an ellipsoid.
fn ellipsoid(c: DVec3, axes: [DVec3; 3]) -> Vec<[DVec3; 2]> {
    let mut s = circle(c, axes[0], axes[1]);
    s.extend(circle(c, axes[1], axes[2]));
    s.extend(circle(c, axes[2], axes[0]));
    s
}

/// The edges of a control net of `counts` points, index (i·n_y + j)·n_z + k.
fn lattice_net(points: &[DVec3], counts: [usize; 3]) -> Vec<[DVec3; 2]> {
    let [nx, ny, nz] = counts;
    let at = |i: usize, j: usize, k: usize| {
        (i < nx && j < ny && k < nz).then(|| points.get((i * ny + j) * nz + k).copied()).flatten()
    };
    let mut v = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let Some(p) = at(i, j, k) else { continue };
                v.extend([at(i + 1, j, k), at(i, j + 1, k), at(i, j, k + 1)].into_iter().flatten().map(|q| [p, q]));
            }
        }
    }
    v
}

/// `n + 1` samples of `f` over [0, 1].
#[must_use]
pub fn samples(n: u32, f: impl Fn(f64) -> DVec3) -> Vec<DVec3> {
    (0..=n).map(|k| f(f64::from(k) / f64::from(n))).collect()
}

/// The part of the segment ab inside the box (Liang–Barsky), if any.
#[must_use]
pub fn clip_segment(a: DVec3, b: DVec3, within: &Aabb) -> Option<[DVec3; 2]> {
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    let d = b - a;
    for k in 0..3 {
        let (lo, hi) = (within.min()[k], within.max()[k]);
        if d[k].abs() < 1e-15 {
            if a[k] < lo || a[k] > hi {
                return None;
            }
            continue;
        }
        let (mut u, mut v) = ((lo - a[k]) / d[k], (hi - a[k]) / d[k]);
        if u > v {
            std::mem::swap(&mut u, &mut v);
        }
        t0 = t0.max(u);
        t1 = t1.min(v);
        if t0 >= t1 {
            return None;
        }
    }
    Some([a + d * t0, a + d * t1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_draw_where_they_are() {
        let ball = Handle::new(Role::Tool, Shape::Ball { center: DVec3::ONE, radius: 0.5 }, "tool");
        let segs = ball.segments();
        assert_eq!(segs.len(), 3 * CIRCLE_SEGMENTS);
        for [a, _] in &segs {
            assert!(((*a - DVec3::ONE).length() - 0.5).abs() < 1e-12);
        }
        let b =
            Handle::new(Role::Anchor, Shape::Box { origin: DVec3::ZERO, edges: [DVec3::X, DVec3::Y, DVec3::Z] }, "");
        assert_eq!(b.segments().len(), 12);
        assert_eq!(b.bounds(), Some(Aabb::new(DVec3::ZERO, DVec3::ONE)));
        let net = Shape::Lattice { points: vec![DVec3::ZERO; 27], counts: [3, 3, 3] };
        assert_eq!(Handle::new(Role::Reference, net, "").segments().len(), 3 * 3 * 3 * 3 - 3 * 9);
    }

    #[test]
    fn mapping_keeps_balls_under_rigid_maps_only() {
        let ball = Handle::new(Role::Tool, Shape::Ball { center: DVec3::ZERO, radius: 2.0 }, "tool");
        let moved = ball.map(|p| p + DVec3::X);
        assert_eq!(moved.shape, Shape::Ball { center: DVec3::X, radius: 2.0 });
        let squashed = ball.map(|p| p * DVec3::new(1.0, 1.0, 0.5));
        assert!(matches!(squashed.shape, Shape::Ellipsoid { axes, .. } if (axes[2].z - 1.0).abs() < 1e-12));
    }
}
