//! Chang and Rockwood's generalized de Casteljau deformation (survey §2.2.1,
//! eq. 13–14, figures 11–12; Chang and Rockwood 1994).
//!
//! The part [z0, z1] of the z axis is cut at the n + 1 evenly spaced knots
//! z_i = z0 + i h, h = (z1 − z0)/n. The artist places a frame (c_i, u_i, v_i)
//! at each knot: the knot's new position c_i and two handles; the third axis
//! is w_i = c_{i+1} − c_i, so the last knot needs no handles (figure 11). With
//! the affine map of eq. 13, M_i (x, y, t) = c_i + x u_i + y v_i + t w_i, a
//! point p = (x, y, z) at t = (z − z0)/(z1 − z0) goes to f_0^{n−1}(p), where
//!
//! * **points** (eq. 14): f_i^0 = M_i (x, y, t) and
//!   f_i^j = (1 − t) f_i^{j−1} + t f_{i+1}^{j−1};
//! * **rigid maps** (the original recursion on affine maps): the knots' maps
//!   themselves are interpolated, A_i^0 = N_i = (c_i; u_i, v_i, u_i × v_i) for
//!   i = 0 … n, A_i^j = exp(t log(A_{i+1}^{j−1} (A_i^{j−1})⁻¹)) A_i^{j−1}, and
//!   f = A_0^n (x, y, 0). Blending affine maps *linearly* would give eq. 14
//!   again (the image is linear in the map), so the recursion is reconstructed
//!   on the geodesics of rigid motions (screws, eq. 69–71); it needs every
//!   frame to be a rigid motion of the first, and uses the last knot's
//!   handles too.
//!
//! Both reduce to the classic de Casteljau algorithm on the axis (x = y = 0:
//! for eq. 14 the Bézier curve of degree n of the c_i; for the rigid maps the
//! curve the screws sweep), and both are the identity at rest (c_i = (0, 0,
//! z_i), u_i = e_x, v_i = e_y). Which Barr deformations come out *exactly*
//! (checked in tests to 1e-9): eq. 14 gives linear tapers (any polynomial
//! scaling of the handles), the rigid recursion twists (frames turned about
//! e_z) and bends (frames turned about a line parallel to e_y through the
//! centre of curvature: Barr's circular arc). Eq. 14 only approximates the
//! last two, its handles being polynomial in t. Beyond [z0, z1] space follows
//! the end maps along the axis's end tangent, as Barr's bend does.
//!
//! **Speed of the rigid recursion.** Its map A_0^n depends on t alone, and
//! each point needs n(n + 1)/2 screw logarithms and exponentials of it. So
//! the columns that a point uses, A_0^n(t) applied to e_x, e_y and the
//! origin, are tabulated when the deformation is built: piecewise Chebyshev
//! series of degree [`DEGREE`] on 2^k equal intervals of [0, 1], k the least
//! for which the series agree with the recursion to 10⁻¹³ of the frames'
//! size at 6 points between the nodes of every interval (the map is analytic
//! in t: the screws avoid half turns). Each interval's series is stored in
//! the power basis of its local x ∈ [−1, 1] (converted from Chebyshev's,
//! a few ulps at this degree; the fit is checked in that form), and a point
//! costs Horner's rule for 9 polynomials, their rows padded to 16 so that
//! the chunk kernel runs them in whole vectors (`math::simd`). The degree is
//! low (5) and the intervals many: Horner's cost grows with the degree and
//! the table stays small (the example's 32 intervals of 6 × 16 coefficients
//! are 24 KiB, fitted in 1 ms).
//! `spacewarp bench --recipe examples/recipes/chang_rockwood_rigid.toml`,
//! 10⁶ points, 2 threads, AVX-512: 31 ms with Clenshaw at degree 12, 17.5
//! at degree 7 in the power basis, 15.8 at degree 5 — 2.7× Barr's bend
//! (5.9 ms) in the same run. Where no k ≤ 12 reaches the tolerance the
//! recursion itself is evaluated per point ([`ChangRockwood::is_tabulated`]).

use crate::error::{finite, finite3, interval};
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::screw::Affine;
use crate::placement::{frame_of, placed, Axis, PlacementParams};
use crate::spec::{default_one, default_range};
use crate::{Deformation, ParamError};
use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The most knots a deformation takes (the recursion is quadratic in them).
pub const MAX_KNOTS: usize = 64;

/// Which de Casteljau recursion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Recursion {
    /// Eq. 14, on points.
    #[default]
    Points,
    /// On rigid maps, by screw interpolation.
    RigidMaps,
}

/// One knot's frame: where the knot goes and its two handles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnotFrame {
    /// c_i.
    pub center: DVec3,
    /// u_i, the image of e_x.
    pub u: DVec3,
    /// v_i, the image of e_y.
    pub v: DVec3,
}

impl KnotFrame {
    /// The rest frame of knot z.
    #[must_use]
    pub fn rest(z: f64) -> Self {
        Self { center: DVec3::new(0.0, 0.0, z), u: DVec3::X, v: DVec3::Y }
    }
}

/// The degree of the rigid recursion's Chebyshev series.
pub const DEGREE: usize = 5;

/// A validated Chang–Rockwood deformation.
#[derive(Clone, Debug, PartialEq)]
pub struct ChangRockwood {
    z0: f64,
    length: f64,
    /// Eq. 14's M_0 … M_{n−1}, or the rigid recursion's N_0 … N_n.
    maps: Vec<Affine>,
    recursion: Recursion,
    /// The rigid recursion's A_0^n(t) e_x, A_0^n(t) e_y and A_0^n(t) 0 as Chebyshev series.
    table: Option<Table>,
}

/// Piecewise Chebyshev series of degree [`DEGREE`] of 9 functions of t on
/// equal intervals of [0, 1].
#[derive(Clone, Debug, PartialEq)]
struct Table {
    intervals: usize,
    /// Per interval, DEGREE + 1 power-basis coefficients of the 9
    /// functions, padded with zeros to 16 (two whole vectors of 8, which the
    /// compiler vectorises; 9 it does not).
    coefficients: Vec<[[f64; PADDED]; DEGREE + 1]>,
}

impl Table {
    /// The series of `f` on 2^k intervals for the least k ≤ 12 at which
    /// they agree with `f` to `tolerance` between the nodes; `None` beyond.
    fn fit(f: impl Fn(f64) -> [f64; 9] + Sync, tolerance: f64) -> Option<Self> {
        use rayon::prelude::*;
        let m = DEGREE + 1;
        let nodes: Vec<f64> =
            (0..m).map(|k| crate::math::real::cos(std::f64::consts::PI * (k as f64 + 0.5) / m as f64)).collect();
        for k in 2..=12 {
            let intervals = 1usize << k;
            let fitted: Option<Vec<[[f64; PADDED]; DEGREE + 1]>> = (0..intervals)
                .into_par_iter()
                .map(|i| {
                    let at = |x: f64| (i as f64 + 0.5 * (x + 1.0)) / intervals as f64;
                    let values: Vec<[f64; 9]> = nodes.iter().map(|&x| f(at(x))).collect();
                    let mut c = [[0.0; 9]; DEGREE + 1];
                    for (j, cj) in c.iter_mut().enumerate() {
                        for (k, v) in values.iter().enumerate() {
                            let w =
                                crate::math::real::cos(std::f64::consts::PI * j as f64 * (k as f64 + 0.5) / m as f64);
                            for (slot, vi) in cj.iter_mut().zip(v) {
                                *slot += w * vi;
                            }
                        }
                        let scale = if j == 0 { 1.0 / m as f64 } else { 2.0 / m as f64 };
                        cj.iter_mut().for_each(|x| *x *= scale);
                    }
                    let a = monomial(&c).map(|am| std::array::from_fn(|k| if k < 9 { am[k] } else { 0.0 }));
                    let ok = (0..6).all(|q| {
                        let x = -1.0 + (2.0 * q as f64 + 1.0) / 6.0;
                        let (want, got) = (f(at(x)), horner(&a, x));
                        want.iter().zip(&got).all(|(a, b)| (a - b).abs() <= tolerance)
                    });
                    ok.then_some(a)
                })
                .collect();
            if let Some(coefficients) = fitted {
                return Some(Self { intervals, coefficients });
            }
        }
        None
    }

    /// The 9 functions at t ∈ [0, 1] (and 7 zeros).
    #[inline(always)]
    fn eval(&self, t: f64) -> [f64; PADDED] {
        let u = t * self.intervals as f64;
        let i = (u as usize).min(self.intervals - 1);
        horner(&self.coefficients[i], 2.0 * (u - i as f64) - 1.0)
    }
}

/// The power-basis coefficients of Σ c_j T_j(x) (T_{j+1} = 2x T_j − T_{j−1}):
/// on x ∈ [−1, 1] at this degree the conversion loses a few ulps, and Horner's
/// rule then costs half of Clenshaw's recurrence.
fn monomial(c: &[[f64; 9]; DEGREE + 1]) -> [[f64; 9]; DEGREE + 1] {
    let mut a = [[0.0; 9]; DEGREE + 1];
    // The power coefficients of T_{j−1} and T_j.
    let (mut prev, mut cur) = ([0.0; DEGREE + 1], [0.0; DEGREE + 1]);
    prev[0] = 1.0;
    cur[1] = 1.0;
    for (j, cj) in c.iter().enumerate() {
        let t = if j == 0 { prev } else { cur };
        for (am, tm) in a.iter_mut().zip(t) {
            for (slot, ck) in am.iter_mut().zip(cj) {
                *slot += ck * tm;
            }
        }
        if j >= 1 {
            let mut next = [0.0; DEGREE + 1];
            for m in 0..=DEGREE {
                next[m] = if m > 0 { 2.0 * cur[m - 1] } else { 0.0 } - prev[m];
            }
            (prev, cur) = (cur, next);
        }
    }
    a
}

/// The table's row width: the 9 functions and 7 zeros.
const PADDED: usize = 16;

/// Σ a_m x^m for each function of a row, by Horner's rule.
#[inline(always)]
fn horner(a: &[[f64; PADDED]; DEGREE + 1], x: f64) -> [f64; PADDED] {
    let mut acc = a[DEGREE];
    for am in a[..DEGREE].iter().rev() {
        for (s, c) in acc.iter_mut().zip(am) {
            *s = *s * x + c;
        }
    }
    acc
}

impl ChangRockwood {
    /// The deformation of [z0, z1] by `frames` (n + 1 ≥ 2 of them; the last one's handles are not used).
    ///
    /// # Errors
    /// Fewer than 2 or more than [`MAX_KNOTS`] frames, non-finite values, an
    /// empty range, a degenerate frame (handles and w_i coplanar,
    /// `frames[i]`), and for [`Recursion::RigidMaps`] a frame that is not a
    /// rigid motion of the first, or two consecutive frames a half turn apart.
    pub fn new(z0: f64, z1: f64, frames: &[KnotFrame], recursion: Recursion) -> Result<Self, ParamError> {
        let (z0, z1) = crate::error::interval("range", [z0, z1])?;
        if frames.len() < 2 || frames.len() > MAX_KNOTS {
            return Err(ParamError::out_of_range(
                "frames",
                frames.len() as f64,
                format!("2 to {MAX_KNOTS} knot frames"),
            ));
        }
        for (i, f) in frames.iter().enumerate() {
            let at = format!("frames[{i}]");
            crate::error::finite3(&format!("{at}.center"), f.center.to_array())?;
            crate::error::finite3(&format!("{at}.u"), f.u.to_array())?;
            crate::error::finite3(&format!("{at}.v"), f.v.to_array())?;
        }
        let maps: Vec<Affine> = match recursion {
            Recursion::Points => frames
                .windows(2)
                .map(|w| Affine {
                    linear: DMat3::from_cols(w[0].u, w[0].v, w[1].center - w[0].center),
                    translation: w[0].center,
                })
                .collect(),
            Recursion::RigidMaps => frames
                .iter()
                .map(|f| Affine { linear: DMat3::from_cols(f.u, f.v, f.u.cross(f.v)), translation: f.center })
                .collect(),
        };
        let scale = frames.iter().map(|f| f.center.length() + f.u.length() + f.v.length()).fold(z1 - z0, f64::max);
        for (i, m) in maps.iter().enumerate() {
            if m.linear.determinant().abs() <= 1e-12 * scale * scale * scale {
                return Err(ParamError::invalid(&format!("frames[{i}]"), "the handles u, v and the axis are coplanar"));
            }
        }
        if recursion == Recursion::RigidMaps {
            let first_inv = maps[0].linear.inverse();
            for (i, m) in maps.iter().enumerate().skip(1) {
                let r = m.linear * first_inv;
                if !crate::math::rotation::is_rotation(r, 1e-9) {
                    return Err(ParamError::invalid(
                        &format!("frames[{i}]"),
                        "the rigid-map recursion needs every frame (u, v) to be a rotation of the first; use the point recursion",
                    ));
                }
                if maps[i - 1].screw_toward(m, 0.5).is_none() {
                    return Err(ParamError::invalid(
                        &format!("frames[{i}]"),
                        "a half turn from the previous frame: the interpolating screw is not unique",
                    ));
                }
            }
        }
        let mut f = Self { z0, length: z1 - z0, maps, recursion, table: None };
        if recursion == Recursion::RigidMaps {
            let columns = |t: f64| {
                let a = f.rigid_map(t);
                let (u, v, c) = (a.linear.x_axis, a.linear.y_axis, a.translation);
                [u.x, u.y, u.z, v.x, v.y, v.z, c.x, c.y, c.z]
            };
            f.table = Table::fit(columns, 1e-13 * scale);
        }
        Ok(f)
    }

    /// Whether the rigid recursion is evaluated from its tables (see the module's doc).
    #[must_use]
    pub fn is_tabulated(&self) -> bool {
        self.table.is_some()
    }

    /// The rigid recursion's A_0^n at t ∈ [0, 1], by the recursion itself.
    fn rigid_map(&self, t: f64) -> Affine {
        let mut level = self.maps.clone();
        let n = level.len();
        for j in 1..n {
            for i in 0..n - j {
                level[i] = match level[i].screw_toward(&level[i + 1], t) {
                    Some(m) => m,
                    // Only a numerical half turn gets here: blend the maps linearly.
                    None => Affine {
                        linear: level[i].linear * (1.0 - t) + level[i + 1].linear * t,
                        translation: level[i].translation * (1.0 - t) + level[i + 1].translation * t,
                    },
                };
            }
        }
        level[0]
    }

    /// The rigid recursion's image of (x, y) at t by the recursion itself,
    /// not the tables: the reference the tables are checked against.
    #[must_use]
    pub fn rigid_exact(&self, x: f64, y: f64, t: f64) -> DVec3 {
        self.rigid_map(t.clamp(0.0, 1.0)).apply(DVec3::new(x, y, 0.0))
    }

    /// The deformation with n + 1 rest frames: the identity.
    ///
    /// # Errors
    /// As [`ChangRockwood::new`].
    pub fn rest(z0: f64, z1: f64, knots: usize, recursion: Recursion) -> Result<Self, ParamError> {
        let n = knots.max(2) - 1;
        let frames: Vec<KnotFrame> = (0..=n).map(|i| KnotFrame::rest(z0 + (z1 - z0) * i as f64 / n as f64)).collect();
        Self::new(z0, z1, &frames, recursion)
    }

    /// The image of (x, y) at the axis parameter t ∈ [0, 1].
    #[inline(always)]
    fn inside(&self, x: f64, y: f64, t: f64) -> DVec3 {
        let local = DVec3::new(x, y, t);
        match self.recursion {
            Recursion::Points => {
                let mut level = [DVec3::ZERO; MAX_KNOTS];
                let n = self.maps.len();
                for (slot, m) in level.iter_mut().zip(&self.maps) {
                    *slot = m.apply(local);
                }
                for j in 1..n {
                    for i in 0..n - j {
                        level[i] = level[i] * (1.0 - t) + level[i + 1] * t;
                    }
                }
                level[0]
            }
            Recursion::RigidMaps => match &self.table {
                Some(table) => {
                    let c = table.eval(t);
                    DVec3::new(c[0], c[1], c[2]) * x + DVec3::new(c[3], c[4], c[5]) * y + DVec3::new(c[6], c[7], c[8])
                }
                None => self.rigid_map(t).apply(DVec3::new(x, y, 0.0)),
            },
        }
    }
}

impl ChangRockwood {
    /// The point's image (see [`Deformation::apply`]), inlined into the chunk kernel.
    #[inline(always)]
    fn map(&self, p: DVec3) -> DVec3 {
        let t = (p.z - self.z0) / self.length;
        let tc = t.clamp(0.0, 1.0);
        let q = self.inside(p.x, p.y, tc);
        if t == tc {
            return q;
        }
        // Beyond the range, along the axis's end tangent: eq. 14's n w per unit t (the Bézier end derivative);
        // the rigid recursion ends on N_0 or N_n, whose third axis is the unit tangent.
        let end = if t < 0.0 { &self.maps[0] } else { &self.maps[self.maps.len() - 1] };
        let per_t = match self.recursion {
            Recursion::Points => self.maps.len() as f64,
            Recursion::RigidMaps => self.length,
        };
        q + end.linear.z_axis * (per_t * (t - tc))
    }
}

impl Deformation for ChangRockwood {
    fn apply(&self, p: DVec3) -> DVec3 {
        self.map(p)
    }

    fn apply_chunk(&self, points: &mut [DVec3]) {
        if self.table.is_some() {
            crate::math::simd::dispatch(RigidChunk { f: self, points });
        } else {
            points.iter_mut().for_each(|p| *p = self.map(*p));
        }
    }
}

crate::math::simd::kernel!(
    /// The tabulated rigid recursion on a chunk, compiled for the CPU.
    RigidChunk<'a> { f: &'a ChangRockwood, points: &'a mut [DVec3] } => {
        if let Some(table) = &f.table {
            rigid_by_interval(f, table, points);
        }
    }
);

/// The tabulated rigid recursion on a chunk, a table interval at a time:
/// each point's interval and parameter as [`Table::eval`] finds them (in
/// lanes), the points grouped by interval (a counting sort), then each
/// group's 9 series by Horner's rule across [`GROUP`] points, whose
/// coefficients are then the same for every lane. Each point gets
/// [`ChangRockwood::map`]'s operations, so its bits (tested).
#[inline(always)]
fn rigid_by_interval(f: &ChangRockwood, table: &Table, points: &mut [DVec3]) {
    let n = table.intervals;
    let len = points.len();
    let (mut interval, mut xs, mut ts) = (vec![0u32; len], vec![0.0; len], vec![0.0; len]);
    for (((p, i), x), t) in points.iter().zip(&mut interval).zip(&mut xs).zip(&mut ts) {
        *t = (p.z - f.z0) / f.length;
        let u = t.clamp(0.0, 1.0) * n as f64;
        let k = (u as usize).min(n - 1);
        (*i, *x) = (k as u32, 2.0 * (u - k as f64) - 1.0);
    }
    let mut start = vec![0usize; n + 1];
    for &i in &interval {
        start[i as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    let mut order = vec![0u32; len];
    let mut next = start.clone();
    for (at, &i) in interval.iter().enumerate() {
        order[next[i as usize]] = at as u32;
        next[i as usize] += 1;
    }
    let (first, last) = (&f.maps[0].linear.z_axis, &f.maps[f.maps.len() - 1].linear.z_axis);
    let per_t = match f.recursion {
        Recursion::Points => f.maps.len() as f64,
        Recursion::RigidMaps => f.length,
    };
    for k in 0..n {
        let a = &table.coefficients[k];
        for group in order[start[k]..start[k + 1]].chunks(GROUP) {
            let (mut x, mut px, mut py, mut t) = ([0.0; GROUP], [0.0; GROUP], [0.0; GROUP], [0.0; GROUP]);
            for (lane, &at) in group.iter().enumerate() {
                let at = at as usize;
                (x[lane], px[lane], py[lane], t[lane]) = (xs[at], points[at].x, points[at].y, ts[at]);
            }
            // horner's steps for the 9 functions across the lanes.
            let mut c = [[0.0; GROUP]; 9];
            for (cj, &top) in c.iter_mut().zip(&a[DEGREE]) {
                *cj = [top; GROUP];
            }
            for am in a[..DEGREE].iter().rev() {
                for (cj, &coefficient) in c.iter_mut().zip(am) {
                    for (s, &xl) in cj.iter_mut().zip(&x) {
                        *s = *s * xl + coefficient;
                    }
                }
            }
            let mut q = [[0.0; GROUP]; 3];
            for lane in 0..GROUP {
                let tc = t[lane].clamp(0.0, 1.0);
                // c_u x + c_v y + c_0, then along the end tangent beyond the range (map's).
                let beyond = per_t * (t[lane] - tc);
                let end = if t[lane] < 0.0 { first } else { last };
                for (axis, qa) in q.iter_mut().enumerate() {
                    let inside = c[axis][lane] * px[lane] + c[3 + axis][lane] * py[lane] + c[6 + axis][lane];
                    qa[lane] = if t[lane] == tc { inside } else { inside + end[axis] * beyond };
                }
            }
            for (lane, &at) in group.iter().enumerate() {
                points[at as usize] = DVec3::new(q[0][lane], q[1][lane], q[2][lane]);
            }
        }
    }
}

/// Points evaluated together by [`rigid_by_interval`].
const GROUP: usize = 16;

/// One knot frame of a Chang–Rockwood deformation: where the knot goes, and
/// its handles, given or as a turned and scaled rest frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct KnotFrameSpec {
    /// The knot's new position c_i.
    pub center: [f64; 3],
    /// The handle u_i (the image of e_x); default e_x turned and scaled as below.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u: Option<[f64; 3]>,
    /// The handle v_i (the image of e_y); default e_y turned and scaled as below.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<[f64; 3]>,
    /// Axis of a rotation of the rest handles (default e_z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_axis: Option<[f64; 3]>,
    /// Angle of that rotation in degrees (default 0).
    #[serde(default)]
    pub rotation_deg: f64,
    /// Scale of the rest handles (default 1).
    #[serde(default = "default_one")]
    pub scale: f64,
}

/// Which recursion of Chang and Rockwood.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RecursionName {
    /// Eq. 14 on points: exact linear tapers, the last knot needs no handles.
    #[default]
    Points,
    /// On rigid maps by screw interpolation: exact Barr twists and bends.
    RigidMaps,
}

/// Parameters of `kind = "chang_rockwood"` (survey §2.2.1, eq. 13–14).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChangRockwoodSpec {
    /// The axis (default "z").
    #[serde(default)]
    pub axis: Axis,
    /// [z0, z1]: the part of the axis the knots divide evenly (default [0, 1]).
    #[serde(default = "default_range")]
    pub range: [f64; 2],
    /// The frames at the n + 1 knots z0 + i (z1 − z0)/n, first to last.
    pub frames: Vec<KnotFrameSpec>,
    /// "points" (default) or "rigid_maps".
    #[serde(default)]
    pub recursion: RecursionName,
    /// Where the canonical frame goes (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<PlacementParams>,
}

impl ChangRockwoodSpec {
    /// The placed deformation.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<Box<dyn Deformation>, ParamError> {
        let (z0, z1) = interval("range", self.range)?;
        let frames = self
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let at = format!("frames[{i}]");
                let axis = match f.rotation_axis {
                    Some(a) => crate::error::direction(&format!("{at}.rotation_axis"), a)?,
                    None => DVec3::Z,
                };
                let angle = finite(&format!("{at}.rotation_deg"), f.rotation_deg)?.to_radians();
                let scale = finite(&format!("{at}.scale"), f.scale)?;
                let r = crate::math::rotation::about_axis(axis, angle) * scale;
                let handle = |given: Option<[f64; 3]>, rest: DVec3, name: &str| match given {
                    Some(h) => finite3(&format!("{at}.{name}"), h),
                    None => Ok(r * rest),
                };
                Ok(KnotFrame {
                    center: finite3(&format!("{at}.center"), f.center)?,
                    u: handle(f.u, DVec3::X, "u")?,
                    v: handle(f.v, DVec3::Y, "v")?,
                })
            })
            .collect::<Result<Vec<_>, ParamError>>()?;
        let recursion = match self.recursion {
            RecursionName::Points => Recursion::Points,
            RecursionName::RigidMaps => Recursion::RigidMaps,
        };
        placed(self.axis, self.placement.as_ref(), Box::new(ChangRockwood::new(z0, z1, &frames, recursion)?))
    }
}

impl KindSpec for ChangRockwoodSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        self.technique()
    }
    fn handles(&self) -> Vec<Handle> {
        // The rest axis; the knots' control polygon and their handles after.
        let f = frame_of(self.axis, self.placement.as_ref()).unwrap_or_default();
        let rest: Vec<DVec3> = self.range.iter().map(|z| f.to_world(DVec3::new(0.0, 0.0, *z))).collect();
        let centers: Vec<DVec3> = self.frames.iter().map(|k| f.to_world(DVec3::from_array(k.center))).collect();
        let mut h = vec![
            Handle::new(Role::Reference, Shape::Polyline(rest), "range"),
            Handle::new(Role::Deformed, Shape::Polyline(centers), "frames"),
        ];
        if let Ok(d) = self.technique() {
            // Each knot's handles, drawn as where the deformation takes a short step along e_x and e_y.
            let n = self.frames.len().max(2) - 1;
            let mut seg = Vec::new();
            for i in 0..=n {
                let z = self.range[0] + (self.range[1] - self.range[0]) * i as f64 / n as f64;
                let at = |x: f64, y: f64| d.apply(f.to_world(DVec3::new(x, y, z)));
                seg.push([at(0.0, 0.0), at(0.25, 0.0)]);
                seg.push([at(0.0, 0.0), at(0.0, 0.25)]);
            }
            h.push(Handle::new(Role::Deformed, Shape::Segments(seg), "frames"));
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rotation::about_axis;
    use crate::point::{bend::Bend, taper::Taper, twist::Twist};
    use crate::testing::cloud;

    fn knots(n: usize) -> Vec<f64> {
        (0..=n).map(|i| i as f64 / n as f64).collect()
    }

    #[test]
    fn rest_frames_are_the_identity_for_both_recursions() {
        for recursion in [Recursion::Points, Recursion::RigidMaps] {
            for n in [2, 3, 6] {
                let f = ChangRockwood::rest(-0.5, 1.5, n, recursion).unwrap();
                for p in cloud(300, DVec3::new(0.0, 0.0, 0.5), 1.5) {
                    assert!((f.apply(p) - p).length() < 1e-12, "{recursion:?}, {n} knots, {p:?}");
                }
            }
        }
    }

    #[test]
    fn the_axis_follows_the_bezier_curve_of_the_knots() {
        let c = [DVec3::ZERO, DVec3::new(0.5, 0.0, 0.3), DVec3::new(0.2, 0.4, 0.7), DVec3::new(0.0, 0.0, 1.0)];
        let frames: Vec<KnotFrame> = c.iter().map(|&center| KnotFrame { center, u: DVec3::X, v: DVec3::Y }).collect();
        let f = ChangRockwood::new(0.0, 1.0, &frames, Recursion::Points).unwrap();
        for k in 0..=20 {
            let t = f64::from(k) / 20.0;
            let s = 1.0 - t;
            let bezier = c[0] * s * s * s + c[1] * 3.0 * s * s * t + c[2] * 3.0 * s * t * t + c[3] * t * t * t;
            assert!((f.apply(DVec3::new(0.0, 0.0, t)) - bezier).length() < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn eq_14_reproduces_a_linear_barr_taper() {
        // Handles scaled linearly from 1 at z = 0 to 0.4 at z = 1 (degree n − 1 = 1 in the handles).
        let z = knots(2);
        let s = |z: f64| 1.0 - 0.6 * z;
        // With two handle frames (n = 2) the handles blend as (1 − t) u_0 + t u_1: u_1 = scale at t = 1.
        let frames = [
            KnotFrame { center: DVec3::ZERO, u: DVec3::X * s(0.0), v: DVec3::Y * s(0.0) },
            KnotFrame { center: DVec3::new(0.0, 0.0, z[1]), u: DVec3::X * s(1.0), v: DVec3::Y * s(1.0) },
            KnotFrame::rest(1.0),
        ];
        let f = ChangRockwood::new(0.0, 1.0, &frames, Recursion::Points).unwrap();
        let barr = Taper::new(0.0, 1.0, 1.0, 0.4, Default::default()).unwrap();
        for p in cloud(500, DVec3::new(0.0, 0.0, 0.5), 0.5) {
            assert!((f.apply(p) - barr.apply(p)).length() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn the_rigid_recursion_reproduces_a_barr_twist() {
        for n in [1, 3] {
            let angle = 1.2;
            let frames: Vec<KnotFrame> = knots(n)
                .iter()
                .map(|&z| {
                    let r = about_axis(DVec3::Z, angle * z);
                    KnotFrame { center: DVec3::new(0.0, 0.0, z), u: r * DVec3::X, v: r * DVec3::Y }
                })
                .collect();
            let f = ChangRockwood::new(0.0, 1.0, &frames, Recursion::RigidMaps).unwrap();
            let barr = Twist::new(0.0, 1.0, angle, Default::default()).unwrap();
            for p in cloud(500, DVec3::new(0.0, 0.0, 0.5), 0.7) {
                assert!((f.apply(p) - barr.apply(p)).length() < 1e-9, "{n}: {p:?}");
            }
            // Eq. 14 on the same frames only approximates it (polynomial handles).
            let poly = ChangRockwood::new(0.0, 1.0, &frames, Recursion::Points).unwrap();
            let worst = cloud(500, DVec3::new(0.0, 0.0, 0.5), 0.5)
                .into_iter()
                .map(|p| (poly.apply(p) - barr.apply(p)).length())
                .fold(0.0, f64::max);
            assert!(worst > 1e-4, "{worst}");
        }
    }

    #[test]
    fn the_rigid_recursion_reproduces_a_barr_bend() {
        // Barr's bend of [0, 1] by θ: the rest frame at z turns by θz about the line through the centre of
        // curvature (ρ, ·, 0), ρ = 1/θ, parallel to e_y.
        let theta = 1.5;
        let centre = DVec3::new(1.0 / theta, 0.0, 0.0);
        let barr = Bend::new(0.0, 1.0, theta).unwrap();
        for n in [1, 4] {
            let frames: Vec<KnotFrame> = knots(n)
                .iter()
                .map(|&z| {
                    let r = about_axis(DVec3::Y, theta * z);
                    KnotFrame { center: centre + r * (-centre), u: r * DVec3::X, v: DVec3::Y }
                })
                .collect();
            let f = ChangRockwood::new(0.0, 1.0, &frames, Recursion::RigidMaps).unwrap();
            for p in cloud(500, DVec3::new(0.0, 0.0, 0.5), 0.9) {
                assert!(
                    (f.apply(p) - barr.apply(p)).length() < 1e-9,
                    "{n}: {p:?}: {:?} vs {:?}",
                    f.apply(p),
                    barr.apply(p)
                );
            }
        }
    }

    #[test]
    fn the_tables_agree_with_the_recursion() {
        // The example's frames (twist and bend at once), and 6 knots turning fast.
        let turned = |i: usize, n: usize| {
            let a = i as f64 / n as f64;
            let r = about_axis(DVec3::new(0.3, -1.0, 0.4 * a).normalize(), 1.4 * a);
            KnotFrame { center: DVec3::new(0.6 * a * a, -0.3 * a, 2.0 * a), u: r * DVec3::X, v: r * DVec3::Y }
        };
        for n in [2, 5, 8] {
            let frames: Vec<KnotFrame> = (0..=n).map(|i| turned(i, n)).collect();
            let f = ChangRockwood::new(0.0, 2.0, &frames, Recursion::RigidMaps).unwrap();
            assert!(f.is_tabulated(), "{n} knots");
            for p in cloud(3000, DVec3::new(0.0, 0.0, 1.0), 1.0) {
                let exact = f.rigid_exact(p.x, p.y, p.z / 2.0);
                assert!((f.apply(p) - exact).length() < 1e-11, "{n} knots, {p}: {} vs {exact}", f.apply(p));
            }
        }
    }

    #[test]
    fn the_rigid_chunk_kernel_gives_the_same_bits_on_every_path() {
        let frames: Vec<KnotFrame> = (0..=4)
            .map(|i| {
                let a = f64::from(i) / 4.0;
                let r = about_axis(DVec3::new(0.5, -0.8, 0.2).normalize(), 1.2 * a);
                KnotFrame { center: DVec3::new(0.4 * a * a, 0.1 * a, 2.0 * a - 1.0), u: r * DVec3::X, v: r * DVec3::Y }
            })
            .collect();
        let f = ChangRockwood::new(-1.0, 1.0, &frames, Recursion::RigidMaps).unwrap();
        assert!(f.is_tabulated());
        // Inside the range and beyond both ends, and on the table's interval ends
        // (a chunk groups its points by interval).
        let mut points = cloud(2000, DVec3::ZERO, 1.5);
        points.extend((0..=64).map(|k| DVec3::new(0.3, -0.2, -1.0 + f64::from(k) / 32.0)));
        crate::math::simd::check_same_bits(&f, &points);
        let mut chunk = points.clone();
        f.apply_chunk(&mut chunk);
        assert!(chunk
            .iter()
            .zip(&points)
            .all(|(c, p)| c.to_array().map(f64::to_bits) == f.apply(*p).to_array().map(f64::to_bits)));
    }

    #[test]
    fn bad_frames_are_refused() {
        let rest = [KnotFrame::rest(0.0), KnotFrame::rest(1.0)];
        assert_eq!(ChangRockwood::new(0.0, 1.0, &rest[..1], Recursion::Points).unwrap_err().field(), "frames");
        assert_eq!(ChangRockwood::new(1.0, 1.0, &rest, Recursion::Points).unwrap_err().field(), "range");
        let flat = [KnotFrame { center: DVec3::ZERO, u: DVec3::X, v: DVec3::X }, KnotFrame::rest(1.0)];
        assert_eq!(ChangRockwood::new(0.0, 1.0, &flat, Recursion::Points).unwrap_err().field(), "frames[0]");
        let scaled = [
            KnotFrame::rest(0.0),
            KnotFrame { center: DVec3::new(0.0, 0.0, 0.5), u: DVec3::X * 2.0, v: DVec3::Y },
            KnotFrame::rest(1.0),
        ];
        assert!(ChangRockwood::new(0.0, 1.0, &scaled, Recursion::Points).is_ok());
        assert_eq!(ChangRockwood::new(0.0, 1.0, &scaled, Recursion::RigidMaps).unwrap_err().field(), "frames[1]");
        let nan = [KnotFrame { center: DVec3::NAN, u: DVec3::X, v: DVec3::Y }, KnotFrame::rest(1.0)];
        assert!(ChangRockwood::new(0.0, 1.0, &nan, Recursion::Points).is_err());
    }
}
