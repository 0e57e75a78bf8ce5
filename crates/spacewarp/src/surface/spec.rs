//! Recipe kinds of the surface controls (survey §2.3, and Crespin's axial
//! deformation along a surface, §2.2.2): their parameters as written in
//! recipes, their conversion into the techniques, and their handles.

use crate::error::finite3;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::{Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

fn default_one() -> f64 {
    1.0
}

fn default_exponent() -> f64 {
    4.0
}

/// Parameters of `kind = "soffd"` (survey §2.3.1, eq. 20–21; Singh and Kokkevis).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SoffdSpec {
    /// The reference surface's vertices: a coarse version of the shape.
    pub vertices: Vec<[f64; 3]>,
    /// Its triangles, as vertex indices.
    pub faces: Vec<[u32; 3]>,
    /// The driver surface's vertices (the same topology), posed.
    pub driver: Vec<[f64; 3]>,
    /// The exponent l of the weights 1/(1 + (d/radius)^l) (> 0, default 4).
    #[serde(default = "default_exponent")]
    pub exponent: f64,
    /// The length the distances are measured in (> 0; default 1, eq. 20 as printed): about a patch's size for local control.
    #[serde(default = "default_one")]
    pub radius: f64,
}

impl SoffdSpec {
    /// The SOFFD posed at the driver.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::surface::soffd::Soffd, ParamError> {
        use crate::surface::soffd::{ControlSurface, Soffd};
        let v = self.vertices.iter().map(|p| DVec3::from_array(*p)).collect();
        let reference = ControlSurface::new(v, self.faces.clone())?;
        let driver = self
            .driver
            .iter()
            .enumerate()
            .map(|(i, p)| finite3(&format!("driver[{i}]"), *p))
            .collect::<Result<Vec<_>, _>>()?;
        Soffd::new(reference, self.exponent, self.radius)?.with_driver(driver)
    }
}

/// Parameters of `kind = "surface_axial"` (survey §2.2.2, Crespin's extension of axial deformation to surfaces).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SurfaceAxialSpec {
    /// The reference surface's vertices.
    pub vertices: Vec<[f64; 3]>,
    /// Its triangles.
    pub faces: Vec<[u32; 3]>,
    /// Where its vertices go (same count).
    pub deformed: Vec<[f64; 3]>,
    /// A radius of influence around the reference surface, with a smooth falloff (default: all space follows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
}

impl SurfaceAxialSpec {
    /// The deformation.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::surface::axial_surface::SurfaceAxial, ParamError> {
        use crate::surface::soffd::ControlSurface;
        let v = self.vertices.iter().map(|p| DVec3::from_array(*p)).collect();
        let reference = ControlSurface::new(v, self.faces.clone())?;
        let d = self.deformed.iter().map(|p| DVec3::from_array(*p)).collect();
        crate::surface::axial_surface::SurfaceAxial::new(reference, d, self.radius)
    }
}

/// A surface given by recipe rows, as a handle's mesh.
fn mesh(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Shape {
    Shape::Mesh { vertices: vertices.iter().map(|v| DVec3::from_array(*v)).collect(), faces: faces.to_vec() }
}

impl KindSpec for SoffdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        vec![
            Handle::new(Role::Reference, mesh(&self.vertices, &self.faces), "vertices"),
            Handle::new(Role::Deformed, mesh(&self.driver, &self.faces), "driver"),
        ]
    }
}

impl KindSpec for SurfaceAxialSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        vec![
            Handle::new(Role::Reference, mesh(&self.vertices, &self.faces), "vertices"),
            Handle::new(Role::Deformed, mesh(&self.deformed, &self.faces), "deformed"),
        ]
    }
}

fn default_lambda() -> f64 {
    crate::surface::TAUBIN_LAMBDA
}

fn default_mu() -> f64 {
    crate::surface::TAUBIN_MU
}

fn default_iterations() -> u32 {
    1
}

/// Parameters of `kind = "smooth"`: Taubin's λ|μ smoothing of a surface
/// within dabs, one after the other (beyond the survey; the modeler's
/// smoothing brush writes one entry a stroke).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SmoothSpec {
    /// The balls to smooth in, in order: `{ center, radius, strength = 1, hardness = 0.5 }`.
    pub dabs: Vec<crate::mask::DabSpec>,
    /// λ of the shrinking pass, in (0, 1] (default 0.5).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// μ of the growing pass, in [−1, 0] (default −0.53; 0 is plain Laplacian smoothing).
    #[serde(default = "default_mu")]
    pub mu: f64,
    /// λ|μ pairs per dab, 1 to 100 (default 1).
    #[serde(default = "default_iterations")]
    pub iterations: u32,
    /// Where not to smooth: a mask's operations (as `compose`'s `mask`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mask: Vec<crate::mask::MaskOpSpec>,
}

impl SmoothSpec {
    /// The smoothing.
    ///
    /// # Errors
    /// A dab, a mask operation or a parameter out of range, named.
    pub fn technique(&self) -> Result<crate::surface::Smooth, ParamError> {
        let dabs = self
            .dabs
            .iter()
            .enumerate()
            .map(|(i, d)| crate::mask::dab_of(d).map_err(|e| e.at(&format!("dabs[{i}]"))))
            .collect::<Result<Vec<_>, _>>()?;
        let mask = crate::mask::mask_of(&self.mask)?;
        crate::surface::Smooth::new(dabs, self.lambda, self.mu, self.iterations, mask)
    }
}

impl KindSpec for SmoothSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Err(crate::kind::not_space("smooth"))
    }
    fn handles(&self) -> Vec<Handle> {
        let dab = |(i, d): (usize, &crate::mask::DabSpec)| {
            Handle::new(
                Role::Reference,
                Shape::Ball { center: DVec3::from_array(d.center), radius: d.radius },
                format!("dabs[{i}]"),
            )
        };
        let mut h: Vec<Handle> = self.dabs.iter().enumerate().map(dab).collect();
        h.extend(crate::mask::handles(&self.mask));
        h
    }
    fn is_surface(&self) -> bool {
        true
    }
    fn surface(&self) -> Option<Result<Box<dyn crate::SurfaceDeformation>, ParamError>> {
        Some(self.technique().map(|s| Box::new(s) as Box<dyn crate::SurfaceDeformation>))
    }
}
