//! Placement: a deformation written in its canonical frame, put anywhere by a
//! rigid transform (survey §2: "a mere change of coordinates allows the artist
//! to place the deformation anywhere in space").
//!
//! With the frame's rotation R and origin t, the placed map is
//! p ↦ R f(Rᵀ(p − t)) + t, its Jacobian R J Rᵀ, its support the box around the
//! placed local support, and its inverse the placed inverse.

use crate::error::{direction, finite, finite3};
use crate::math::rotation::{about_axis, is_rotation};
use crate::{Aabb, Deformation, ParamError, Stepped};
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// A rigid frame: rotation then translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    rotation: DMat3,
    origin: DVec3,
}

impl Default for Frame {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Frame {
    /// The world frame.
    pub const IDENTITY: Self = Self { rotation: DMat3::IDENTITY, origin: DVec3::ZERO };

    /// A frame from a rotation matrix and an origin.
    ///
    /// # Errors
    /// When `rotation` is not a rotation (to 1e-9) or a value is not finite.
    pub fn new(rotation: DMat3, origin: DVec3) -> Result<Self, ParamError> {
        if !origin.is_finite() {
            return Err(ParamError::invalid("translation", "must be finite"));
        }
        if !is_rotation(rotation, 1e-9) {
            return Err(ParamError::invalid("rotation", "must be orthonormal with determinant +1"));
        }
        Ok(Self { rotation, origin })
    }

    /// The frame whose e_z is the world axis `axis`, by a cyclic permutation.
    #[must_use]
    pub fn axis(axis: Axis) -> Self {
        let rotation = match axis {
            Axis::Z => DMat3::IDENTITY,
            // e_x -> e_y, e_y -> e_z, e_z -> e_x.
            Axis::X => DMat3::from_cols(DVec3::Y, DVec3::Z, DVec3::X),
            // e_x -> e_z, e_y -> e_x, e_z -> e_y.
            Axis::Y => DMat3::from_cols(DVec3::Z, DVec3::X, DVec3::Y),
        };
        Self { rotation, origin: DVec3::ZERO }
    }

    /// The rotation.
    #[must_use]
    pub fn rotation(&self) -> DMat3 {
        self.rotation
    }

    /// The origin.
    #[must_use]
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// `self ∘ inner`: first `inner`, then `self`.
    #[must_use]
    pub fn then(&self, inner: &Self) -> Self {
        Self { rotation: self.rotation * inner.rotation, origin: self.rotation * inner.origin + self.origin }
    }

    /// World coordinates of the local point `q`.
    #[inline]
    #[must_use]
    pub fn to_world(&self, q: DVec3) -> DVec3 {
        self.rotation * q + self.origin
    }

    /// Local coordinates of the world point `p`.
    #[inline]
    #[must_use]
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        self.rotation.transpose() * (p - self.origin)
    }

    /// Whether this is the world frame.
    #[must_use]
    pub fn is_identity(&self) -> bool {
        *self == Self::IDENTITY
    }
}

/// A coordinate axis, the e_z of a canonical frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// The x axis.
    X,
    /// The y axis.
    Y,
    /// The z axis (the survey's common axis of deformation).
    #[default]
    Z,
}

/// A placement as written in a recipe: the canonical frame is rotated by
/// `rotation_deg` about `rotation_axis` (through the origin), then translated by
/// `translation`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlacementParams {
    /// Where the canonical origin goes (default [0, 0, 0]).
    #[serde(default)]
    pub translation: [f64; 3],
    /// Axis of the rotation (default [0, 0, 1]).
    #[serde(default = "default_rotation_axis")]
    pub rotation_axis: [f64; 3],
    /// Angle of the rotation in degrees (default 0).
    #[serde(default)]
    pub rotation_deg: f64,
}

fn default_rotation_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl TryFrom<&PlacementParams> for Frame {
    type Error = ParamError;
    fn try_from(p: &PlacementParams) -> Result<Self, ParamError> {
        let origin = finite3("translation", p.translation)?;
        let angle = finite("rotation_deg", p.rotation_deg)?.to_radians();
        let axis = direction("rotation_axis", p.rotation_axis)?;
        Ok(Self { rotation: about_axis(axis, angle), origin })
    }
}

/// A deformation moved from its canonical frame into `frame`.
#[derive(Debug)]
pub struct Placed<D: ?Sized> {
    frame: Frame,
    inner: D,
}

impl<D: Deformation> Placed<D> {
    /// `inner`, written in local coordinates, placed in `frame`.
    pub fn new(frame: Frame, inner: D) -> Self {
        Self { frame, inner }
    }
}

impl<D: ?Sized> Placed<D> {
    /// The frame.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }
    /// The canonical deformation.
    pub fn inner(&self) -> &D {
        &self.inner
    }
}

/// Puts `inner` in `frame`, or returns it as it is when the frame is the world's.
#[must_use]
pub fn place(frame: Frame, inner: Box<dyn Deformation>) -> Box<dyn Deformation> {
    if frame.is_identity() {
        inner
    } else {
        Box::new(Placed { frame, inner })
    }
}

impl<D: Deformation + ?Sized> Deformation for Placed<D> {
    #[inline]
    fn apply(&self, p: DVec3) -> DVec3 {
        self.frame.to_world(self.inner.apply(self.frame.to_local(p)))
    }

    fn jacobian(&self, p: DVec3) -> DMat3 {
        let r = self.frame.rotation;
        r * self.inner.jacobian(self.frame.to_local(p)) * r.transpose()
    }

    fn support(&self) -> Option<Aabb> {
        self.inner.support().map(|b| b.transformed(self.frame.rotation, self.frame.origin))
    }

    fn inverse(&self) -> Option<Box<dyn Deformation>> {
        Some(Box::new(Placed { frame: self.frame, inner: self.inner.inverse()? }))
    }

    /// Only unplaced: a frame would turn each parameter's motion.
    fn as_linear(&self) -> Option<&dyn crate::Linear> {
        if self.frame.is_identity() {
            self.inner.as_linear()
        } else {
            None
        }
    }

    fn as_stepped(&self) -> Option<&dyn Stepped> {
        // The steps of a placed stepped deformation are placed too; expose them
        // only where the frame is trivial, else treat the whole as one step.
        if self.frame.is_identity() {
            self.inner.as_stepped()
        } else {
            None
        }
    }

    fn substeps(&self, region: &Aabb, length: f64) -> Option<(usize, Box<dyn Deformation>)> {
        // The region in the canonical frame: the box of the box's corners carried there.
        let local = Aabb::from_points(region.corners().into_iter().map(|c| self.frame.to_local(c)))?;
        let (s, g) = self.inner.substeps(&local, length)?;
        Some((s, Box::new(Placed { frame: self.frame, inner: g })))
    }

    fn apply_with_normal(&self, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
        let r = self.frame.rotation;
        let (q, m) = self.inner.apply_with_normal(self.frame.to_local(p), r.transpose() * n);
        (self.frame.to_world(q), r * m)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        let rt = self.frame.rotation.transpose();
        for p in points.iter_mut() {
            *p = rt * (*p - self.frame.origin);
        }
        self.inner.apply_chunk(points);
        for p in points.iter_mut() {
            *p = self.frame.to_world(*p);
        }
    }
}

/// The frame of a recipe's `axis` and optional `placement`: world from canonical.
///
/// # Errors
/// An invalid placement, named `placement.…`.
pub(crate) fn frame_of(axis: Axis, placement: Option<&PlacementParams>) -> Result<Frame, ParamError> {
    let world = match placement {
        Some(p) => Frame::try_from(p).map_err(|e| e.at("placement"))?,
        None => Frame::IDENTITY,
    };
    Ok(world.then(&Frame::axis(axis)))
}

/// `inner`, written in its canonical frame, placed by a recipe's `axis` and `placement`.
///
/// # Errors
/// An invalid placement, named `placement.…`.
pub(crate) fn placed(
    axis: Axis,
    placement: Option<&PlacementParams>,
    inner: Box<dyn Deformation>,
) -> Result<Box<dyn Deformation>, ParamError> {
    Ok(place(frame_of(axis, placement)?, inner))
}

/// Handles written in the canonical frame, carried to the world by the
/// recipe's `axis` and `placement` (an invalid placement draws them unplaced).
pub(crate) fn placed_handles(
    axis: Axis,
    placement: Option<&PlacementParams>,
    handles: Vec<crate::handle::Handle>,
) -> Vec<crate::handle::Handle> {
    let f = frame_of(axis, placement).unwrap_or(Frame::IDENTITY);
    if f.is_identity() {
        return handles;
    }
    handles.iter().map(|h| h.map(|p| f.to_world(p))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::point::twist::Twist;
    use crate::testing::check_jacobian;

    #[test]
    fn axis_frames_are_rotations_mapping_z_to_the_axis() {
        assert!(is_rotation(Frame::axis(Axis::X).rotation(), 1e-15));
        assert!(is_rotation(Frame::axis(Axis::Y).rotation(), 1e-15));
        assert_eq!(Frame::axis(Axis::X).rotation() * DVec3::Z, DVec3::X);
        assert_eq!(Frame::axis(Axis::Y).rotation() * DVec3::Z, DVec3::Y);
    }

    #[test]
    fn placed_twist_turns_about_the_placed_axis() {
        let frame = Frame::try_from(&PlacementParams {
            translation: [1.0, 2.0, 3.0],
            rotation_axis: [1.0, 0.0, 0.0],
            rotation_deg: 90.0,
        })
        .unwrap();
        let d = Placed::new(frame, Twist::new(0.0, 1.0, 1.0, Default::default()).unwrap());
        // The placed axis is the line through (1,2,3) along R e_z = -e_y.
        let axis = frame.rotation() * DVec3::Z;
        assert!((axis + DVec3::Y).length() < 1e-12);
        for p in [DVec3::new(1.0, 2.0, 3.0), DVec3::new(1.0, 1.5, 3.0)] {
            assert!((d.apply(p) - p).length() < 1e-12, "points of the axis stay");
        }
        for p in [DVec3::new(0.3, 1.1, 2.4), DVec3::new(1.7, 1.6, 3.2)] {
            check_jacobian(&d, p, 1e-6).unwrap();
        }
    }
}
