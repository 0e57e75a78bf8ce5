//! Rotations about an axis (Rodrigues' formula) and their derivative.

use crate::math::real::{atan2, sin_cos};
use glam::{DMat3, DVec3};

/// The rotation by `angle` (radians, right-handed) about the unit axis `n`.
#[inline]
#[must_use]
pub fn about_axis(n: DVec3, angle: f64) -> DMat3 {
    let (s, c) = sin_cos(angle);
    from_sin_cos(n, s, c)
}

/// The rotation about the unit axis `n` by the angle whose sine and cosine are `s` and `c`.
#[inline(always)]
#[must_use]
pub fn from_sin_cos(n: DVec3, s: f64, c: f64) -> DMat3 {
    let t = 1.0 - c;
    DMat3::from_cols(
        DVec3::new(t * n.x * n.x + c, t * n.x * n.y + s * n.z, t * n.x * n.z - s * n.y),
        DVec3::new(t * n.x * n.y - s * n.z, t * n.y * n.y + c, t * n.y * n.z + s * n.x),
        DVec3::new(t * n.x * n.z + s * n.y, t * n.y * n.z - s * n.x, t * n.z * n.z + c),
    )
}

/// A rotation that maps e_z onto the unit vector `w`.
#[must_use]
pub fn z_onto(w: DVec3) -> DMat3 {
    let axis = DVec3::Z.cross(w);
    let s = axis.length();
    let c = DVec3::Z.dot(w);
    if s < 1e-15 {
        if c > 0.0 {
            DMat3::IDENTITY
        } else {
            DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0))
        }
    } else {
        about_axis(axis / s, atan2(s, c))
    }
}

/// Whether `m` is a rotation: orthonormal columns and determinant +1, to `tol`.
#[must_use]
pub fn is_rotation(m: DMat3, tol: f64) -> bool {
    let d = m.transpose() * m - DMat3::IDENTITY;
    let off = d.x_axis.abs().max_element().max(d.y_axis.abs().max_element()).max(d.z_axis.abs().max_element());
    off <= tol && (m.determinant() - 1.0).abs() <= tol
}

/// The rotation R that best maps the points `a` onto the points `b` after
/// centring both (Kabsch: least squares Σ‖R(a_i − ā) − (b_i − b̄)‖²), when
/// the points determine it: `None` for fewer than three points off one line,
/// or lists of different lengths.
#[must_use]
pub fn best_fit(a: &[DVec3], b: &[DVec3]) -> Option<DMat3> {
    if a.len() != b.len() || a.len() < 3 {
        return None;
    }
    let n = a.len() as f64;
    let (ca, cb) = (a.iter().sum::<DVec3>() / n, b.iter().sum::<DVec3>() / n);
    let h = a.iter().zip(b).fold(nalgebra::Matrix3::<f64>::zeros(), |h, (p, q)| {
        let (p, q) = (*p - ca, *q - cb);
        h + nalgebra::Vector3::new(p.x, p.y, p.z) * nalgebra::Vector3::new(q.x, q.y, q.z).transpose()
    });
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut s = svd.singular_values;
    s.as_mut_slice().sort_by(|x, y| y.total_cmp(x));
    if s[1].is_nan() || s[1] <= 1e-9 * s[0].max(f64::MIN_POSITIVE) {
        return None;
    }
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d)) * u.transpose();
    Some(DMat3::from_cols_array(&[
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotates_right_handed_and_maps_z() {
        let r = about_axis(DVec3::Z, std::f64::consts::FRAC_PI_2);
        assert!((r * DVec3::X - DVec3::Y).length() < 1e-15);
        let w = DVec3::new(1.0, -2.0, 0.5).normalize();
        assert!((z_onto(w) * DVec3::Z - w).length() < 1e-14);
        assert!(is_rotation(z_onto(w), 1e-12));
        assert!((z_onto(-DVec3::Z) * DVec3::Z + DVec3::Z).length() < 1e-15);
    }
}
