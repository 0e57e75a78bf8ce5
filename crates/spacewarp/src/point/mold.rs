//! Blanc mold: a radial scale by a function of the angle about the axis
//! (survey §2.1.2, figure 5).
//!
//! C. Blanc, 1994. The survey's formula was an image; the mold scales the
//! distance to the axis by a shape function of the polar angle φ = atan2(y, x).
//! We use the periodic shape function m(φ) = 1 + a cos(k(φ − φ0)) with k lobes:
//!
//! f(x, y, z) = (m(φ) x, m(φ) y, z).
//!
//! φ is preserved, det J = m(φ)² > 0 for |a| < 1, and the inverse divides by
//! m(φ). The Jacobian is undefined on the axis itself (x = y = 0), where f is
//! continuous but not differentiable.
//!
//! **No angle is computed.** With u = (x, y)/ρ = e^{iφ}, cos(k(φ − φ0)) is the
//! real part of uᵏ e^{−ikφ0}: k is an integer, so uᵏ comes from ⌊log₂ k⌋
//! complex squarings and products, and e^{−ikφ0} once, when the mold is
//! built. This needs only products, sums, one square root and two
//! divisions, correctly rounded on every target, so a block of points runs
//! in wide lanes with the same bits as one point; points within 10⁻¹⁵⁰ of
//! the axis or beyond 10¹⁵⁰ of it (where ρ² would underflow or overflow),
//! and points that are not finite, take atan2 and the sine instead.
//!
//! ```
//! use spacewarp::{Deformation, point::Mold};
//! use glam::DVec3;
//! let m = Mold::new(4, 0.5, 0.0)?;
//! assert!((m.apply(DVec3::new(1.0, 0.0, 0.0)) - DVec3::new(1.5, 0.0, 0.0)).length() < 1e-15);
//! # Ok::<(), spacewarp::ParamError>(())
//! ```

use crate::error::finite;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::real::{atan2, sin_cos};
use crate::math::sincos::BLOCK;
use crate::placement::{placed, Axis, PlacementParams};
use crate::spec::axis_handles;
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A validated mold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mold {
    lobes: f64,
    amplitude: f64,
    phase: f64,
    inverted: bool,
    /// k, for the powers of u.
    power: u32,
    /// (cos kφ0, sin kφ0).
    turn: (f64, f64),
}

/// ρ below which, or above which, a point takes the angle's path.
const NEAR_AXIS: f64 = 1e-150;
const FAR_FROM_AXIS: f64 = 1e150;

impl Mold {
    /// m(φ) = 1 + `amplitude`·cos(`lobes`·(φ − `phase`)), phase in radians.
    ///
    /// # Errors
    /// `lobes` = 0, |amplitude| ≥ 1 (m would vanish: a foldover) or a value that is not finite.
    pub fn new(lobes: u32, amplitude: f64, phase: f64) -> Result<Self, ParamError> {
        if lobes == 0 {
            return Err(ParamError::out_of_range("lobes", 0.0, "an integer >= 1"));
        }
        crate::error::finite("amplitude", amplitude)?;
        crate::error::finite("phase", phase)?;
        if amplitude.abs() >= 1.0 {
            return Err(ParamError::out_of_range("amplitude", amplitude, "-1 < amplitude < 1"));
        }
        let (s, c) = sin_cos(f64::from(lobes) * phase);
        Ok(Self { lobes: f64::from(lobes), amplitude, phase, inverted: false, power: lobes, turn: (c, s) })
    }

    /// (cos, sin) of k(φ − φ0) for the points of a block (at most [`BLOCK`]),
    /// from uᵏ e^{−ikφ0}; `false` in `ok` where the point takes the angle's
    /// path instead.
    #[inline(always)]
    fn cos_sin_block(&self, points: &[DVec3], c: &mut [f64], s: &mut [f64], ok: &mut [bool]) {
        let n = points.len();
        let (mut ur, mut ui) = ([0.0; BLOCK], [0.0; BLOCK]);
        let (mut pr, mut pi) = ([1.0; BLOCK], [0.0; BLOCK]);
        for (i, p) in points.iter().enumerate() {
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            ok[i] = (NEAR_AXIS..=FAR_FROM_AXIS).contains(&rho);
            let rho = if ok[i] { rho } else { 1.0 };
            (ur[i], ui[i]) = if ok[i] { (p.x / rho, p.y / rho) } else { (1.0, 0.0) };
        }
        let mut e = self.power;
        loop {
            if e & 1 == 1 {
                for i in 0..n {
                    (pr[i], pi[i]) = (pr[i] * ur[i] - pi[i] * ui[i], pr[i] * ui[i] + pi[i] * ur[i]);
                }
            }
            e >>= 1;
            if e == 0 {
                break;
            }
            for i in 0..n {
                (ur[i], ui[i]) = (ur[i] * ur[i] - ui[i] * ui[i], 2.0 * ur[i] * ui[i]);
            }
        }
        let (tc, ts) = self.turn;
        for i in 0..n {
            c[i] = pr[i] * tc + pi[i] * ts;
            s[i] = pi[i] * tc - pr[i] * ts;
        }
    }

    /// (cos, sin) of k(φ − φ0) at p, by the block's arithmetic where it
    /// applies, else from φ = atan2(y, x).
    #[inline]
    fn cos_sin(&self, p: DVec3) -> (f64, f64) {
        let (mut c, mut s, mut ok) = ([0.0], [0.0], [false]);
        self.cos_sin_block(&[p], &mut c, &mut s, &mut ok);
        if ok[0] {
            (c[0], s[0])
        } else {
            let (s, c) = sin_cos(self.lobes * (atan2(p.y, p.x) - self.phase));
            (c, s)
        }
    }

    /// The factor k(φ) and dk/dφ from (cos, sin) of k(φ − φ0): m and m′, or
    /// 1/m and −m′/m² for the inverse.
    #[inline(always)]
    fn factor(&self, (c, s): (f64, f64)) -> (f64, f64) {
        let m = 1.0 + self.amplitude * c;
        let dm = -self.amplitude * self.lobes * s;
        if self.inverted {
            (1.0 / m, -dm / (m * m))
        } else {
            (m, dm)
        }
    }
}

impl Deformation for Mold {
    fn apply(&self, p: DVec3) -> DVec3 {
        let (k, _) = self.factor(self.cos_sin(p));
        DVec3::new(k * p.x, k * p.y, p.z)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        crate::math::simd::dispatch(MoldChunk { mold: self, points });
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let rho2 = p.x * p.x + p.y * p.y;
        let (k, dk) = self.factor(self.cos_sin(p));
        if rho2 == 0.0 {
            return DMat3::from_diagonal(DVec3::new(k, k, 1.0));
        }
        let (kx, ky) = (-dk * p.y / rho2, dk * p.x / rho2);
        DMat3::from_cols(DVec3::new(k + p.x * kx, p.y * kx, 0.0), DVec3::new(p.x * ky, k + p.y * ky, 0.0), DVec3::Z)
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Self { inverted: !self.inverted, ..*self }))
    }
}

crate::math::simd::kernel!(
    /// The mold on a chunk, a block at a time, compiled for the CPU.
    MoldChunk<'a> { mold: &'a Mold, points: &'a mut [DVec3] } => {
        let (mut c, mut s, mut ok) = ([0.0; BLOCK], [0.0; BLOCK], [false; BLOCK]);
        for block in points.chunks_mut(BLOCK) {
            let n = block.len();
            mold.cos_sin_block(block, &mut c[..n], &mut s[..n], &mut ok[..n]);
            for (i, p) in block.iter_mut().enumerate() {
                let k = if ok[i] { mold.factor((c[i], s[i])).0 } else { mold.factor(mold.cos_sin(*p)).0 };
                *p = DVec3::new(k * p.x, k * p.y, p.z);
            }
        }
    }
);

/// Parameters of `kind = "mold"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MoldSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// Number of lobes k ≥ 1 of the shape function.
    pub lobes: u32,
    /// Amplitude a, with |a| < 1 (unitless).
    pub amplitude: f64,
    /// Phase φ0 of the first lobe, in degrees (default 0).
    #[serde(default)]
    pub phase_deg: f64,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl KindSpec for MoldSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let phase = finite("phase_deg", self.phase_deg)?.to_radians();
        placed(self.axis, self.placement.as_ref(), Box::new(Mold::new(self.lobes, self.amplitude, phase)?))
    }
    fn handles(&self) -> Vec<Handle> {
        axis_handles(self.axis, self.placement.as_ref(), [-1.2, 1.2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn properties(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0,
                      k in 1u32..8, a in -0.95f64..0.95, ph in -3.0f64..3.0) {
            // The central difference steps 10⁻⁶ (1 + |p|): its error grows as (k h / ρ)², so
            // ρ is kept well above the step (at ρ = 0.004 it was 1.6·10⁻⁶, past the tolerance).
            prop_assume!(x.hypot(y) > 0.05);
            let m = Mold::new(k, a, ph).unwrap();
            let p = DVec3::new(x, y, z);
            check_jacobian(&m, p, 1e-6).map_err(TestCaseError::fail)?;
            check_inverse(&m, p, 1e-12).map_err(TestCaseError::fail)?;
            check_normal(&m, p, DVec3::new(0.2, 0.9, -0.3), 1e-4).map_err(TestCaseError::fail)?;
            let q = m.apply(p);
            let turn = (q.y.atan2(q.x) - y.atan2(x)).abs();
            prop_assert!(turn < 1e-12 || (turn - std::f64::consts::TAU).abs() < 1e-12);
            let (mm, _) = m.factor(m.cos_sin(p));
            prop_assert!((m.jacobian(p).determinant() - mm * mm).abs() < 1e-9);
        }
    }

    /// The powers of u give cos k(φ − φ0) and sin k(φ − φ0) as atan2 and the
    /// sine do, to the rounding of k products.
    #[test]
    fn the_powers_of_the_direction_give_the_angles_cosine_and_sine() {
        for k in [1, 2, 3, 4, 7, 16, 33, 1000] {
            let m = Mold::new(k, 0.3, 0.7).unwrap();
            for p in cloud(500, DVec3::ZERO, 2.0) {
                let (c, s) = m.cos_sin(p);
                let angle = f64::from(k) * (p.y.atan2(p.x) - 0.7);
                let tol = 1e-15 * f64::from(k) * 8.0;
                assert!((c - angle.cos()).abs() < tol && (s - angle.sin()).abs() < tol, "k = {k} at {p:?}");
            }
        }
    }

    #[test]
    fn the_wide_kernel_gives_the_baselines_bits_and_one_points() {
        let mut points = cloud(4099, DVec3::ZERO, 1.5);
        // Points that take the angle's path: on the axis, next to it, far, not finite.
        points.extend([
            DVec3::new(0.0, 0.0, 0.3),
            DVec3::new(-0.0, 0.0, -1.0),
            DVec3::new(1e-200, -3e-201, 0.0),
            DVec3::new(2e200, 1e200, 1.0),
            DVec3::new(f64::INFINITY, 1.0, 0.0),
            DVec3::new(f64::NAN, 0.5, 0.5),
        ]);
        let inverted = Mold { inverted: true, ..Mold::new(7, -0.5, -2.0).unwrap() };
        for mold in [Mold::new(4, 0.35, 0.785).unwrap(), inverted] {
            crate::math::simd::check_same_bits(&mold, &points);
            let mut chunk = points.clone();
            mold.apply_chunk(&mut chunk);
            for (p, q) in points.iter().zip(&chunk) {
                let one = mold.apply(*p);
                assert_eq!(one.to_array().map(f64::to_bits), q.to_array().map(f64::to_bits), "at {p:?}");
            }
        }
        let mold = Mold::new(4, 0.35, 0.785).unwrap();
        // Where the angle's path is taken, the mold is as before: on the axis, the axis.
        assert_eq!(mold.apply(DVec3::new(0.0, 0.0, 0.3)), DVec3::new(0.0, 0.0, 0.3));
        let far = mold.apply(DVec3::new(2e200, 1e200, 1.0));
        assert!(far.is_finite() && (far.y / far.x - 0.5).abs() < 1e-15);
    }

    #[test]
    fn invalid_parameters_are_errors() {
        assert!(Mold::new(0, 0.2, 0.0).is_err());
        assert!(Mold::new(3, 1.0, 0.0).is_err());
        assert!(Mold::new(3, f64::NAN, 0.0).is_err());
    }
}
