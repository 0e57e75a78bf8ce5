//! Checks that any [`Deformation`] should pass, for this crate's tests and for
//! implementers of new techniques. Each returns `Err` with a description of
//! the first failure instead of panicking. Also the point clouds and the
//! sphere the tests and benchmarks share.
//!
//! Behind the `testing` feature (`spacewarp = { …, features = ["testing"] }`
//! in a crate's dev-dependencies), so that a library user's API holds the
//! deformations alone; the crate's own tests have it always.

use crate::{deform_normal, Deformation};
use glam::DVec3;

/// The analytic Jacobian at `p` equals the central difference, column by
/// column, to the relative tolerance `tol`.
///
/// # Errors
/// A description of the first column that differs.
pub fn check_jacobian(d: &dyn Deformation, p: DVec3, tol: f64) -> Result<(), String> {
    let h = 1e-6 * (1.0 + p.abs().max_element());
    let j = d.jacobian(p);
    for (k, e) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
        let fd = (d.apply(p + h * e) - d.apply(p - h * e)) / (2.0 * h);
        let err = (j.col(k) - fd).length();
        // Written so that a NaN error fails too.
        if err.is_nan() || err > tol * (1.0 + fd.length()) {
            return Err(format!("Jacobian column {k} at {p:?}: analytic {:?}, finite difference {fd:?}", j.col(k)));
        }
    }
    Ok(())
}

/// f⁻¹(f(p)) = p to `tol` (relative to 1 + |p|).
///
/// # Errors
/// When there is no inverse or the round trip misses.
pub fn check_inverse(d: &dyn Deformation, p: DVec3, tol: f64) -> Result<(), String> {
    let inv = d.inverse().ok_or("no inverse")?;
    let q = d.apply(p);
    let back = inv.apply(q);
    if (back - p).length() <= tol * (1.0 + p.length()) {
        Ok(())
    } else {
        Err(format!("inverse round trip: {p:?} -> {q:?} -> {back:?}"))
    }
}

/// The co-matrix normal of eq. 2 equals the normal of a tiny deformed triangle
/// around `p` perpendicular to `n` (angle below `tol` radians).
///
/// # Errors
/// When the two normals differ.
pub fn check_normal(d: &dyn Deformation, p: DVec3, n: DVec3, tol: f64) -> Result<(), String> {
    let n = n.normalize();
    let a = n.any_orthonormal_vector();
    let b = n.cross(a);
    let eps = 1e-6 * (1.0 + p.length());
    // Central differences along both edges: the error is O(eps²).
    let tri = (d.apply(p + eps * a) - d.apply(p - eps * a)).cross(d.apply(p + eps * b) - d.apply(p - eps * b));
    let tri = tri.try_normalize().ok_or("degenerate deformed triangle")?;
    let co = deform_normal(d.jacobian(p), n);
    let (_, from_batch) = d.apply_with_normal(p, n);
    let angle = tri.angle_between(co);
    if angle <= tol && from_batch.angle_between(co) <= tol {
        Ok(())
    } else {
        Err(format!("normal at {p:?}: triangle {tri:?}, co-matrix {co:?}, apply_with_normal {from_batch:?}"))
    }
}

/// f(p) = p exactly when `p` lies outside the support.
///
/// # Errors
/// When a point outside the support moves.
pub fn check_identity_outside(d: &dyn Deformation, p: DVec3) -> Result<(), String> {
    match d.support() {
        Some(b) if !b.contains(p) && d.apply(p) != p => {
            Err(format!("{p:?} lies outside the support {b:?} but moves to {:?}", d.apply(p)))
        }
        _ => Ok(()),
    }
}

/// The batch path agrees with the per-point path on `points`.
///
/// # Errors
/// When a point differs by more than `tol`.
pub fn check_batch(d: &dyn Deformation, points: &[DVec3], tol: f64) -> Result<(), String> {
    let mut batch = points.to_vec();
    d.apply_slice(&mut batch);
    for (p, b) in points.iter().zip(&batch) {
        let one = d.apply(*p);
        if (one - *b).length() > tol * (1.0 + one.length()) {
            return Err(format!("batch {b:?} vs single {one:?} at {p:?}"));
        }
    }
    Ok(())
}

/// `n` points of the box `center ± half` along every axis, from a Weyl
/// (additive recurrence) sequence: deterministic, evenly spread, and the same
/// on every machine. Used by tests and benchmarks.
#[must_use]
pub fn cloud(n: usize, center: DVec3, half: f64) -> Vec<DVec3> {
    (0..n)
        .map(|i| {
            let f = i as f64;
            let unit = DVec3::new((f * 0.754_877_666).fract(), (f * 0.569_840_291).fract(), (f * 0.362_437_4).fract());
            center + (unit * 2.0 - DVec3::ONE) * half
        })
        .collect()
}

/// A UV sphere of radius 1 about the origin: `lat` bands (≥ 2) of `lon`
/// (≥ 3) quads split in triangles, fans at the poles, 2·lon·(lat − 1)
/// triangles, outward. Vertices and faces.
#[must_use]
pub fn uv_sphere(lat: u32, lon: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let (lat, lon) = (lat.max(2), lon.max(3));
    let mut v = vec![DVec3::Z];
    for i in 1..lat {
        let th = std::f64::consts::PI * f64::from(i) / f64::from(lat);
        let (s, c) = crate::math::real::sin_cos(th);
        for j in 0..lon {
            let (sp, cp) = crate::math::real::sin_cos(std::f64::consts::TAU * f64::from(j) / f64::from(lon));
            v.push(DVec3::new(s * cp, s * sp, c));
        }
    }
    v.push(-DVec3::Z);
    let last = (v.len() - 1) as u32;
    let at = |i: u32, j: u32| 1 + (i - 1) * lon + j % lon;
    let mut f = Vec::new();
    for j in 0..lon {
        f.push([0, at(1, j), at(1, j + 1)]);
        f.push([last, at(lat - 1, j + 1), at(lat - 1, j)]);
    }
    for i in 1..lat - 1 {
        for j in 0..lon {
            f.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            f.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (v, f)
}
