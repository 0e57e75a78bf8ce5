//! Inverse distance weighting of control points (Shepard 1968; the scattered
//! interpolation beside DFFD's Sibson coordinates, survey §2.5.3; PyGeM's
//! `IDW`).
//!
//! Control points X_i move by v_i = Y_i − X_i, and space follows their weighted
//! mean,
//!
//! f(x) = x + Σ_i w_i(x) v_i / Σ_i w_i(x),
//!
//! where x = X_i gives Y_i exactly. Two weights are offered:
//! * [`IdwWeights::Shepard`], Shepard's w_i = ‖x − X_i‖^(−p), which is what
//!   PyGeM's documentation states;
//! * [`IdwWeights::Minkowski`], w_i = 1 / ‖x − X_i‖_p, the reciprocal of the
//!   Minkowski p-norm distance, which is what PyGeM's code computes (checked on
//!   its outputs in `../shared/peers/pygem/`).
//!
//! The Jacobian is analytic: J = I + Σ v_i ∇w_iᵀ / W − d ∇Wᵀ / W with d the
//! displacement and W = Σ w_i. f has no support (every point moves towards the
//! weighted mean) and no closed-form inverse.

use crate::blend::rbf::{control_point_handles, moved_points};
use crate::error::points;
use crate::handle::Handle;
use crate::kind::KindSpec;
use crate::math::outer;
use crate::math::real::powf;
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most control points an IDW takes (its cost per point is linear in them).
pub const MAX_IDW_POINTS: usize = 100_000;

/// Which inverse distance the weights are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IdwWeights {
    /// Shepard's ‖x − X_i‖₂^(−p) (PyGeM's documented form).
    #[default]
    Shepard,
    /// 1 / ‖x − X_i‖_p, the Minkowski p-norm (PyGeM's computed form).
    Minkowski,
}

/// A validated inverse distance weighting.
#[derive(Clone, Debug, PartialEq)]
pub struct Idw {
    centers: Vec<DVec3>,
    moves: Vec<DVec3>,
    power: f64,
    weights: IdwWeights,
}

impl Idw {
    /// The IDW moving `original[i]` to `deformed[i]` with the power p.
    ///
    /// # Errors
    /// No control point, lists of different lengths, a value that is not finite,
    /// a power ≤ 0 (or < 1 for the Minkowski form, which is no norm below 1),
    /// or too many points.
    pub fn new(original: &[DVec3], deformed: &[DVec3], power: f64, weights: IdwWeights) -> Result<Self, ParamError> {
        crate::blend::rbf::check_pairs(original, deformed, MAX_IDW_POINTS, "the cost per point is linear in them")?;
        crate::error::positive("power", power)?;
        if weights == IdwWeights::Minkowski && power < 1.0 {
            return Err(ParamError::out_of_range("power", power, "≥ 1 for the Minkowski weights (a p-norm)"));
        }
        if power > 64.0 {
            return Err(ParamError::out_of_range("power", power, "at most 64 (higher powers overflow)"));
        }
        let moves = original.iter().zip(deformed).map(|(x, y)| *y - *x).collect();
        Ok(Self { centers: original.to_vec(), moves, power, weights })
    }

    /// w(u) and ∇w(u) for u = x − X_i ≠ 0.
    #[inline]
    fn weight(&self, u: DVec3) -> (f64, DVec3) {
        let p = self.power;
        match self.weights {
            IdwWeights::Shepard => {
                let d2 = u.length_squared();
                let w = powf(d2, -0.5 * p);
                (w, u * (-p * w / d2))
            }
            IdwWeights::Minkowski => {
                let a = u.abs();
                let s = powf(a.x, p) + powf(a.y, p) + powf(a.z, p);
                let norm = powf(s, 1.0 / p);
                // ∂‖u‖_p/∂u_c = sign(u_c) |u_c|^(p−1) / ‖u‖_p^(p−1).
                let g = DVec3::new(
                    u.x.signum() * powf(a.x, p - 1.0),
                    u.y.signum() * powf(a.y, p - 1.0),
                    u.z.signum() * powf(a.z, p - 1.0),
                ) / powf(norm, p - 1.0);
                (1.0 / norm, -g / (norm * norm))
            }
        }
    }

    /// The index of the control point at x, if x is one.
    fn at_center(&self, p: DVec3) -> Option<usize> {
        self.centers.iter().position(|c| *c == p)
    }
}

/// Linear in the deformed control points Y_i (equally, in their moves v_i):
/// f(x) = x + Σ λ_i(x) v_i with λ_i = w_i / Σ w, and λ = 1 for the one centre
/// that x is.
impl crate::Linear for Idw {
    fn parameter_count(&self) -> usize {
        self.centers.len()
    }

    fn weights(&self, x: DVec3, out: &mut Vec<(u32, f64)>) {
        if let Some(i) = self.at_center(x) {
            out.push((i as u32, 1.0));
            return;
        }
        let start = out.len();
        let mut total = 0.0;
        for (i, c) in self.centers.iter().enumerate() {
            let w = self.weight(x - *c).0;
            total += w;
            out.push((i as u32, w));
        }
        for e in &mut out[start..] {
            e.1 /= total;
        }
    }
}

impl Deformation for Idw {
    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        Some(self)
    }

    fn apply(&self, p: DVec3) -> DVec3 {
        if let Some(i) = self.at_center(p) {
            return p + self.moves[i];
        }
        let mut sum = DVec3::ZERO;
        let mut total = 0.0;
        for (c, v) in self.centers.iter().zip(&self.moves) {
            let w = self.weight(p - *c).0;
            total += w;
            sum += w * *v;
        }
        p + sum / total
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        if self.at_center(p).is_some() {
            // Every weight but one vanishes to first order there (p > 1) or
            // the map is not differentiable (p ≤ 1): the identity's slope.
            return DMat3::IDENTITY;
        }
        let mut sum = DVec3::ZERO;
        let mut total = 0.0;
        let mut grad_total = DVec3::ZERO;
        let mut sum_j = DMat3::ZERO;
        for (c, v) in self.centers.iter().zip(&self.moves) {
            let (w, g) = self.weight(p - *c);
            total += w;
            grad_total += g;
            sum += w * *v;
            sum_j += outer(*v, g);
        }
        let d = sum / total;
        DMat3::IDENTITY + (sum_j - outer(d, grad_total)) * (1.0 / total)
    }
}

/// Which inverse distance an IDW weighs by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum IdwWeightsName {
    /// Shepard's ‖x − X_i‖^(−power), as PyGeM documents it.
    #[default]
    Shepard,
    /// 1 / ‖x − X_i‖_power, the Minkowski distance, as PyGeM computes it.
    Minkowski,
}

fn default_idw_power() -> f64 {
    2.0
}

/// Parameters of `kind = "idw"`: Shepard's inverse distance weighting of
/// control points' motions (PyGeM's `IDW`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct IdwSpec {
    /// The control points X_i before the deformation.
    pub original: Vec<[f64; 3]>,
    /// Where they go, Y_i (absolute positions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deformed: Option<Vec<[f64; 3]>>,
    /// Or their displacements Y_i − X_i.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacements: Option<Vec<[f64; 3]>>,
    /// The power p (> 0, ≥ 1 for "minkowski"; default 2).
    #[serde(default = "default_idw_power")]
    pub power: f64,
    /// "shepard" (default) or "minkowski" (PyGeM's computed weights).
    #[serde(default)]
    pub weights: IdwWeightsName,
}

impl IdwSpec {
    /// The validated IDW.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<Idw, ParamError> {
        let x = points("original", &self.original)?;
        let y = moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref())?;
        let w = match self.weights {
            IdwWeightsName::Shepard => IdwWeights::Shepard,
            IdwWeightsName::Minkowski => IdwWeights::Minkowski,
        };
        Idw::new(&x, &y, self.power, w)
    }
}

impl KindSpec for IdwSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let x: Vec<DVec3> = self.original.iter().map(|p| DVec3::from_array(*p)).collect();
        control_point_handles(&self.original, moved_points(&x, self.deformed.as_deref(), self.displacements.as_deref()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::check_jacobian;

    fn cloud() -> (Vec<DVec3>, Vec<DVec3>) {
        let x: Vec<DVec3> =
            (0..9).map(f64::from).map(|t| DVec3::new((t * 1.1).sin(), (t * 0.9).cos(), (t * 1.7).sin())).collect();
        let y = x.iter().map(|p| *p + DVec3::new(0.1, -0.2 * p.x, 0.05 * p.y)).collect();
        (x, y)
    }

    #[test]
    fn interpolates_and_jacobian_matches_finite_differences() {
        let (x, y) = cloud();
        for weights in [IdwWeights::Shepard, IdwWeights::Minkowski] {
            for power in [1.0, 2.0, 3.0] {
                let f = Idw::new(&x, &y, power, weights).unwrap();
                for (a, b) in x.iter().zip(&y) {
                    assert_eq!(f.apply(*a), *a + (*b - *a));
                }
                // Away from the planes u_c = 0, where the 1-norm has a kink.
                for p in [DVec3::new(0.2, 0.1, -0.3), DVec3::new(-0.6, 0.4, 0.5), DVec3::new(1.5, 1.1, 0.2)] {
                    check_jacobian(&f, p, 1e-6).unwrap();
                }
            }
        }
    }

    #[test]
    fn shepard_of_power_one_is_minkowski_of_power_two() {
        // Shepard with p = 1 and Minkowski with p = 2 both weigh by 1/‖u‖₂.
        let (x, y) = cloud();
        let a = Idw::new(&x, &y, 1.0, IdwWeights::Shepard).unwrap();
        let b = Idw::new(&x, &y, 2.0, IdwWeights::Minkowski).unwrap();
        let p = DVec3::new(0.3, -0.4, 0.25);
        assert!((a.apply(p) - b.apply(p)).length() < 1e-14);
    }

    #[test]
    fn a_common_motion_is_reproduced_everywhere() {
        // The weights are a partition of unity: equal moves give a translation.
        let (x, _) = cloud();
        let t = DVec3::new(0.3, 0.1, -0.2);
        let y: Vec<DVec3> = x.iter().map(|p| *p + t).collect();
        let f = Idw::new(&x, &y, 2.0, IdwWeights::Shepard).unwrap();
        let p = DVec3::new(4.0, -2.0, 1.0);
        assert!((f.apply(p) - (p + t)).length() < 1e-14);
    }

    #[test]
    fn bad_input_is_refused_with_its_field() {
        let (x, y) = cloud();
        assert_eq!(Idw::new(&x, &y, 0.0, IdwWeights::Shepard).unwrap_err().field(), "power");
        assert_eq!(Idw::new(&x, &y, 0.5, IdwWeights::Minkowski).unwrap_err().field(), "power");
        assert_eq!(Idw::new(&x, &y[1..], 2.0, IdwWeights::Shepard).unwrap_err().field(), "deformed");
        let mut bad = x.clone();
        bad[2].z = f64::INFINITY;
        assert_eq!(Idw::new(&bad, &y, 2.0, IdwWeights::Shepard).unwrap_err().field(), "original[2][2]");
    }
}
