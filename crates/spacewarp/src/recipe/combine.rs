//! The two kinds that combine others: `blend` (eq. 3) and `compose` (eq. 1),
//! with the weights of a blend.

use super::Spec;
use crate::combine::{Blend, Compose, ConstantWeight, RadialWeight, WeightField};
use crate::error::{finite, finite3, positive};
use crate::handle::Handle;
use crate::kind::{Files, KindSpec};
use crate::math::falloff::Falloff;
use crate::{Deformation, ParamError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A falloff's name in a recipe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FalloffName {
    /// cos²(πx/2), eq. 12.
    #[default]
    Cos2,
    /// (1 − x²)^exponent, eq. 7–9.
    Poly,
    /// 1 − 10x³ + 15x⁴ − 6x⁵, eq. 46.
    Smooth,
    /// 1/(1 + x^exponent), eq. 20.
    InversePower,
}

/// A weight of a blend: a number, or a radial field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum WeightSpec {
    /// A constant weight.
    Constant(f64),
    /// falloff(‖p − center‖ / radius).
    Radial(RadialWeightSpec),
}

/// A radial weight field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RadialWeightSpec {
    /// Centre of the field.
    pub center: [f64; 3],
    /// Radius: the falloff's unit of distance (> 0).
    pub radius: f64,
    /// "cos2" (default), "poly", "smooth" or "inverse_power".
    #[serde(default)]
    pub falloff: FalloffName,
    /// Exponent of "poly" (default 2) and "inverse_power" (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exponent: Option<f64>,
}

/// Parameters of `kind = "blend"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BlendSpec {
    /// The deformations to blend.
    pub children: Vec<Spec>,
    /// One weight per child.
    pub weights: Vec<WeightSpec>,
    /// Divide the weights by their sum at every point, a partition of unity (default false).
    #[serde(default)]
    pub normalize: bool,
}

impl KindSpec for BlendSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        if self.children.len() != self.weights.len() {
            return Err(ParamError::invalid(
                "weights",
                format!("give one weight per child: {} children, {} weights", self.children.len(), self.weights.len()),
            ));
        }
        if self.children.is_empty() {
            return Err(ParamError::invalid("children", "give at least one child"));
        }
        let mut children = Vec::with_capacity(self.children.len());
        for (i, (c, w)) in self.children.iter().zip(&self.weights).enumerate() {
            let f = c.build().map_err(|e| e.at(&format!("children[{i}]")))?;
            let w = weight(w).map_err(|e| e.at(&format!("weights[{i}]")))?;
            children.push((f, w));
        }
        Ok(Box::new(Blend::new(children, self.normalize)))
    }
    fn handles(&self) -> Vec<Handle> {
        self.children.iter().flat_map(Spec::handles).collect()
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.children.iter_mut().try_for_each(|c| c.load_files(files))
    }
}

/// Parameters of `kind = "compose"`: one entry made of several (eq. 1), as
/// the modeler writes a gesture (one child per frame of the drag).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ComposeSpec {
    /// A name for people (the modeler writes the gesture's tool); ignored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The space deformations, first to last (at least one).
    pub children: Vec<Spec>,
    /// L_max of the adaptive surface (§3.2) while this entry runs, in place
    /// of the `[adaptive]` table's (L_min scaled with it): the detail of
    /// one gesture. Without the adaptive surface it is not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_max: Option<f64>,
    /// Where the children may not move space: a mask's operations, in the
    /// order painted (`{ op = "paint", center, radius, strength = 1,
    /// hardness = 0.5 }`, `{ op = "erase", … }`, `{ op = "invert" }`). Each
    /// step f_k becomes p + (1 − m(p))(f_k(p) − p) ([`crate::mask`]): where
    /// the mask is 1 space stays, bit for bit. The modeler writes the mask
    /// its mask brush painted into every gesture made under it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mask: Vec<crate::mask::MaskOpSpec>,
}

impl KindSpec for ComposeSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        if self.children.is_empty() {
            return Err(ParamError::invalid("children", "give at least one child"));
        }
        if let Some(e) = self.edge_max {
            positive("edge_max", e)?;
        }
        let mut parts = Vec::with_capacity(self.children.len());
        for (i, c) in self.children.iter().enumerate() {
            if c.is_surface() {
                return Err(ParamError::invalid(
                    &format!("children[{i}]"),
                    format!("`{}` moves a surface's vertices, not space; put it beside the compose entry", c.kind()),
                ));
            }
            parts.push(c.build().map_err(|e| e.at(&format!("children[{i}]")))?);
        }
        let mask = crate::mask::mask_of(&self.mask)?;
        if mask.is_empty() {
            return Ok(Box::new(Compose::new(parts)));
        }
        Ok(Box::new(crate::mask::masked(Box::new(Compose::new(parts)), mask)))
    }
    fn handles(&self) -> Vec<Handle> {
        let mut h: Vec<Handle> = self.children.iter().flat_map(Spec::handles).collect();
        h.extend(crate::mask::handles(&self.mask));
        h
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        self.children.iter_mut().try_for_each(|c| c.load_files(files))
    }
}

#[cfg(test)]
mod compose_tests {
    use super::*;
    use crate::recipe::Recipe;
    use glam::DVec3;

    /// A compose entry is eq. 1: its children applied in order, as if they
    /// were entries of their own; and its steps are the children's, so the
    /// adaptive surface splits between them.
    #[test]
    fn an_entry_uses_the_kinds_it_holds_at_any_depth() {
        let r = Recipe::from_toml(
            "[[deform]]\nkind = \"compose\"\n[[deform.children]]\nkind = \"blend\"\nweights = [1.0, 0.5]\n\
             [[deform.children.children]]\nkind = \"twist\"\nangle_deg = 10.0\n\
             [[deform.children.children]]\nkind = \"bend\"\nangle_deg = 10.0\n",
        )
        .unwrap();
        let e = &r.deform[0];
        assert!(e.uses("compose") && e.uses("blend") && e.uses("twist") && e.uses("bend"));
        assert!(!e.uses("taper") && !e.uses(""));
    }

    #[test]
    fn compose_is_its_children_in_order() {
        let text = |wrap: bool| {
            let twist = r#"{ kind = "twist", range = [-1.0, 1.0], angle_deg = 40.0 }"#;
            let bend = r#"{ kind = "bend", range = [0.0, 1.0], angle_deg = 30.0 }"#;
            if wrap {
                format!("[[deform]]\nkind = \"compose\"\nchildren = [{twist}, {bend}]\n")
            } else {
                format!("deform = [{twist}, {bend}]\n")
            }
        };
        let one = Recipe::from_toml(&text(true)).unwrap().build().unwrap();
        let two = Recipe::from_toml(&text(false)).unwrap().build().unwrap();
        for p in [DVec3::new(0.3, -0.2, 0.7), DVec3::new(-0.5, 0.4, -0.1)] {
            assert_eq!(one.apply(p), two.apply(p));
        }
        let f = &one.parts()[0];
        assert_eq!(f.as_stepped().map(crate::Stepped::step_count), Some(2));
        let empty = Recipe::from_toml("[[deform]]\nkind = \"compose\"\nchildren = []\n").unwrap();
        assert!(empty.build().unwrap_err().to_string().contains("deform[0].children"));
        let surface = Recipe::from_toml(
            "[[deform]]\nkind = \"compose\"\nchildren = [{ kind = \"sfd\", field = { type = \"offset\", tool = { shape = \"ball\", center = [0.0, 0.0, 0.0], radius = 1.0 }, offset = 0.1 } }]\n",
        )
        .unwrap();
        assert!(surface.build().unwrap_err().to_string().contains("deform[0].children[0]"));
    }
}

#[cfg(test)]
mod mask_tests {
    use super::*;
    use crate::recipe::Recipe;
    use glam::DVec3;

    fn entry(mask: &str) -> String {
        format!(
            "[[deform]]\nkind = \"compose\"\nchildren = [{{ kind = \"twist\", range = [-1.0, 1.0], angle_deg = 60.0 }}]\n{mask}"
        )
    }

    /// A compose entry's mask holds space where it is 1, bit for bit, and
    /// leaves the children's map as it is where it is 0; a bad dab is named.
    #[test]
    fn a_masked_compose_holds_the_masked_part() {
        let plain = Recipe::from_toml(&entry("")).unwrap().build().unwrap();
        let text = entry("mask = [{ op = \"paint\", center = [0.5, 0.0, 0.5], radius = 0.4 }]\n");
        let recipe = Recipe::from_toml(&text).unwrap();
        assert_eq!(Recipe::from_toml(&recipe.to_toml().unwrap()).unwrap(), recipe);
        let masked = recipe.build().unwrap();
        // Within half the radius (the default hardness) the mask is 1.
        let held = DVec3::new(0.55, 0.05, 0.5);
        assert_eq!(masked.apply(held).to_array(), held.to_array());
        let free = DVec3::new(-0.5, 0.3, 0.2);
        assert_eq!(masked.apply(free).to_array(), plain.apply(free).to_array());
        let between = DVec3::new(0.5, 0.0, 0.82);
        let (p, q) = (masked.apply(between), plain.apply(between));
        assert!(p != between && p != q);
        let bad = Recipe::from_toml(&entry("mask = [{ op = \"paint\", center = [0.5, 0.0, 0.5], radius = -1.0 }]\n"));
        let e = bad.unwrap().build().unwrap_err().to_string();
        assert!(e.contains("deform[0].mask[0].radius"), "{e}");
        let unknown = Recipe::from_toml(&entry("mask = [{ op = \"blur\" }]\n")).unwrap_err().to_string();
        assert!(unknown.contains("mask"), "{unknown}");
    }
}

fn weight(w: &WeightSpec) -> Result<Box<dyn WeightField>, ParamError> {
    match w {
        WeightSpec::Constant(v) => Ok(Box::new(ConstantWeight(finite("", *v)?))),
        WeightSpec::Radial(r) => {
            let exponent = r.exponent.unwrap_or(2.0);
            let falloff = match r.falloff {
                FalloffName::Cos2 => Falloff::Cos2,
                FalloffName::Smooth => Falloff::Smooth,
                FalloffName::Poly => Falloff::Poly { exponent },
                FalloffName::InversePower => Falloff::InversePower { exponent },
            };
            Ok(Box::new(RadialWeight::new(finite3("center", r.center)?, r.radius, falloff)?))
        }
    }
}
