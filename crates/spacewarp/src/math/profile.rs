//! Profile functions of one coordinate: monotonic in an interval, constant outside.
//!
//! Barr's r(z) and θ(z) (survey §2.1.1) and Blanc's shape functions (§2.1.2)
//! are of this form: v(z) = v0 + (v1 − v0)·s(t), t = clamp((z − z0)/(z1 − z0), 0, 1),
//! with s linear (the default) or the C¹ smoothstep 3t² − 2t³.

use serde::{Deserialize, Serialize};

/// The shape of a profile's transition.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
#[schemars(rename = "Shape")]
pub enum ProfileShape {
    /// s(t) = t: continuous, with a kink at the interval's ends.
    #[default]
    Linear,
    /// s(t) = 3t² − 2t³: C¹, flat at the ends.
    Smooth,
}

/// A validated profile v(z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    z0: f64,
    inv_len: f64,
    v0: f64,
    dv: f64,
    shape: ProfileShape,
}

impl Profile {
    /// v0 below `z0`, v1 above `z1`, monotonic between. Requires finite values and z0 < z1.
    #[must_use]
    pub fn new(z0: f64, z1: f64, v0: f64, v1: f64, shape: ProfileShape) -> Self {
        Self { z0, inv_len: 1.0 / (z1 - z0), v0, dv: v1 - v0, shape }
    }

    /// v(z).
    #[inline(always)]
    #[must_use]
    pub fn value(&self, z: f64) -> f64 {
        let t = ((z - self.z0) * self.inv_len).clamp(0.0, 1.0);
        let s = match self.shape {
            ProfileShape::Linear => t,
            ProfileShape::Smooth => t * t * (3.0 - 2.0 * t),
        };
        self.v0 + self.dv * s
    }

    /// dv/dz (one-sided values at the interval's ends are those of the inside).
    #[inline]
    #[must_use]
    pub fn derivative(&self, z: f64) -> f64 {
        let t = (z - self.z0) * self.inv_len;
        if !(0.0..=1.0).contains(&t) {
            return 0.0;
        }
        let ds = match self.shape {
            ProfileShape::Linear => 1.0,
            ProfileShape::Smooth => 6.0 * t * (1.0 - t),
        };
        self.dv * ds * self.inv_len
    }

    /// The value below the interval.
    #[must_use]
    pub fn start(&self) -> f64 {
        self.v0
    }

    /// The value above the interval.
    #[must_use]
    pub fn end(&self) -> f64 {
        self.v0 + self.dv
    }

    /// The same profile with values v ↦ a·v.
    #[must_use]
    pub fn scaled(&self, a: f64) -> Self {
        Self { v0: a * self.v0, dv: a * self.dv, ..*self }
    }

    /// Whether the transition is linear.
    #[must_use]
    pub fn is_linear(&self) -> bool {
        self.shape == ProfileShape::Linear
    }

    /// (z0, 1/(z1 − z0), v0, v1 − v0): the coefficients of a linear profile.
    #[must_use]
    pub fn coefficients(&self) -> (f64, f64, f64, f64) {
        (self.z0, self.inv_len, self.v0, self.dv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_outside_and_monotonic_inside() {
        for shape in [ProfileShape::Linear, ProfileShape::Smooth] {
            let p = Profile::new(-1.0, 2.0, 3.0, 5.0, shape);
            assert_eq!(p.value(-10.0), 3.0);
            assert_eq!(p.value(10.0), 5.0);
            assert_eq!(p.derivative(10.0), 0.0);
            let mut last = p.value(-1.0);
            for i in 1..=30 {
                let v = p.value(-1.0 + f64::from(i) * 0.1);
                assert!(v >= last);
                last = v;
            }
            for z in [-0.5, 0.3, 1.7] {
                let h = 1e-6;
                let fd = (p.value(z + h) - p.value(z - h)) / (2.0 * h);
                assert!((p.derivative(z) - fd).abs() < 1e-7);
            }
        }
    }
}
