//! The swirl: a rotation whose angle falls off with the distance to its centre
//! (survey §2.5.7, eq. 64, figure 31; A. Angelidis, M.-P. Cani, G. Wyvill,
//! S. King, "Swirling-Sweepers: Constant-Volume Modeling", Pacific Graphics 2004).
//!
//! f(p) = exp(φ(p) log R)·p with R the rotation by θ about the axis v through c and
//! φ(p) = μ(‖p − c‖/λ) (eq. 46): c + R(θφ)(p − c). The weight depends only on the
//! distance to c, which the rotation keeps, so every sphere about c turns
//! rigidly: the map is a bijection for any θ, its inverse is the swirl by −θ, and
//! det J = 1 everywhere: it preserves volume. J = R + (v × R u) ∇(θφ)ᵀ, u = p − c.
//!
//! The same construction with the falloff (1 − ρ²/r²)⁴ is Kurzion and Yagel's
//! rotate deflector (§2.1.4, eq. 8), which is built on this type.
//!
//! ```
//! use spacewarp::{Deformation, blend::Swirl};
//! use glam::DVec3;
//! let s = Swirl::new(DVec3::ZERO, DVec3::Z, 1.0, 1.0)?;
//! let p = DVec3::new(0.3, 0.0, 0.2);
//! assert!((s.apply(p).length() - p.length()).abs() < 1e-15);
//! assert!((s.jacobian(p).determinant() - 1.0).abs() < 1e-12);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::math::falloff::Falloff;
use crate::{Aabb, Deformation, ParamError};
use glam::{DMat3, DVec3};

/// A validated swirl.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Swirl {
    center: DVec3,
    axis: DVec3,
    theta: f64,
    radius: f64,
    falloff: Falloff,
}

impl Swirl {
    /// The swirl of centre `center`, unit-normalised `axis`, angle `theta`
    /// (radians) and radius of influence `lambda`, with eq. 46's falloff.
    ///
    /// # Errors
    /// A value that is not finite, a zero axis, or a radius that is not positive.
    pub fn new(center: DVec3, axis: DVec3, theta: f64, lambda: f64) -> Result<Self, ParamError> {
        Self::with_falloff(center, axis, theta, lambda, Falloff::Smooth)
    }

    /// A swirl with another falloff of ‖p − c‖/radius.
    ///
    /// # Errors
    /// As [`Swirl::new`], or an invalid falloff.
    pub fn with_falloff(
        center: DVec3,
        axis: DVec3,
        theta: f64,
        radius: f64,
        falloff: Falloff,
    ) -> Result<Self, ParamError> {
        if !center.is_finite() {
            return Err(ParamError::invalid("center", "must be finite"));
        }
        let axis = crate::error::direction("axis", axis.to_array())?;
        crate::error::finite("theta", theta)?;
        crate::error::positive("radius", radius)?;
        falloff.validate()?;
        Ok(Self { center, axis, theta, radius, falloff })
    }

    /// The same swirl with the angle θ·k.
    #[must_use]
    pub fn scaled(&self, k: f64) -> Self {
        Self { theta: self.theta * k, ..*self }
    }

    /// The centre.
    #[must_use]
    pub fn center(&self) -> DVec3 {
        self.center
    }

    /// The angle a at c + u and the factor k of its gradient ∇a = k u.
    #[inline(always)]
    fn angle(&self, u: DVec3) -> (f64, f64) {
        let d2 = u.length_squared();
        if d2 >= self.radius * self.radius && self.falloff.is_compact() {
            return (0.0, 0.0);
        }
        let d = d2.sqrt();
        let x = d / self.radius;
        let k = if d > 0.0 { self.theta * self.falloff.derivative(x) / (self.radius * d) } else { 0.0 };
        (self.theta * self.falloff.value(x), k)
    }

    /// The angle a at c + u alone (what [`Swirl::angle`] gives first).
    #[inline(always)]
    fn angle_only(&self, u: DVec3) -> f64 {
        let d2 = u.length_squared();
        if d2 >= self.radius * self.radius && self.falloff.is_compact() {
            return 0.0;
        }
        self.theta * self.falloff.value(d2.sqrt() / self.radius)
    }

    /// R(a) u by Rodrigues' formula, given sin a and cos a.
    #[inline(always)]
    fn rotate(&self, u: DVec3, s: f64, c: f64) -> DVec3 {
        let v = self.axis;
        u * c + v.cross(u) * s + v * (v.dot(u) * (1.0 - c))
    }

    /// The image of p and the image of the normal n by the co-matrix, not
    /// normalised: cof J = J⁻ᵀ (det J = 1), and with J = R + w ∇aᵀ,
    /// w = v × R u, Sherman–Morrison gives J⁻ᵀ n = R n − (R ∇a)(w · R n)
    /// (the denominator is 1 because ∇a ∥ u is perpendicular to v × u).
    #[inline(always)]
    pub(crate) fn apply_cotangent(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        let u = p - self.center;
        let (a, k) = self.angle(u);
        if a == 0.0 && k == 0.0 {
            return (p, n);
        }
        let (s, c) = sin_cos(a);
        let ru = self.rotate(u, s, c);
        let m = self.rotate(n, s, c);
        // R ∇a = k R u.
        (self.center + ru, m - ru * (k * self.axis.cross(ru).dot(m)))
    }
}

/// sin and cos by the arithmetic of the batch kernel's `sin_cos_block`, so
/// that one point and a block of points move alike, bit for bit.
#[inline(always)]
fn sin_cos(a: f64) -> (f64, f64) {
    crate::math::sincos::sin_cos(a)
}

impl Deformation for Swirl {
    /// Eq. 64.
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        let u = p - self.center;
        let a = self.angle_only(u);
        if a == 0.0 {
            return p;
        }
        let (s, c) = sin_cos(a);
        self.center + self.rotate(u, s, c)
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let u = p - self.center;
        let (a, k) = self.angle(u);
        let r = crate::math::rotation::about_axis(self.axis, a);
        r + crate::math::outer(self.axis.cross(r * u), u * k)
    }

    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        let (q, m) = self.apply_cotangent(p, n);
        (q, m.try_normalize().unwrap_or(n))
    }

    fn support(&self) -> Option<Aabb> {
        self.falloff.is_compact().then(|| Aabb::cube(self.center, self.radius))
    }

    /// A block at a time: the angles, then their sines and cosines together
    /// (`sin_cos_block`, which vectorises), then the rotations; compiled for
    /// the CPU.
    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(SwirlChunk { swirl: self, points });
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(self.scaled(-1.0)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    /// The chunk kernel gives each point `apply`'s bits, wide and at the
    /// baseline, with every kind of falloff (a whole and a fractional
    /// polynomial power, one with no compact support), in chunks shorter and
    /// longer than a block.
    #[test]
    fn the_chunk_kernel_gives_the_bits_of_apply() {
        let falloffs = [
            Falloff::Smooth,
            Falloff::Cos2,
            Falloff::Poly { exponent: 3.0 },
            Falloff::Poly { exponent: 2.5 },
            Falloff::InversePower { exponent: 2.0 },
        ];
        let centre = DVec3::new(0.2, -0.1, 0.0);
        for falloff in falloffs {
            let s = Swirl::with_falloff(centre, DVec3::new(0.3, 1.0, -0.4), 2.7, 0.8, falloff).unwrap();
            for n in [1, 63, 64, 65, 3001] {
                let mut points = cloud(n, DVec3::ZERO, 1.2);
                points.extend([centre, centre + DVec3::new(0.3, 0.1, 0.0)]);
                crate::math::simd::check_chunk_is_apply(&s, &points);
            }
        }
    }

    #[test]
    fn sin_cos_matches_the_library() {
        for i in -1000..=1000 {
            let a = f64::from(i) * 1e-4;
            let (s, c) = sin_cos(a);
            assert!((s - a.sin()).abs() < 2e-17 && (c - a.cos()).abs() < 2e-16, "{a}");
        }
    }

    proptest! {
        #[test]
        fn unit_determinant_everywhere(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0,
                                       theta in -10.0f64..10.0, ax in -1.0f64..1.0) {
            let s = Swirl::new(DVec3::new(0.1, -0.2, 0.3), DVec3::new(ax, 0.5, 0.2), theta, 1.1).unwrap();
            let p = DVec3::new(x, y, z);
            prop_assert!((s.jacobian(p).determinant() - 1.0).abs() < 1e-9);
            check_jacobian(&s, p, 1e-5).map_err(TestCaseError::fail)?;
            check_inverse(&s, p, 1e-12).map_err(TestCaseError::fail)?;
            check_identity_outside(&s, p).map_err(TestCaseError::fail)?;
            check_normal(&s, p, DVec3::new(0.2, 0.4, -0.9), 1e-4).map_err(TestCaseError::fail)?;
        }
    }
}

crate::math::simd::kernel!(
    /// [`Swirl::apply_chunk`]'s body.
    SwirlChunk<'a> { swirl: &'a Swirl, points: &'a mut [DVec3] } => {
        use crate::math::sincos::{sin_cos_block, BLOCK};
        let (mut a, mut s, mut c) = ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
        for block in points.chunks_mut(BLOCK) {
            let n = block.len();
            // angle_only's operations, the falloff a block at a time.
            let (r2, compact) = (swirl.radius * swirl.radius, swirl.falloff.is_compact());
            let mut d2 = [0.0; BLOCK];
            for ((ai, d), p) in a.iter_mut().zip(d2.iter_mut()).zip(block.iter()) {
                *d = (*p - swirl.center).length_squared();
                *ai = d.sqrt() / swirl.radius;
            }
            swirl.falloff.values(&mut a[..n]);
            for (ai, &d) in a.iter_mut().zip(&d2) {
                *ai = if d >= r2 && compact { 0.0 } else { swirl.theta * *ai };
            }
            // The points that turn (a ≠ 0; the others keep their bits), gathered without a
            // branch, their coordinates apart: their sines, cosines and rotations in lanes.
            let (mut at, mut m) = ([0usize; BLOCK], 0);
            let (mut am, mut u) = ([0.0; BLOCK], [[0.0; BLOCK]; 3]);
            for (k, (&ak, p)) in a.iter().zip(block.iter()).enumerate() {
                let d = *p - swirl.center;
                (at[m], am[m], u[0][m], u[1][m], u[2][m]) = (k, ak, d.x, d.y, d.z);
                m += usize::from(ak != 0.0);
            }
            sin_cos_block(&am[..m], &mut s[..m], &mut c[..m]);
            let mut q = [[0.0; BLOCK]; 3];
            for k in 0..BLOCK {
                let r = swirl.center + swirl.rotate(DVec3::new(u[0][k], u[1][k], u[2][k]), s[k], c[k]);
                (q[0][k], q[1][k], q[2][k]) = (r.x, r.y, r.z);
            }
            for (j, &k) in at.iter().enumerate().take(m) {
                if let Some(p) = block.get_mut(k) {
                    *p = DVec3::new(q[0][j], q[1][j], q[2][j]);
                }
            }
        }
    }
);
