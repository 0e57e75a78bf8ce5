//! Smoothing of a surface within dabs: Taubin's λ|μ steps of the umbrella
//! Laplacian, beyond the survey (the sculpting brush every modeler of §3's
//! kind has; Taubin, *A signal processing approach to fair surface design*,
//! 1995).
//!
//! One dab of centre c, radius r, strength s and hardness h gives each vertex
//! the weight w = s φ(‖p − c‖ / r) (the mask brush's dab, [`crate::mask::Dab`]:
//! 1 within h r, then eq. 46's μ down to 0 at r), times 1 − m(p) under a mask.
//! A pass moves every weighted vertex by
//!
//! p ← p + w k L(p),  L(p) = (1/|N(p)|) Σ_{q ∈ N(p)} q − p,
//!
//! all from the positions before the pass (Jacobi), first with k = λ > 0
//! (which shrinks, as Laplacian smoothing does), then with k = μ < −λ (which
//! grows back): the pair damps the high frequencies of the surface and
//! keeps the low ones, so a shape is faired without the shrinkage of plain
//! Laplacian smoothing. Beyond Taubin, a pass moves a vertex by at most a
//! quarter of the distance to its nearest neighbour, so that on uneven
//! meshes (an adaptive surface's needles beside its large faces) no vertex
//! jumps past the faces around it: without that bound the modeler's tests
//! saw strokes on adaptive meshes leave faces crossing. The volume is not kept exactly; the modeler reports
//! its drift as it does the others'. The weights are fixed at the start of
//! a dab, so the dabs of a stroke applied one after the other give the same
//! bits as the stroke applied at once. Vertices with a mask of 1 and
//! vertices outside every dab keep their positions bit for bit.
//!
//! This is a surface deformation ([`SurfaceDeformation`]): it needs the
//! surface's edges, not only space, and applies to meshes only.

use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::mask::{Dab, Mask};
use crate::Deformation;
use crate::{LengthMismatch, ParamError, SurfaceDeformation, SurfaceView};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Taubin's usual pair: λ = 0.5 and μ = −0.53 (pass band k_PB = 1/λ + 1/μ ≈ 0.11).
pub const TAUBIN_LAMBDA: f64 = 0.5;
/// See [`TAUBIN_LAMBDA`].
pub const TAUBIN_MU: f64 = -0.53;

/// λ|μ smoothing within dabs, applied dab after dab.
#[derive(Clone, Debug, PartialEq)]
pub struct Smooth {
    dabs: Vec<Dab>,
    lambda: f64,
    mu: f64,
    iterations: u32,
    mask: Mask,
}

impl Smooth {
    /// Smoothing by `iterations` λ|μ pairs (1 to 100) per dab, with
    /// 0 < λ ≤ 1 and −1 ≤ μ ≤ 0 (μ = 0: plain Laplacian smoothing, which
    /// shrinks), where `mask` is below 1.
    ///
    /// # Errors
    /// No dab, or λ, μ or the iterations out of range.
    pub fn new(dabs: Vec<Dab>, lambda: f64, mu: f64, iterations: u32, mask: Mask) -> Result<Self, ParamError> {
        if dabs.is_empty() {
            return Err(ParamError::invalid("dabs", "give at least one dab"));
        }
        if !(lambda > 0.0 && lambda <= 1.0) {
            return Err(ParamError::out_of_range("lambda", lambda, "a number in (0, 1]"));
        }
        if !(-1.0..=0.0).contains(&mu) {
            return Err(ParamError::out_of_range("mu", mu, "a number in [-1, 0]"));
        }
        if !(1..=100).contains(&iterations) {
            return Err(ParamError::out_of_range("iterations", f64::from(iterations), "a whole number from 1 to 100"));
        }
        Ok(Self { dabs, lambda, mu, iterations, mask })
    }

    /// The dabs, in order.
    #[must_use]
    pub fn dabs(&self) -> &[Dab] {
        &self.dabs
    }

    /// One pass of factor `k` over the weighted vertices `moved`.
    fn pass(surface: &dyn SurfaceView, moved: &[(usize, f64)], k: f64, p: &mut [DVec3], next: &mut Vec<DVec3>) {
        next.clear();
        for &(i, w) in moved {
            let (mut sum, mut n, mut nearest) = (DVec3::ZERO, 0u32, f64::INFINITY);
            surface.for_each_neighbour(i, &mut |j| {
                sum += p[j];
                n += 1;
                nearest = nearest.min((p[j] - p[i]).length_squared());
            });
            if n == 0 {
                next.push(p[i]);
                continue;
            }
            // At most a quarter of the nearest neighbour's distance a pass:
            // a vertex does not jump past the faces around it.
            let step = (w * k) * (sum / f64::from(n) - p[i]);
            let most = 0.25 * nearest.sqrt();
            let len = step.length();
            next.push(if len > most { p[i] + step * (most / len) } else { p[i] + step });
        }
        for (&(i, _), q) in moved.iter().zip(next.iter()) {
            p[i] = *q;
        }
    }
}

impl SurfaceDeformation for Smooth {
    fn deform_vertices(&self, surface: &dyn SurfaceView, out: &mut [DVec3]) -> Result<(), LengthMismatch> {
        let n = surface.vertex_count();
        if out.len() != n {
            return Err(LengthMismatch { points: n, normals: out.len() });
        }
        for (i, o) in out.iter_mut().enumerate() {
            *o = surface.position(i);
        }
        let mut moved = Vec::new();
        let mut next = Vec::new();
        for dab in &self.dabs {
            moved.clear();
            for (i, &p) in out.iter().enumerate() {
                let Some((w, _)) = dab.weight(p) else { continue };
                let w = if self.mask.is_empty() { w } else { w * (1.0 - self.mask.value(p)) };
                if w > 0.0 {
                    moved.push((i, w));
                }
            }
            for _ in 0..self.iterations {
                Self::pass(surface, &moved, self.lambda, out, &mut next);
                if self.mu != 0.0 {
                    Self::pass(surface, &moved, self.mu, out, &mut next);
                }
            }
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask::MaskOp;

    /// A triangulated unit sphere with every vertex pushed along its normal
    /// by a deterministic bump: a noisy surface.
    struct Sphere {
        points: Vec<DVec3>,
        faces: Vec<[u32; 3]>,
        neighbours: Vec<Vec<usize>>,
    }

    impl Sphere {
        fn noisy(amplitude: f64) -> Self {
            let (mut points, faces) = crate::testing::uv_sphere(24, 48);
            for (i, p) in points.iter_mut().enumerate() {
                let bump = if i % 2 == 0 { amplitude } else { -amplitude };
                *p *= 1.0 + bump;
            }
            let mut neighbours = vec![Vec::new(); points.len()];
            for f in &faces {
                for k in 0..3 {
                    let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
                    if !neighbours[a].contains(&b) {
                        neighbours[a].push(b);
                        neighbours[b].push(a);
                    }
                }
            }
            Self { points, faces, neighbours }
        }

        fn volume(&self, p: &[DVec3]) -> f64 {
            self.faces.iter().map(|f| p[f[0] as usize].dot(p[f[1] as usize].cross(p[f[2] as usize])) / 6.0).sum()
        }

        /// The mean distance of a vertex from the middle of its neighbours.
        fn roughness(&self, p: &[DVec3]) -> f64 {
            let r: f64 = (0..p.len())
                .map(|i| {
                    let n = &self.neighbours[i];
                    (n.iter().map(|&j| p[j]).sum::<DVec3>() / n.len() as f64 - p[i]).length()
                })
                .sum();
            r / p.len() as f64
        }
    }

    impl SurfaceView for Sphere {
        fn vertex_count(&self) -> usize {
            self.points.len()
        }
        fn position(&self, i: usize) -> DVec3 {
            self.points[i]
        }
        fn for_each_neighbour(&self, i: usize, f: &mut dyn FnMut(usize)) {
            self.neighbours[i].iter().for_each(|&j| f(j));
        }
    }

    fn dab(c: DVec3, r: f64) -> Dab {
        Dab::new(c, r, 1.0, 0.5).unwrap()
    }

    fn run(s: &Smooth, sphere: &Sphere) -> Vec<DVec3> {
        let mut out = vec![DVec3::ZERO; sphere.points.len()];
        s.deform_vertices(sphere, &mut out).unwrap();
        out
    }

    /// Over the whole sphere, λ|μ smoothing removes most of the noise and
    /// keeps the volume far better than plain Laplacian smoothing of the
    /// same λ (Taubin's claim: no shrinkage of the low frequencies).
    #[test]
    fn taubin_fairs_without_the_shrinkage_of_laplacian_smoothing() {
        let sphere = Sphere::noisy(0.02);
        let all = vec![dab(DVec3::ZERO, 10.0)];
        let v0 = sphere.volume(&sphere.points);
        let taubin = run(&Smooth::new(all.clone(), TAUBIN_LAMBDA, TAUBIN_MU, 10, Mask::default()).unwrap(), &sphere);
        let laplace = run(&Smooth::new(all, TAUBIN_LAMBDA, 0.0, 10, Mask::default()).unwrap(), &sphere);
        let (r0, rt) = (sphere.roughness(&sphere.points), sphere.roughness(&taubin));
        assert!(rt < 0.5 * r0, "roughness {r0} → {rt}");
        let (dt, dl) = ((sphere.volume(&taubin) / v0 - 1.0).abs(), (sphere.volume(&laplace) / v0 - 1.0).abs());
        assert!(dt < 0.01, "λ|μ volume drift {dt}");
        assert!(dl > 3.0 * dt, "Laplacian drift {dl} against λ|μ {dt}");
    }

    /// Outside the dabs, and where the mask is 1, vertices keep their bits;
    /// a stroke's dabs applied one by one give what they give at once.
    #[test]
    fn only_the_unmasked_dabs_move_and_dabs_compose() {
        let sphere = Sphere::noisy(0.02);
        let (a, b) = (dab(DVec3::new(0.0, 0.0, 1.0), 0.5), dab(DVec3::new(0.3, 0.0, 0.95), 0.5));
        let mask = Mask::new(vec![MaskOp::Paint(Dab::new(DVec3::new(0.0, 0.3, 0.95), 0.3, 1.0, 0.5).unwrap())]);
        let both = Smooth::new(vec![a, b], TAUBIN_LAMBDA, TAUBIN_MU, 2, mask.clone()).unwrap();
        let out = run(&both, &sphere);
        let mut moved = 0;
        for (p, q) in sphere.points.iter().zip(&out) {
            let outside = a.weight(*p).is_none() && b.weight(*p).is_none();
            if outside || mask.value(*p) == 1.0 {
                assert_eq!(p.to_array(), q.to_array());
            } else if p != q {
                moved += 1;
            }
        }
        assert!(moved > 20, "{moved} moved");
        let first = run(&Smooth::new(vec![a], TAUBIN_LAMBDA, TAUBIN_MU, 2, mask.clone()).unwrap(), &sphere);
        let then = Sphere { points: first, ..Sphere::noisy(0.02) };
        let second = run(&Smooth::new(vec![b], TAUBIN_LAMBDA, TAUBIN_MU, 2, mask).unwrap(), &then);
        assert_eq!(second, out);
    }

    #[test]
    fn parameters_out_of_range_are_named() {
        let d = vec![dab(DVec3::ZERO, 1.0)];
        let err =
            |l, m, k, dabs: Vec<Dab>| Smooth::new(dabs, l, m, k, Mask::default()).unwrap_err().field().to_string();
        assert_eq!(err(0.0, -0.5, 1, d.clone()), "lambda");
        assert_eq!(err(0.5, 0.5, 1, d.clone()), "mu");
        assert_eq!(err(0.5, -0.53, 0, d.clone()), "iterations");
        assert_eq!(err(0.5, -0.53, 1, Vec::new()), "dabs");
        assert_eq!(err(f64::NAN, -0.53, 1, d), "lambda");
    }
}
