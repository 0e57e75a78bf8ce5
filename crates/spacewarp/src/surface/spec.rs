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
