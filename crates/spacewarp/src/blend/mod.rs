//! Blendable controls (survey §2.5): handles placed anywhere and blended freely.
//! So far: direct manipulation of FFD (§2.5.1), scodef (§2.5.2), DFFD (§2.5.3), IFFD (§2.5.4), sweepers (§2.5.6) and
//! swirling-sweepers (§2.5.7), wires (§2.5.5).

pub mod dffd;
pub mod dmffd;
pub mod iffd;
pub mod scodef;
pub mod spec;
pub mod sweeper;
pub mod sweepers;
pub use crate::math::swirl;
pub mod repair;
pub mod swirling_sweeper;
pub mod wires;
