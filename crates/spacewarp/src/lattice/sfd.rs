//! Scalar-field guided deformation (survey §2.4.5, eq. 25–32; Hua and Qin 2004).
//!
//! Every vertex p_k of a surface is attached to the level set of an animated
//! scalar field φ(t, ·) it starts on, c_k = φ(0, p_k): as the field moves, the
//! vertex moves so that φ(t, p_k(t)) = c_k (eq. 25). Among the velocities that
//! keep the constraint, the one closest to the average v̂ of the neighbours'
//! velocities is chosen, which keeps the motion as rigid as possible (eq. 27):
//! minimising (∇φ·v + ∂φ/∂t)² + λ‖v − v̂‖² gives eq. 31,
//!
//! v = v̂ − (v̂·∇φ + ∂φ/∂t) / (λ + ‖∇φ‖²) ∇φ,
//!
//! and eq. 32 (v̂ = 0) at the first step. λ ∈ [0.05, 0.25] balances the two
//! terms (the survey's range; others are refused).
//!
//! Time runs from 0 to 1 in `steps` frames of `substeps` each, of length
//! h = 1 / (steps·substeps). In a substep from t to t + h every vertex takes
//! the velocity of eq. 31 with ∂φ/∂t = (φ(t + h, p_k) − c_k)/h (what brings
//! it back to its level in one substep), neighbours' velocities from the
//! previous substep, and moves by v·h. Because λ > 0 trades some of the
//! constraint for rigidity, the substep ends as the survey's outline does:
//! vertices not yet back on their level set (|φ − c_k| above the tolerance)
//! are projected onto it by Newton steps along ∇φ (at most 20), so that every
//! vertex ends every substep on its level set. The field's gradient is
//! analytic for the three fields here.
//!
//! SFD needs the surface (vertex neighbours), so it implements
//! [`SurfaceDeformation`], not [`crate::Deformation`].
//!
//! The three animated fields ([`AnimatedField`]) are those the original lets
//! an artist make: a shape's field carried by a motion, a morph between two
//! shapes' fields, and a shape's field whose level grows (a uniform offset of
//! the shape, inflating or deflating it).

use crate::handle::{Handle, Role};
use crate::kind::{Files, KindSpec};
use crate::math::screw::AffineLog;
use crate::motion::MotionSpec;
use crate::tool::Tool;
use crate::Deformation;
use crate::{LengthMismatch, ParamError, SurfaceDeformation, SurfaceView};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// An animated scalar field φ(t, p), t ∈ [0, 1].
#[derive(Clone, Debug)]
pub enum AnimatedField {
    /// The signed distance of `shape` carried by the motion exp(t·motion):
    /// φ(t, p) = d(exp(−t·motion) p).
    Moving {
        /// The shape whose field moves.
        shape: Tool,
        /// The motion at t = 1, as a screw log.
        motion: AffineLog,
    },
    /// A morph between two shapes' signed distances: φ = (1 − t) d_a + t d_b.
    Morph {
        /// The field at t = 0.
        from: Tool,
        /// The field at t = 1.
        to: Tool,
    },
    /// The signed distance of `shape` offset by t·`offset`: φ = d − t·offset.
    /// A vertex on d = 0 ends on d = offset: the shape inflates (offset > 0) or
    /// deflates.
    Offset {
        /// The shape.
        shape: Tool,
        /// The offset reached at t = 1.
        offset: f64,
    },
}

impl AnimatedField {
    /// φ(t, p) and ∇φ(t, p).
    #[must_use]
    pub fn value_gradient(&self, t: f64, p: DVec3) -> (f64, DVec3) {
        match self {
            Self::Moving { shape, motion } => {
                let back = (motion * -t).exp();
                let (d, g) = shape.distance(back.apply(p));
                (d, back.linear.transpose() * g)
            }
            Self::Morph { from, to } => {
                let ((a, ga), (b, gb)) = (from.distance(p), to.distance(p));
                ((1.0 - t) * a + t * b, (1.0 - t) * ga + t * gb)
            }
            Self::Offset { shape, offset } => {
                let (d, g) = shape.distance(p);
                (d - t * offset, g)
            }
        }
    }
}

/// A validated SFD.
#[derive(Clone, Debug)]
pub struct Sfd {
    field: AnimatedField,
    lambda: f64,
    steps: usize,
    substeps: usize,
    tolerance: f64,
}

/// What an SFD run did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SfdReport {
    /// The largest |φ(1, p_k) − c_k| at the end.
    pub residual: f64,
    /// Vertices that needed projection after the velocity step, summed over substeps.
    pub projections: usize,
}

impl Sfd {
    /// An SFD of `field` with the survey's λ ∈ [0.05, 0.25], `steps` frames of
    /// `substeps` each (both ≥ 1), ending each substep with every vertex within
    /// `tolerance` (> 0) of its level.
    ///
    /// # Errors
    /// A parameter out of range, named.
    pub fn new(
        field: AnimatedField,
        lambda: f64,
        steps: usize,
        substeps: usize,
        tolerance: f64,
    ) -> Result<Self, ParamError> {
        crate::error::finite("lambda", lambda)?;
        if !(0.05..=0.25).contains(&lambda) {
            return Err(ParamError::out_of_range("lambda", lambda, "0.05 to 0.25 (Hua and Qin's range)"));
        }
        if steps == 0 || steps > 100_000 {
            return Err(ParamError::out_of_range("steps", steps as f64, "1 to 100000"));
        }
        if substeps == 0 || substeps > 1000 {
            return Err(ParamError::out_of_range("substeps", substeps as f64, "1 to 1000"));
        }
        crate::error::positive("tolerance", tolerance)?;
        if let AnimatedField::Offset { offset, .. } = field {
            crate::error::finite("offset", offset)?;
        }
        Ok(Self { field, lambda, steps, substeps, tolerance })
    }

    /// The field.
    #[must_use]
    pub fn field(&self) -> &AnimatedField {
        &self.field
    }

    /// Runs the deformation, calling `frame(k, positions)` after each of the
    /// `steps` frames (for animation), and returns what it did.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `out` does not have one slot per vertex.
    pub fn run(
        &self,
        surface: &dyn SurfaceView,
        out: &mut [DVec3],
        mut frame: impl FnMut(usize, &[DVec3]),
    ) -> Result<SfdReport, LengthMismatch> {
        let n = surface.vertex_count();
        if out.len() != n {
            return Err(LengthMismatch { points: n, normals: out.len() });
        }
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, list) in neighbours.iter_mut().enumerate() {
            surface.for_each_neighbour(k, &mut |j| list.push(j));
        }
        let mut p: Vec<DVec3> = (0..n).map(|k| surface.position(k)).collect();
        let level: Vec<f64> = p.iter().map(|&q| self.field.value_gradient(0.0, q).0).collect();
        let mut velocity = vec![DVec3::ZERO; n];
        let h = 1.0 / (self.steps * self.substeps) as f64;
        let mut report = SfdReport::default();
        for step in 0..self.steps {
            for sub in 0..self.substeps {
                let t1 = ((step * self.substeps + sub + 1) as f64 * h).min(1.0);
                let first = step == 0 && sub == 0;
                let new_velocity: Vec<DVec3> = (0..n)
                    .map(|k| {
                        let (phi, g) = self.field.value_gradient(t1, p[k]);
                        let dphi_dt = (phi - level[k]) / h;
                        let nb = &neighbours[k];
                        // Eq. 32 at the first step, eq. 31 after.
                        let v_hat = if first || nb.is_empty() {
                            DVec3::ZERO
                        } else {
                            nb.iter().map(|&j| velocity[j]).sum::<DVec3>() / nb.len() as f64
                        };
                        v_hat - g * ((v_hat.dot(g) + dphi_dt) / (self.lambda + g.length_squared()))
                    })
                    .collect();
                for k in 0..n {
                    let start = p[k];
                    let mut q = start + new_velocity[k] * h;
                    let mut projected = false;
                    for _ in 0..20 {
                        let (phi, g) = self.field.value_gradient(t1, q);
                        let r = phi - level[k];
                        if r.abs() <= self.tolerance || g.length_squared() == 0.0 {
                            break;
                        }
                        projected = true;
                        q -= g * (r / g.length_squared());
                    }
                    report.projections += usize::from(projected);
                    velocity[k] = (q - start) / h;
                    p[k] = q;
                }
            }
            frame(step, &p);
        }
        report.residual =
            p.iter().zip(&level).map(|(&q, &c)| (self.field.value_gradient(1.0, q).0 - c).abs()).fold(0.0, f64::max);
        out.copy_from_slice(&p);
        Ok(report)
    }
}

impl SurfaceDeformation for Sfd {
    fn deform_vertices(&self, surface: &dyn SurfaceView, out: &mut [DVec3]) -> Result<(), LengthMismatch> {
        self.run(surface, out, |_, _| {}).map(|_| ())
    }
}

/// The animated field of an SFD.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum SfdFieldSpec {
    /// A shape's signed distance carried by a motion (its value at t = 1).
    Moving {
        /// The shape.
        tool: crate::tool::ToolSpec,
        /// The motion, as for sweepers.
        motion: MotionSpec,
    },
    /// A morph from one shape's signed distance to another's.
    Morph {
        /// The field at t = 0.
        from: crate::tool::ToolSpec,
        /// The field at t = 1.
        to: crate::tool::ToolSpec,
    },
    /// A shape's signed distance offset by t·offset: the surface inflates (> 0) or deflates.
    Offset {
        /// The shape.
        tool: crate::tool::ToolSpec,
        /// The offset at t = 1, in length units.
        offset: f64,
    },
}

fn default_sfd_lambda() -> f64 {
    0.1
}

fn default_sfd_steps() -> usize {
    20
}

fn default_sfd_substeps() -> usize {
    4
}

fn default_sfd_tolerance() -> f64 {
    1e-9
}

/// Parameters of `kind = "sfd"` (survey §2.4.5, eq. 25–32; Hua and Qin 2004):
/// the surface's vertices ride the level sets of an animated scalar field.
/// Needs a mesh (vertex neighbours), not only points in space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SfdSpec {
    /// The animated field.
    pub field: SfdFieldSpec,
    /// The rigidity weight λ of eq. 31, 0.05–0.25 (default 0.1).
    #[serde(default = "default_sfd_lambda")]
    pub lambda: f64,
    /// Frames from t = 0 to 1 (default 20).
    #[serde(default = "default_sfd_steps")]
    pub steps: usize,
    /// Substeps per frame (default 4).
    #[serde(default = "default_sfd_substeps")]
    pub substeps: usize,
    /// How close to its level set every vertex ends each substep (default 1e-9).
    #[serde(default = "default_sfd_tolerance")]
    pub tolerance: f64,
}

impl SfdSpec {
    /// The validated SFD.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::lattice::sfd::Sfd, ParamError> {
        use crate::lattice::sfd::AnimatedField;
        use crate::tool::Tool;
        let tool =
            |t: &crate::tool::ToolSpec, name: &str| Tool::try_from(t).map_err(|e| e.at(&format!("field.{name}")));
        let field = match &self.field {
            SfdFieldSpec::Moving { tool: t, motion } => AnimatedField::Moving {
                shape: tool(t, "tool")?,
                motion: motion.log().map_err(|e| e.at("field.motion"))?,
            },
            SfdFieldSpec::Morph { from, to } => AnimatedField::Morph { from: tool(from, "from")?, to: tool(to, "to")? },
            SfdFieldSpec::Offset { tool: t, offset } => AnimatedField::Offset {
                shape: tool(t, "tool")?,
                offset: crate::error::finite("field.offset", *offset)?,
            },
        };
        crate::lattice::sfd::Sfd::new(field, self.lambda, self.steps, self.substeps, self.tolerance)
    }
}

impl KindSpec for SfdSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Err(crate::kind::not_space("sfd"))
    }
    fn handles(&self) -> Vec<Handle> {
        match &self.field {
            SfdFieldSpec::Moving { tool, motion } => {
                let rest = Handle::new(Role::Reference, tool.shape(), "field.tool");
                let mut h = vec![rest.clone()];
                if let Ok(log) = motion.log() {
                    let m = log.exp();
                    h.push(Handle { role: Role::Deformed, ..rest.map(|p| m.apply(p)) });
                }
                h
            }
            SfdFieldSpec::Morph { from, to } => vec![
                Handle::new(Role::Reference, from.shape(), "field.from"),
                Handle::new(Role::Deformed, to.shape(), "field.to"),
            ],
            SfdFieldSpec::Offset { tool, .. } => vec![Handle::new(Role::Reference, tool.shape(), "field.tool")],
        }
    }
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        match &mut self.field {
            SfdFieldSpec::Moving { tool, .. } | SfdFieldSpec::Offset { tool, .. } => tool.load_files(files),
            SfdFieldSpec::Morph { from, to } => {
                from.load_files(files)?;
                to.load_files(files)
            }
        }
    }
    fn is_surface(&self) -> bool {
        true
    }
    fn surface(&self) -> Option<Result<Box<dyn crate::SurfaceDeformation>, ParamError>> {
        Some(self.technique().map(|s| Box::new(s) as Box<dyn crate::SurfaceDeformation>))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ring of vertices on the unit circle in z = 0, each joined to its two
    /// neighbours, standing in for a surface.
    struct Ring(Vec<DVec3>);

    impl SurfaceView for Ring {
        fn vertex_count(&self) -> usize {
            self.0.len()
        }
        fn position(&self, i: usize) -> DVec3 {
            self.0[i]
        }
        fn for_each_neighbour(&self, i: usize, f: &mut dyn FnMut(usize)) {
            let n = self.0.len();
            f((i + 1) % n);
            f((i + n - 1) % n);
        }
    }

    fn ring(n: usize, r: f64) -> Ring {
        Ring(
            (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    DVec3::new(a.cos(), a.sin(), 0.0) * r
                })
                .collect(),
        )
    }

    fn ball(c: DVec3, r: f64) -> Tool {
        Tool::ball(c, r).unwrap()
    }

    #[test]
    fn vertices_end_on_their_level_sets() {
        let fields = [
            AnimatedField::Moving {
                shape: ball(DVec3::ZERO, 1.0),
                motion: AffineLog::translation(DVec3::new(0.6, 0.2, 0.0)),
            },
            AnimatedField::Morph {
                from: ball(DVec3::ZERO, 1.0),
                to: Tool::ellipsoid(DVec3::ZERO, DVec3::new(1.6, 0.7, 1.0)).unwrap(),
            },
            AnimatedField::Offset { shape: ball(DVec3::ZERO, 1.0), offset: 0.4 },
        ];
        for field in fields {
            let surface = ring(64, 1.0);
            let sfd = Sfd::new(field.clone(), 0.1, 10, 4, 1e-9).unwrap();
            let mut out = vec![DVec3::ZERO; 64];
            let report = sfd.run(&surface, &mut out, |_, _| {}).unwrap();
            assert!(report.residual <= 1e-9, "{field:?}: residual {}", report.residual);
            for q in &out {
                let (phi, _) = field.value_gradient(1.0, *q);
                assert!(phi.abs() <= 1e-9, "{field:?}: φ = {phi} at {q:?}");
            }
        }
    }

    /// A translated field carries the ring closer to rigidly than the
    /// shortest path would: the neighbour averaging of eq. 31 passes motion
    /// along the surface. Measured: mean distance to the rigidly translated
    /// ring 0.20, against 0.33 for straight normal motion. It is not rigid —
    /// tangential motion only enters through the curvature of the neighbours'
    /// normal velocities — which is the survey's point that SFD suits
    /// animation by fields more than quick modeling.
    #[test]
    fn a_translated_field_moves_the_surface_nearly_rigidly() {
        let t = DVec3::new(0.5, 0.0, 0.0);
        let field = AnimatedField::Moving { shape: ball(DVec3::ZERO, 1.0), motion: AffineLog::translation(t) };
        let surface = ring(64, 1.0);
        let sfd = Sfd::new(field, 0.05, 20, 5, 1e-10).unwrap();
        let mut out = vec![DVec3::ZERO; 64];
        sfd.run(&surface, &mut out, |_, _| {}).unwrap();
        let mean_error = surface.0.iter().zip(&out).map(|(p, q)| (*q - (*p + t)).length()).sum::<f64>() / 64.0;
        // Shortest-path motion (each vertex straight to the moved circle along
        // the radius) has a mean error of about 0.2 here.
        let radial = surface
            .0
            .iter()
            .map(|p| {
                let d = (*p - t).normalize() + t;
                (d - (*p + t)).length()
            })
            .sum::<f64>()
            / 64.0;
        assert!(mean_error < 0.75 * radial, "mean error {mean_error} vs shortest path {radial}");
    }

    #[test]
    fn frames_are_reported_and_bad_parameters_refused() {
        let field = AnimatedField::Offset { shape: ball(DVec3::ZERO, 1.0), offset: 0.2 };
        let sfd = Sfd::new(field.clone(), 0.1, 5, 2, 1e-9).unwrap();
        let mut frames = 0;
        let mut out = vec![DVec3::ZERO; 16];
        sfd.run(&ring(16, 1.0), &mut out, |_, _| frames += 1).unwrap();
        assert_eq!(frames, 5);
        assert!(sfd.deform_vertices(&ring(16, 1.0), &mut [DVec3::ZERO; 3]).is_err());
        assert_eq!(Sfd::new(field.clone(), 0.5, 5, 2, 1e-9).unwrap_err().field(), "lambda");
        assert_eq!(Sfd::new(field.clone(), 0.1, 0, 2, 1e-9).unwrap_err().field(), "steps");
        assert_eq!(Sfd::new(field.clone(), 0.1, 1, 0, 1e-9).unwrap_err().field(), "substeps");
        assert_eq!(Sfd::new(field, 0.1, 1, 1, 0.0).unwrap_err().field(), "tolerance");
    }
}
