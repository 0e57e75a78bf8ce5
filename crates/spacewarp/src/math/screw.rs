//! Logarithms and exponentials of affine motions in closed form (survey eq. 47,
//! 68–71): the fractions exp(φ log M) that sweepers and swirls are made of.
//!
//! The log of an affine map p ↦ E p + e is the 4×4 matrix L = [[A, b], [0, 0]].
//! Here A = \[ω\]× + diag(δ): the rotations and screws (δ = 0, eq. 69's pair
//! (n, m) = (ω, b)), the scalings along the world axes (ω = 0), translations
//! (both 0), and sums of these, which simultaneous tools need (eq. 59–61, 65).
//!
//! exp L in closed form:
//! * δ = 0, θ = ‖ω‖ > 0: eq. 71, exp L = I + L + (1 − cos θ)/θ² L² + (θ − sin θ)/θ³ L³,
//!   i.e. the rotation R = I + (sin θ/θ)Ω + (1 − cos θ)/θ² Ω² and the translation V b
//!   with V = I + (1 − cos θ)/θ² Ω + (θ − sin θ)/θ³ Ω². Eq. 70's pure rotation (m·n = 0)
//!   is the special case whose V b = c − R c for the centre c = ω × m/‖ω‖².
//! * ω = 0: the linear part diag(e^δ) and the translation b_i (e^{δ_i} − 1)/δ_i.
//! * otherwise (a rotation blended with a scaling) no closed form exists; a
//!   scaling-and-squaring Taylor series gives exp L to 1e-15. Only mixed
//!   simultaneous tools reach it.

use crate::math::real::{cos, exp, exp_m1, ln, sin};
use glam::{DMat3, DVec3};
use std::ops::{Add, Mul};

/// p ↦ `linear` p + `translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// The linear part.
    pub linear: DMat3,
    /// The translation.
    pub translation: DVec3,
}

impl Affine {
    /// The identity.
    pub const IDENTITY: Self = Self { linear: DMat3::IDENTITY, translation: DVec3::ZERO };

    /// The image of `p`.
    #[inline]
    #[must_use]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.linear * p + self.translation
    }

    /// `self ∘ other`.
    #[must_use]
    pub fn then_after(&self, other: &Self) -> Self {
        Self { linear: self.linear * other.linear, translation: self.linear * other.translation + self.translation }
    }

    /// `other ∘ self⁻¹`: the motion taking this map to `other` (`None` when this one is singular).
    #[must_use]
    pub fn to(&self, other: &Self) -> Option<Self> {
        let det = self.linear.determinant();
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let linear = other.linear * self.linear.inverse();
        Some(Self { linear, translation: other.translation - linear * self.translation })
    }

    /// The map a fraction w of the way from this one to `other` along the
    /// screw between them, exp(w log(other ∘ self⁻¹)) ∘ self: `None` unless
    /// that motion is rigid and not a half turn (whose log is not unique).
    #[must_use]
    pub fn screw_toward(&self, other: &Self, w: f64) -> Option<Self> {
        let rel = self.to(other)?;
        if !crate::math::rotation::is_rotation(rel.linear, 1e-9) {
            return None;
        }
        AffineLog::from_rigid(rel.linear, rel.translation).map(|log| (log * w).exp().then_after(self))
    }
}

/// The log [[A, b], [0, 0]] of an affine motion, A = \[ω\]× + diag(δ).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AffineLog {
    /// The rotation part ω (the n of eq. 68–69).
    pub omega: DVec3,
    /// The log-scale part δ along the world axes.
    pub delta: DVec3,
    /// The translation part b (the m of eq. 68–69).
    pub b: DVec3,
}

/// The skew matrix \[ω\]×, with \[ω\]× p = ω × p.
#[must_use]
pub fn skew(w: DVec3) -> DMat3 {
    DMat3::from_cols(DVec3::new(0.0, w.z, -w.y), DVec3::new(-w.z, 0.0, w.x), DVec3::new(w.y, -w.x, 0.0))
}

/// (1 − cos θ)/θ² and (θ − sin θ)/θ³, with series near 0.
#[inline]
fn rodrigues_coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < 1e-3 {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0)
    } else {
        let s = sin(theta);
        let half = sin(0.5 * theta);
        (s / theta, 2.0 * half * half / (theta * theta), (theta - s) / (theta * theta * theta))
    }
}

impl AffineLog {
    /// The zero log (the identity motion).
    pub const ZERO: Self = Self { omega: DVec3::ZERO, delta: DVec3::ZERO, b: DVec3::ZERO };

    /// The log of the translation by `d`.
    #[must_use]
    pub fn translation(d: DVec3) -> Self {
        Self { b: d, ..Self::ZERO }
    }

    /// The log of the rotation by `angle` (radians, right-handed) about the unit
    /// `axis` through `center`: eq. 68, n = θv, m = c × n.
    #[must_use]
    pub fn rotation(center: DVec3, axis: DVec3, angle: f64) -> Self {
        let n = angle * axis;
        Self { omega: n, delta: DVec3::ZERO, b: center.cross(n) }
    }

    /// The log of the scaling by `factors` (> 0) along the world axes about `center`.
    #[must_use]
    pub fn scaling(center: DVec3, factors: DVec3) -> Self {
        let delta = DVec3::new(ln(factors.x), ln(factors.y), ln(factors.z));
        Self { omega: DVec3::ZERO, delta, b: -delta * center }
    }

    /// The log of the rigid motion p ↦ R p + t; `None` if R is a half turn, whose
    /// log is not unique.
    #[must_use]
    pub fn from_rigid(rotation: DMat3, t: DVec3) -> Option<Self> {
        let (axis, mut angle) = glam::DQuat::from_mat3(&rotation).normalize().to_axis_angle();
        let mut axis = axis;
        if angle > std::f64::consts::PI {
            angle = std::f64::consts::TAU - angle;
            axis = -axis;
        }
        if angle < 1e-12 {
            return Some(Self::translation(t));
        }
        if std::f64::consts::PI - angle < 1e-9 {
            return None;
        }
        let omega = angle * axis;
        let o = skew(omega);
        // V⁻¹ = I − Ω/2 + (1/θ²)(1 − θ sin θ / (2(1 − cos θ))) Ω².
        let k = (1.0 - angle * sin(angle) / (2.0 * (1.0 - cos(angle)))) / (angle * angle);
        let v_inv = DMat3::IDENTITY - o * 0.5 + o * o * k;
        Some(Self { omega, delta: DVec3::ZERO, b: v_inv * t })
    }

    /// The log of the scaling p ↦ diag(σ) p + t, σ > 0.
    #[must_use]
    pub fn from_scaling(factors: DVec3, t: DVec3) -> Self {
        let delta = DVec3::new(ln(factors.x), ln(factors.y), ln(factors.z));
        let k = |d: f64, s: f64| if d.abs() < 1e-12 { 1.0 } else { d / (s - 1.0) };
        Self {
            omega: DVec3::ZERO,
            delta,
            b: t * DVec3::new(k(delta.x, factors.x), k(delta.y, factors.y), k(delta.z, factors.z)),
        }
    }

    /// The matrix A.
    #[must_use]
    pub fn linear(&self) -> DMat3 {
        skew(self.omega) + DMat3::from_diagonal(self.delta)
    }

    /// L·p = A p + b: the velocity of p in the flow of the motion.
    #[inline]
    #[must_use]
    pub fn velocity(&self, p: DVec3) -> DVec3 {
        self.omega.cross(p) + self.delta * p + self.b
    }

    /// Whether the motion is rigid (no scaling part).
    #[must_use]
    pub fn is_rigid(&self) -> bool {
        self.delta == DVec3::ZERO
    }

    /// exp(L)·p, without building matrices where a closed form applies.
    #[inline]
    #[must_use]
    pub fn exp_apply(&self, p: DVec3) -> DVec3 {
        if self.delta == DVec3::ZERO {
            let theta = self.omega.length();
            if theta == 0.0 {
                return p + self.b;
            }
            let (a1, a2, a3) = rodrigues_coefficients(theta);
            let w = self.omega;
            let wp = w.cross(p);
            let wb = w.cross(self.b);
            return p + a1 * wp + a2 * w.cross(wp) + self.b + a2 * wb + a3 * w.cross(wb);
        }
        self.exp().apply(p)
    }

    /// exp L as an affine map.
    #[must_use]
    pub fn exp(&self) -> Affine {
        if self.delta == DVec3::ZERO {
            let theta = self.omega.length();
            let o = skew(self.omega);
            let (a1, a2, a3) = rodrigues_coefficients(theta);
            let o2 = o * o;
            let linear = DMat3::IDENTITY + o * a1 + o2 * a2;
            let v = DMat3::IDENTITY + o * a2 + o2 * a3;
            return Affine { linear, translation: v * self.b };
        }
        if self.omega == DVec3::ZERO {
            let d = self.delta;
            let k = |x: f64| {
                if x.abs() < 1e-300 {
                    1.0
                } else {
                    exp_m1(x) / x
                }
            };
            return Affine {
                linear: DMat3::from_diagonal(DVec3::new(exp(d.x), exp(d.y), exp(d.z))),
                translation: self.b * DVec3::new(k(d.x), k(d.y), k(d.z)),
            };
        }
        taylor_exp(self.linear(), self.b)
    }

    /// The log of the inverse motion.
    #[must_use]
    pub fn neg(&self) -> Self {
        self * -1.0
    }
}

impl Add for AffineLog {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self { omega: self.omega + o.omega, delta: self.delta + o.delta, b: self.b + o.b }
    }
}

impl Mul<f64> for AffineLog {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self { omega: self.omega * k, delta: self.delta * k, b: self.b * k }
    }
}

impl Mul<f64> for &AffineLog {
    type Output = AffineLog;
    fn mul(self, k: f64) -> AffineLog {
        *self * k
    }
}

/// exp [[a, b], [0, 0]] by scaling and squaring of a Taylor series.
fn taylor_exp(a: DMat3, b: DVec3) -> Affine {
    let norm = a.x_axis.abs().max_element().max(a.y_axis.abs().max_element()).max(a.z_axis.abs().max_element()) * 3.0
        + b.abs().max_element();
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm * scale > 0.25 && squarings < 64 {
        scale *= 0.5;
        squarings += 1;
    }
    let (a, b) = (a * scale, b * scale);
    // Σ L^k / k! on the 4×4 matrix, kept as (linear, translation).
    let mut term = Affine { linear: DMat3::IDENTITY, translation: DVec3::ZERO };
    let mut sum = term;
    for k in 1..=20 {
        // L^k/k! = [[A^k, A^{k−1} b]]/k!: b enters once, through L^1.
        let first = if k == 1 { 1.0 } else { 0.0 };
        let inv_k = 1.0 / f64::from(k);
        term = Affine { linear: a * term.linear * inv_k, translation: (a * term.translation + b * first) * inv_k };
        sum = Affine { linear: sum.linear + term.linear, translation: sum.translation + term.translation };
    }
    let mut e = sum;
    for _ in 0..squarings {
        e = e.then_after(&e);
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::about_axis;
    use proptest::prelude::*;

    fn close(a: Affine, b: Affine, tol: f64) -> bool {
        let d = a.linear - b.linear;
        d.x_axis.length() + d.y_axis.length() + d.z_axis.length() + (a.translation - b.translation).length() < tol
    }

    proptest! {
        #[test]
        fn exp_of_rotation_log_is_the_rotation(ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in 0.1f64..1.0,
                                                angle in -3.0f64..3.0, cx in -2.0f64..2.0, cy in -2.0f64..2.0) {
            let v = DVec3::new(ax, ay, az).normalize();
            let c = DVec3::new(cx, cy, 0.5);
            let r = about_axis(v, angle);
            let m = Affine { linear: r, translation: c - r * c };
            let e = AffineLog::rotation(c, v, angle).exp();
            prop_assert!(close(e, m, 1e-12));
            let p = DVec3::new(0.3, -0.7, 1.1);
            prop_assert!((AffineLog::rotation(c, v, angle).exp_apply(p) - m.apply(p)).length() < 1e-12);
            // log ∘ exp is the identity for rigid motions.
            let l = AffineLog::from_rigid(m.linear, m.translation).unwrap();
            prop_assert!(close(l.exp(), m, 1e-10));
        }

        #[test]
        fn exp_of_screw_and_scaling_match_the_series(wx in -2.0f64..2.0, wy in -2.0f64..2.0, wz in -2.0f64..2.0,
                                                      bx in -1.0f64..1.0, dx in -1.0f64..1.0, dy in -1.0f64..1.0) {
            let screw = AffineLog { omega: DVec3::new(wx, wy, wz), delta: DVec3::ZERO, b: DVec3::new(bx, 0.3, -0.2) };
            prop_assert!(close(screw.exp(), taylor_exp(screw.linear(), screw.b), 1e-11));
            let scale = AffineLog { omega: DVec3::ZERO, delta: DVec3::new(dx, dy, 0.2), b: DVec3::new(bx, 0.3, -0.2) };
            prop_assert!(close(scale.exp(), taylor_exp(scale.linear(), scale.b), 1e-11));
            // exp(L) exp(−L) = I.
            prop_assert!(close(screw.exp().then_after(&screw.neg().exp()), Affine::IDENTITY, 1e-11));
        }
    }

    #[test]
    fn fractions_of_translation_scaling_and_rotation() {
        let c = DVec3::new(1.0, 2.0, 3.0);
        let s = AffineLog::scaling(c, DVec3::splat(4.0));
        let half = (s * 0.5).exp();
        // Half of a scaling by 4 is a scaling by 2 about the same centre.
        assert!((half.apply(c + DVec3::X) - (c + 2.0 * DVec3::X)).length() < 1e-14);
        let t = AffineLog::translation(DVec3::new(0.0, 0.0, 2.0));
        assert!(((t * 0.25).exp_apply(DVec3::ZERO) - DVec3::new(0.0, 0.0, 0.5)).length() < 1e-15);
        let r = AffineLog::rotation(c, DVec3::Z, 1.0);
        assert!(((r * 0.5).exp_apply(c) - c).length() < 1e-14, "the centre stays");
        let e = AffineLog::from_scaling(DVec3::new(2.0, 3.0, 0.5), DVec3::ONE).exp();
        assert!((e.translation - DVec3::ONE).length() < 1e-14);
        assert!((e.linear * DVec3::ONE - DVec3::new(2.0, 3.0, 0.5)).length() < 1e-14);
        // Mixed rotation + scaling reaches the series, which is self-consistent.
        let mixed = r + s * 0.1;
        assert!(close(mixed.exp().then_after(&mixed.neg().exp()), Affine::IDENTITY, 1e-12));
    }
}
