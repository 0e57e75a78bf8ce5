//! A recipe's numeric fields as design variables: listing them, setting
//! them, and the forward-mode product ∂f(x)/∂θ · δθ in any of them.
//!
//! The kinds that are linear in their parameters (FFD, RBF, IDW, DMFFD
//! without repair) have an exact sparse Jacobian ([`crate::sensitivity`]).
//! Every other kind's output is a nonlinear function of its recipe's numbers
//! — Barr's angle rates, a tool's radius, a sweeper's path, a wire's
//! curve — and an optimiser that moves them needs the derivative of each
//! point along a direction in those numbers. [`Recipe::tangent`] gives it
//! for any recipe of space deformations, whatever its kinds, by
//! differentiating the recipe as the command runs it: the entries rebuilt at
//! θ ± t δθ for three steps t = h, h/2, h/4 and the central differences
//! combined by Richardson's extrapolation, which cancels the error terms in
//! h² and h⁴ (truncation O(h⁶)). Two first steps are candidates:
//! h = 2⁻¹²·max(|θ_f|, 1), which suits a coordinate near 0, and
//! h = 2⁻¹²·|θ_f|, which suits a small length (a radius of 10⁻³); where they
//! differ both are taken and the one whose tableau's last two levels agree
//! better is kept (they differ by about the error of the first). A field at
//! the edge of its range (a taper's scale of 0, which may not go negative)
//! is differentiated one-sided, with four forward steps extrapolated to
//! O(h⁴). On smooth kernels the product
//! agrees with the exact derivative to about 1e-10 relative (tested on
//! Barr's twist, whose derivative in its rate is known, and on the linear
//! kinds against their exact matrix); where a kernel is only piecewise
//! smooth in a parameter (a support's edge, a B-spline's knot, a change in
//! a sweeper's step count) a point within a step of the kink gets the mean
//! of the two one-sided derivatives.
//!
//! Why not automatic differentiation: the catalogue's kernels are written in
//! `f64` and vectorised by hand (the same bits on every target, see
//! `math::real`); a dual-number path would double every kernel. The
//! extrapolated difference costs six to twelve evaluations of the recipe and works for
//! every kind, including those added later.

use super::Recipe;
use crate::ParamError;
use glam::DVec3;

/// One numeric field of a recipe's entries: its path, as errors name it
/// (`deform[0].rate_deg`, `deform[1].moved[2][3]`), and its value.
///
/// Every number the recipe stores as a float is listed, including the
/// control point indices of an FFD's `moved` rows, which are written as
/// floats but take whole numbers only (a tangent in one is refused).
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// The field's path from the recipe's root.
    pub path: String,
    /// Its value.
    pub value: f64,
}

/// One step of a field's path: a table key or an array index.
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn parse_path(path: &str) -> Result<Vec<Step<'_>>, ParamError> {
    let bad = |why: &str| {
        ParamError::invalid(path, format!("is not a field path ({why}); paths read like `deform[0].radius`"))
    };
    let mut steps = Vec::new();
    let mut rest = path;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('[') {
            let (n, tail) = after.split_once(']').ok_or_else(|| bad("an unclosed `[`"))?;
            steps.push(Step::Index(n.parse().map_err(|_| bad("an index that is not a whole number"))?));
            rest = tail;
        } else {
            let body = rest.strip_prefix('.').unwrap_or(rest);
            if steps.is_empty() != (body.len() == rest.len()) {
                return Err(bad("a key not preceded by `.`"));
            }
            let end = body.find(['.', '[']).unwrap_or(body.len());
            if end == 0 {
                return Err(bad("an empty key"));
            }
            steps.push(Step::Key(&body[..end]));
            rest = &body[end..];
        }
    }
    if !matches!(steps.first(), Some(Step::Key("deform"))) || steps.len() < 3 {
        return Err(bad("a field of an entry starts with `deform[i].`"));
    }
    Ok(steps)
}

/// The recipe as a TOML value tree (the fields' home while they are changed).
fn tree(recipe: &Recipe) -> Result<toml::Value, ParamError> {
    toml::Value::try_from(recipe).map_err(|e| ParamError::invalid("deform", format!("cannot be written as TOML: {e}")))
}

fn float_at<'v>(root: &'v mut toml::Value, path: &str) -> Result<&'v mut f64, ParamError> {
    let steps = parse_path(path)?;
    let mut at = root;
    for step in &steps {
        let next = match (step, at) {
            (Step::Key(k), toml::Value::Table(t)) => t.get_mut(*k),
            (Step::Index(i), toml::Value::Array(a)) => a.get_mut(*i),
            _ => None,
        };
        at = next.ok_or_else(|| ParamError::invalid(path, "no such field in the recipe"))?;
    }
    match at {
        toml::Value::Float(v) => Ok(v),
        toml::Value::Integer(_) => {
            Err(ParamError::invalid(path, "is a whole number (a count or an index), not a differentiable value"))
        }
        _ => Err(ParamError::invalid(path, "is not a number")),
    }
}

fn collect(value: &toml::Value, path: &mut String, out: &mut Vec<Field>) {
    let len = path.len();
    match value {
        toml::Value::Float(v) => out.push(Field { path: path.clone(), value: *v }),
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                path.push_str(&format!("[{i}]"));
                collect(v, path, out);
                path.truncate(len);
            }
        }
        toml::Value::Table(t) => {
            for (k, v) in t {
                path.push('.');
                path.push_str(k);
                collect(v, path, out);
                path.truncate(len);
            }
        }
        _ => {}
    }
}

/// The steps' first size: 2⁻¹² of the field's scale.
const FIRST_STEP: f64 = 1.0 / 4096.0;

impl Recipe {
    /// Every numeric (float) field of the recipe's entries, in order: the
    /// design variables [`Recipe::tangent`] differentiates in.
    ///
    /// # Errors
    /// A recipe that cannot be written as TOML (a non-finite value).
    pub fn fields(&self) -> Result<Vec<Field>, ParamError> {
        let root = tree(self)?;
        let mut out = Vec::new();
        if let Some(toml::Value::Array(entries)) = root.get("deform") {
            for (i, e) in entries.iter().enumerate() {
                collect(e, &mut format!("deform[{i}]"), &mut out);
            }
        }
        Ok(out)
    }

    /// The recipe with the fields at `paths` set to new values (paths as
    /// [`Recipe::fields`] names them). The result is not validated here:
    /// building it is.
    ///
    /// # Errors
    /// A path that names no float field.
    pub fn with_fields(&self, values: &[(&str, f64)]) -> Result<Recipe, ParamError> {
        let mut root = tree(self)?;
        for &(path, v) in values {
            *float_at(&mut root, path)? = v;
        }
        from_tree(root)
    }

    /// The forward-mode product Σ_f ∂f(x)/∂θ_f · δθ_f at every point: the
    /// first-order motion of each deformed point when the fields move along
    /// `direction` (pairs of a path and its δθ). See the module's docs for
    /// the method and its accuracy; the cost is six evaluations of the
    /// recipe (five one-sided), twice that when a field's value lies in
    /// (−1, 1) and both steps are tried.
    ///
    /// # Errors
    /// A path that names no float field; a recipe with a surface
    /// deformation (it needs a mesh, not points) or one that does not build;
    /// a field that cannot move either way without leaving its range; a
    /// point sent to a non-finite position.
    pub fn tangent(&self, points: &[DVec3], direction: &[(&str, f64)]) -> Result<Vec<DVec3>, ParamError> {
        if let Some(i) = self.deform.iter().position(super::Spec::is_surface) {
            return Err(ParamError::invalid(
                &format!("deform[{i}]"),
                "is a surface deformation: it moves a mesh's vertices, not points of space, so it has no tangent here",
            ));
        }
        let mut root = tree(self)?;
        let mut base = Vec::with_capacity(direction.len());
        for &(path, d) in direction {
            if !d.is_finite() {
                return Err(ParamError::invalid(path, format!("its direction must be finite, got {d}")));
            }
            base.push(*float_at(&mut root, path)?);
        }
        let built = self.build()?;
        let moving: Vec<usize> = (0..direction.len()).filter(|&i| direction[i].1 != 0.0).collect();
        if moving.is_empty() {
            return Ok(vec![DVec3::ZERO; points.len()]);
        }
        // Evaluates the recipe with every field moved by t times its direction.
        let at = |t: f64| -> Result<Vec<DVec3>, ParamError> {
            let f = moved(&root, direction, &base, t)?;
            crate::apply_checked(&f, points).map_err(|e| {
                ParamError::invalid(direction[moving[0]].0, format!("moved by {t:e} along the direction: {e}"))
            })
        };
        let step = |scale: &dyn Fn(f64) -> f64| {
            moving.iter().map(|&i| FIRST_STEP * scale(base[i]) / direction[i].1.abs()).fold(f64::INFINITY, f64::min)
        };
        let absolute = step(&|v: f64| v.abs().max(1.0));
        let relative = step(&|v: f64| v.abs());
        let diff = |a: &[DVec3], b: &[DVec3], over: f64| -> Vec<DVec3> {
            a.iter().zip(b).map(|(p, q)| (*p - *q) / over).collect()
        };
        let combine = |a: &[DVec3], b: &[DVec3], k: f64| -> Vec<DVec3> {
            a.iter().zip(b).map(|(fine, coarse)| (*fine * k - *coarse) / (k - 1.0)).collect()
        };
        // The tableau's last two levels differ by about the first's error:
        // the estimate that picks between the two steps.
        let estimate =
            |a: &[DVec3], b: &[DVec3]| a.iter().zip(b).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0, f64::max);
        let central = |h: f64| -> Result<(Vec<DVec3>, f64), ParamError> {
            let d = [h, h / 2.0, h / 4.0]
                .iter()
                .map(|&t| Ok(diff(&at(t)?, &at(-t)?, 2.0 * t)))
                .collect::<Result<Vec<_>, ParamError>>()?;
            let r1 = [combine(&d[1], &d[0], 4.0), combine(&d[2], &d[1], 4.0)];
            let r2 = combine(&r1[1], &r1[0], 16.0);
            let e = estimate(&r2, &r1[1]);
            Ok((r2, e))
        };
        let forward = |h: f64| -> Result<(Vec<DVec3>, f64), ParamError> {
            // The recipe as given: built once above.
            let f0 = crate::apply_checked(&built, points)
                .map_err(|e| ParamError::invalid(direction[moving[0]].0, e.to_string()))?;
            let mut d = [h, h / 2.0, h / 4.0, h / 8.0]
                .iter()
                .map(|&t| Ok(diff(&at(t)?, &f0, t)))
                .collect::<Result<Vec<_>, ParamError>>()?;
            // Error terms in h, h², h³ cancelled in turn.
            let mut e = 0.0;
            for k in [2.0, 4.0, 8.0] {
                let next: Vec<Vec<DVec3>> = d.windows(2).map(|w| combine(&w[1], &w[0], k)).collect();
                e = estimate(&next[next.len() - 1], &d[d.len() - 1]);
                d = next;
            }
            Ok((d.swap_remove(0), e))
        };
        // The absolute step suits a coordinate near 0, the relative one a
        // small length; where both are candidates the better estimate wins.
        let candidates: Vec<f64> =
            [absolute, relative].into_iter().filter(|h| *h > 0.0 && h.is_finite()).fold(Vec::new(), |mut v, h| {
                if !v.contains(&h) {
                    v.push(h);
                }
                v
            });
        // Central where both sides build, else forward on the side that does.
        let mut best: Option<(Vec<DVec3>, f64)> = None;
        let mut failed = None;
        for &h in &candidates {
            match central(h).or_else(|_| forward(h)).or_else(|_| forward(-h)) {
                Ok(tried) => {
                    if best.as_ref().is_none_or(|b| tried.1 < b.1) {
                        best = Some(tried);
                    }
                }
                Err(e) => failed = Some(e),
            }
        }
        best.map(|b| b.0).ok_or_else(|| {
            failed.unwrap_or_else(|| {
                ParamError::invalid(direction[moving[0]].0, "has no step to differentiate with (a zero direction?)")
            })
        })
    }
}

/// The recipe of `root` with its fields moved by `t` along `direction` from
/// their values `base`, built.
fn moved(
    root: &toml::Value,
    direction: &[(&str, f64)],
    base: &[f64],
    t: f64,
) -> Result<crate::combine::Compose, ParamError> {
    let mut r = root.clone();
    for (&(path, d), &v) in direction.iter().zip(base) {
        *float_at(&mut r, path)? = v + t * d;
    }
    from_tree(r)?.build()
}

fn from_tree(root: toml::Value) -> Result<Recipe, ParamError> {
    root.try_into().map_err(|e: toml::de::Error| ParamError::invalid("deform", e.message().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recipe::Spec;
    use crate::Deformation;

    const TWIST: &str = "[[deform]]\nkind = \"twist\"\nrange = [-1.0, 1.0]\nangle_deg = 120.0\n";

    fn points() -> Vec<DVec3> {
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut r = move || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 3.0 - 1.5
        };
        (0..64).map(|_| DVec3::new(r(), r(), r())).collect()
    }

    #[test]
    fn fields_are_listed_with_their_paths_and_set_by_them() {
        let r = Recipe::from_toml(TWIST).unwrap();
        let f = r.fields().unwrap();
        let paths: Vec<&str> = f.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(paths, ["deform[0].angle_deg", "deform[0].range[0]", "deform[0].range[1]"]);
        assert_eq!(f[0].value, 120.0);
        let moved = r.with_fields(&[("deform[0].range[1]", 2.0), ("deform[0].angle_deg", 30.0)]).unwrap();
        let Spec::Twist(t) = &moved.deform[0] else { panic!("{moved:?}") };
        assert_eq!((t.range, t.angle_deg), ([-1.0, 2.0], 30.0));
        // The original is left as it was.
        assert_eq!(r.fields().unwrap()[0].value, 120.0);
    }

    #[test]
    fn a_path_that_names_no_float_field_is_refused_by_name() {
        let r = Recipe::from_toml(TWIST).unwrap();
        for (path, says) in [
            ("deform[0].radius", "no such field"),
            ("deform[1].angle_deg", "no such field"),
            ("deform[0].axis", "not a number"),
            ("deform[0].range", "not a number"),
            ("deform[0]range", "preceded by `.`"),
            ("deform[x].angle_deg", "whole number"),
            ("angle_deg", "starts with `deform[i].`"),
            ("deform[0].range[0", "unclosed"),
        ] {
            let e = r.with_fields(&[(path, 1.0)]).unwrap_err().to_string();
            assert!(e.contains(path) && e.contains(says), "{path}: {e}");
            assert!(r.tangent(&points(), &[(path, 1.0)]).is_err(), "{path}");
        }
        let sfd = Recipe::from_toml(include_str!("../../../../examples/recipes/sfd.toml")).unwrap();
        let e = sfd.with_fields(&[("deform[0].steps", 5.0)]).unwrap_err().to_string();
        assert!(e.contains("deform[0].steps") && e.contains("whole number"), "{e}");
        let e = r.tangent(&points(), &[("deform[0].angle_deg", f64::NAN)]).unwrap_err().to_string();
        assert!(e.contains("finite"), "{e}");
    }

    #[test]
    fn the_twist_tangent_in_its_angle_is_the_rotation_rate() {
        // x' = R_z(θ(z)) x with θ = angle · s(z), s = (z − z0)/(z1 − z0)
        // clamped to [0, 1]: ∂x'/∂angle = s(z) · π/180 · ẑ × x'.
        let r = Recipe::from_toml(TWIST).unwrap();
        let pts = points();
        let f = r.build().unwrap();
        let t = r.tangent(&pts, &[("deform[0].angle_deg", 1.0)]).unwrap();
        for (p, d) in pts.iter().zip(&t) {
            let s = ((p.z + 1.0) / 2.0).clamp(0.0, 1.0);
            let exact = DVec3::Z.cross(f.apply(*p)) * (s * std::f64::consts::PI / 180.0);
            assert!((*d - exact).length() <= 1e-11 * exact.length().max(1e-3), "{p}: {d} against {exact}");
        }
        // Twice the direction, twice the tangent; no direction, none.
        let t2 = r.tangent(&pts, &[("deform[0].angle_deg", 2.0)]).unwrap();
        assert!(t.iter().zip(&t2).all(|(a, b)| (*a * 2.0 - *b).length() <= 1e-12 * b.length().max(1e-3)));
        assert!(r.tangent(&pts, &[("deform[0].angle_deg", 0.0)]).unwrap().iter().all(|d| *d == DVec3::ZERO));
    }

    #[test]
    fn the_ffd_tangent_in_a_moved_control_point_is_its_exact_weight() {
        // Moving control point q's world position along e_c moves each point
        // by W_q(x) e_c (the FFD is linear in its control points).
        let text = "[[deform]]\nkind = \"ffd\"\norigin = [-1.0, -1.0, -1.0]\nlengths = [2.0, 2.0, 2.0]\ncontrol_points = [5, 4, 4]\nbasis = \"bspline\"\nmoved = [[1.0, 1.0, 1.0, -0.2, 0.3, 0.1], [2.0, 0.0, 2.0, 0.5, -0.9, 1.2]]\n";
        let r = Recipe::from_toml(text).unwrap();
        let f = r.build().unwrap();
        let lin = f.as_linear().unwrap();
        let q = (2 * 4) * 4 + 2; // (i, j, k) = (2, 0, 2)
        let pts = points();
        for c in 0..3 {
            let path = format!("deform[0].moved[1][{}]", 3 + c);
            let t = r.tangent(&pts, &[(&path, 1.0)]).unwrap();
            for (p, d) in pts.iter().zip(&t) {
                let mut w = Vec::new();
                lin.weights(*p, &mut w);
                let wq = w.iter().find(|e| e.0 as usize == q).map_or(0.0, |e| e.1);
                let exact = DVec3::AXES[c] * wq;
                assert!((*d - exact).length() <= 1e-10, "{path} at {p}: {d} against {exact}");
            }
        }
        // An index is a whole number: the recipe does not build off it.
        let e = r.tangent(&pts, &[("deform[0].moved[0][0]", 1.0)]).unwrap_err().to_string();
        assert!(e.contains("deform[0].moved[0][0]") || e.contains("moved[0]"), "{e}");
    }

    #[test]
    fn a_small_field_is_differentiated_with_a_step_to_its_scale() {
        // A twist over [0, 1e-3]: a step of 2⁻¹² would move z1 by a quarter
        // of the range; the step relative to z1 is the one chosen.
        let r = Recipe::from_toml("[[deform]]\nkind = \"twist\"\nrange = [0.0, 1e-3]\nangle_deg = 90.0\n").unwrap();
        let pts = points();
        // θ = angle (z − z0)/(z1 − z0): ∂θ/∂z1 = −angle (z − z0)/(z1 − z0)² inside.
        let pts: Vec<DVec3> = pts.iter().map(|p| DVec3::new(p.x, p.y, (p.z + 1.5) / 3.0 * 1e-3)).collect();
        let t = r.tangent(&pts, &[("deform[0].range[1]", 1.0)]).unwrap();
        let f = r.build().unwrap();
        for (p, d) in pts.iter().zip(&t) {
            if !(0.01e-3..0.99e-3).contains(&p.z) {
                continue;
            }
            let exact = DVec3::Z.cross(f.apply(*p)) * (-90f64.to_radians() * p.z / 1e-6);
            assert!((*d - exact).length() <= 1e-9 * exact.length().max(1e-3), "{p}: {d} against {exact}");
        }
    }

    #[test]
    fn a_field_at_the_edge_of_its_range_is_differentiated_one_sided() {
        // A taper's scale may not be negative: at 0 only the forward side
        // builds. r(z) = r0 + (r1 − r0) s(z), so ∂x'/∂r1 = s(z) (x, y, 0).
        let r = Recipe::from_toml("[[deform]]\nkind = \"taper\"\nrange = [-1.0, 1.0]\nscale = [1.0, 0.0]\n").unwrap();
        let pts = points();
        let t = r.tangent(&pts, &[("deform[0].scale[1]", 1.0)]).unwrap();
        for (p, d) in pts.iter().zip(&t) {
            let s = ((p.z + 1.0) / 2.0).clamp(0.0, 1.0);
            let exact = DVec3::new(p.x, p.y, 0.0) * s;
            assert!((*d - exact).length() <= 1e-9, "{p}: {d} against {exact}");
        }
        // Backwards along the direction is the other side, which builds too.
        let back = r.tangent(&pts, &[("deform[0].scale[1]", -1.0)]).unwrap();
        assert!(t.iter().zip(&back).all(|(a, b)| (*a + *b).length() <= 1e-9));
    }

    #[test]
    fn a_surface_deformation_has_no_tangent() {
        let r = Recipe::from_toml(include_str!("../../../../examples/recipes/sfd.toml")).unwrap();
        let e = r.tangent(&points(), &[("deform[0].lambda", 1.0)]).unwrap_err().to_string();
        assert!(e.contains("deform[0]") && e.contains("surface deformation"), "{e}");
    }
}
