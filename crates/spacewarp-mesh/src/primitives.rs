//! Built-in shapes: the survey's superellipsoid, spheres, a plane, a box and the
//! U-shape of figure 35. Every closed primitive is watertight and oriented with
//! counter-clockwise faces seen from outside.

use crate::Mesh;
use glam::DVec3;
use spacewarp::math::real::{powf, sin_cos};
use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// sign(c)·|c|^e, the signed power of Barr's superquadrics.
fn spow(c: f64, e: f64) -> f64 {
    c.signum() * powf(c.abs(), e)
}

/// Barr's superellipsoid with semi-axes `radii` and exponents `[e1, e2]`
/// (e1 along the z axis, e2 around it; 1 gives an ellipsoid, small values a box,
/// 2 a double cone), as a latitude–longitude mesh with `segments` vertices per
/// ring and `rings` bands, and its analytic normals.
///
/// x = a C(η)^{e1} C(ω)^{e2}, y = b C(η)^{e1} S(ω)^{e2}, z = c S(η)^{e1}.
#[must_use]
pub fn superellipsoid(radii: [f64; 3], exponents: [f64; 2], segments: u32, rings: u32) -> Mesh {
    let [a, b, c] = radii;
    let [e1, e2] = exponents;
    let segments = segments.max(3);
    let rings = rings.max(2);
    let point = |eta: f64, omega: f64| {
        let (se, ce) = sin_cos(eta);
        let (so, co) = sin_cos(omega);
        let p = DVec3::new(a * spow(ce, e1) * spow(co, e2), b * spow(ce, e1) * spow(so, e2), c * spow(se, e1));
        let n = DVec3::new(
            spow(ce, 2.0 - e1) * spow(co, 2.0 - e2) / a,
            spow(ce, 2.0 - e1) * spow(so, 2.0 - e2) / b,
            spow(se, 2.0 - e1) / c,
        );
        (p, n.normalize_or_zero())
    };
    let mut positions = vec![DVec3::new(0.0, 0.0, c)];
    let mut normals = vec![DVec3::Z];
    for i in 1..rings {
        let eta = FRAC_PI_2 - PI * f64::from(i) / f64::from(rings);
        for j in 0..segments {
            let (p, n) = point(eta, TAU * f64::from(j) / f64::from(segments));
            positions.push(p);
            normals.push(n);
        }
    }
    positions.push(DVec3::new(0.0, 0.0, -c));
    normals.push(-DVec3::Z);
    let faces = latitude_longitude_faces(segments, rings);
    // Lengths match and values are finite for positive radii and exponents.
    Mesh::new(positions, faces).and_then(|m| m.with_normals(normals)).unwrap_or_default()
}

/// Faces of a mesh of north pole, `rings − 1` rings of `segments` vertices, south pole.
fn latitude_longitude_faces(segments: u32, rings: u32) -> Vec<[u32; 3]> {
    let ring = |i: u32, j: u32| 1 + (i - 1) * segments + j % segments;
    let south = 1 + (rings - 1) * segments;
    let mut faces = Vec::new();
    for j in 0..segments {
        faces.push([0, ring(1, j), ring(1, j + 1)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1));
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    for j in 0..segments {
        faces.push([ring(rings - 1, j), south, ring(rings - 1, j + 1)]);
    }
    faces
}

/// A latitude–longitude sphere.
#[must_use]
pub fn uv_sphere(radius: f64, segments: u32, rings: u32) -> Mesh {
    superellipsoid([radius; 3], [1.0, 1.0], segments, rings)
}

/// The icosahedron subdivided `level` times, projected on the sphere
/// (10·4^level + 2 vertices, nearly uniform triangles).
#[must_use]
pub fn icosphere(radius: f64, level: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| DVec3::from_array(*p).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level.min(10) {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<DVec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]).normalize());
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let normals = positions.clone();
    let positions = positions.into_iter().map(|p| p * radius).collect();
    Mesh::new(positions, faces).and_then(|m| m.with_normals(normals)).unwrap_or_default()
}

/// The square [−size/2, size/2]² of the plane z = 0, in `n` × `n` quads, facing +z.
#[must_use]
pub fn grid_plane(size: f64, n: u32) -> Mesh {
    let n = n.max(1);
    let mut positions = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    for j in 0..=n {
        for i in 0..=n {
            let u = f64::from(i) / f64::from(n) - 0.5;
            let v = f64::from(j) / f64::from(n) - 0.5;
            positions.push(DVec3::new(u * size, v * size, 0.0));
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    let mut faces = Vec::with_capacity((2 * n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let normals = vec![DVec3::Z; positions.len()];
    Mesh::new(positions, faces).and_then(|m| m.with_normals(normals)).unwrap_or_default()
}

/// The boundary of a set of cubic cells: every face between an occupied and an
/// empty cell, as two triangles, vertices shared through their lattice
/// coordinates. Watertight and manifold when no two cells touch by an edge or a
/// corner only.
fn voxel_surface(dims: [u32; 3], cell: f64, origin: DVec3, occupied: &dyn Fn(i64, i64, i64) -> bool) -> Mesh {
    let mut index: HashMap<[i64; 3], u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    let mut vertex = |p: [i64; 3], positions: &mut Vec<DVec3>| {
        *index.entry(p).or_insert_with(|| {
            positions.push(origin + cell * DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            (positions.len() - 1) as u32
        })
    };
    for i in 0..i64::from(dims[0]) {
        for j in 0..i64::from(dims[1]) {
            for k in 0..i64::from(dims[2]) {
                if !occupied(i, j, k) {
                    continue;
                }
                let c = [i, j, k];
                for d in 0..3 {
                    let (u, v) = ((d + 1) % 3, (d + 2) % 3);
                    for side in [1i64, 0] {
                        let mut nb = c;
                        nb[d] += if side == 1 { 1 } else { -1 };
                        if occupied(nb[0], nb[1], nb[2]) {
                            continue;
                        }
                        let mut base = c;
                        base[d] += side;
                        let mut corner = |du: i64, dv: i64| {
                            let mut p = base;
                            p[u] += du;
                            p[v] += dv;
                            vertex(p, &mut positions)
                        };
                        let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
                        if side == 1 {
                            faces.push([q[0], q[1], q[2]]);
                            faces.push([q[0], q[2], q[3]]);
                        } else {
                            faces.push([q[0], q[2], q[1]]);
                            faces.push([q[0], q[3], q[2]]);
                        }
                    }
                }
            }
        }
    }
    let mut m = Mesh::new(positions, faces).unwrap_or_default();
    m.recompute_normals();
    m
}

/// The box of half-extents `h` centred at the origin, each face in `n` × `n` squares
/// of cells (n along the longest side).
#[must_use]
pub fn cuboid(h: [f64; 3], n: u32) -> Mesh {
    let longest = h[0].max(h[1]).max(h[2]);
    let cell = 2.0 * longest / f64::from(n.max(1));
    let dims = h.map(|x| ((2.0 * x / cell).round() as u32).max(1));
    let origin = -DVec3::new(f64::from(dims[0]), f64::from(dims[1]), f64::from(dims[2])) * cell / 2.0;
    let inside = move |i: i64, j: i64, k: i64| {
        i >= 0 && j >= 0 && k >= 0 && i < i64::from(dims[0]) && j < i64::from(dims[1]) && k < i64::from(dims[2])
    };
    voxel_surface(dims, cell, origin, &inside)
}

/// The U-shape of the survey's figure 35: two uprights joined by a base, with
/// sharp edges, spanning [−1, 1] in x, [0, 2] in y and [−0.25, 0.25] in z;
/// `n` cells across its width.
#[must_use]
pub fn u_shape(n: u32) -> Mesh {
    let n = i64::from(n.max(4) / 4 * 4);
    let cell = 2.0 / n as f64;
    let (w, h, d) = (n, n, (n / 4).max(1));
    let arm = n / 4;
    let inside = move |i: i64, j: i64, k: i64| {
        if i < 0 || j < 0 || k < 0 || i >= w || j >= h || k >= d {
            return false;
        }
        j < arm || i < arm || i >= w - arm
    };
    let dims = [w as u32, h as u32, d as u32];
    voxel_surface(dims, cell, DVec3::new(-1.0, 0.0, -(d as f64) * cell / 2.0), &inside)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure;

    fn closed_and_oriented(m: &Mesh) {
        let t = m.topology();
        assert!(t.is_closed());
        assert!(t.is_manifold(m));
        assert!(measure::volume(m) > 0.0, "outward orientation");
        let euler = m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64;
        assert_eq!(euler, 2);
    }

    #[test]
    fn closed_primitives_are_watertight_and_outward() {
        closed_and_oriented(&icosphere(1.0, 3));
        closed_and_oriented(&uv_sphere(1.0, 24, 12));
        closed_and_oriented(&superellipsoid([1.0, 0.5, 1.5], [0.3, 0.6], 32, 16));
        closed_and_oriented(&cuboid([1.0, 0.5, 0.25], 8));
        closed_and_oriented(&u_shape(16));
    }

    #[test]
    fn icosphere_level_5_volume_within_half_a_percent() {
        let v = measure::volume(&icosphere(1.0, 5));
        let exact = 4.0 / 3.0 * PI;
        assert!((v - exact).abs() / exact < 0.005, "{v} vs {exact}");
        assert_eq!(icosphere(1.0, 5).vertex_count(), 10 * 4usize.pow(5) + 2);
    }

    #[test]
    fn box_and_plane_measures_are_exact() {
        let b = cuboid([1.0, 0.5, 0.25], 8);
        assert!((measure::volume(&b) - 1.0).abs() < 1e-12);
        assert!((measure::area(&b) - 2.0 * (2.0 * 1.0 + 2.0 * 0.5 + 1.0 * 0.5)).abs() < 1e-12);
        let p = grid_plane(2.0, 5);
        assert!((measure::area(&p) - 4.0).abs() < 1e-12);
        assert!(!p.topology().is_closed() && p.topology().is_manifold(&p));
    }

    #[test]
    fn superellipsoid_normals_agree_with_faces() {
        let m = superellipsoid([1.0, 1.0, 1.0], [1.0, 1.0], 64, 32);
        let mut f = m.clone();
        f.recompute_normals();
        for (a, b) in m.normals().unwrap().iter().zip(f.normals().unwrap()) {
            assert!(a.angle_between(*b) < 0.05);
        }
    }
}
