//! Curves that control deformations (survey §2.2): Chang–Rockwood's
//! generalized de Casteljau, axial deformation, blendeforming and the
//! skeleton-driven lattice. The curves themselves ([`Curve`], [`CurveKind`])
//! are written in the shared core (`math/curve.rs`), below every family,
//! since wires and blending use them too.

pub(crate) mod axial;
pub(crate) mod blendeform;
pub(crate) mod chang_rockwood;
pub(crate) mod skeleton;

pub use crate::math::curve::{Curve, CurveKind};
pub use axial::{minimal_rotation, Axial, AxialSpec, FrameMethod, FrameMethodName};
pub use blendeform::{
    Amplitude, BlendCurveSpec, BlendProfileName, Blendeform, BlendeformSpec, HeightPoint, Profile, Streamlines,
    StreamlinesName,
};
pub use chang_rockwood::{
    ChangRockwood, ChangRockwoodSpec, KnotFrame, KnotFrameSpec, Recursion, RecursionName, MAX_KNOTS,
};
pub use skeleton::{
    Animation, Bone, BoneSpec, KeyPoseSpec, Material, SkeletonDrivenSpec, SkeletonFrames, SkeletonLattice,
    MAX_KEPT_POSITIONS, MAX_NODES, MAX_NODE_SUBSTEPS,
};
