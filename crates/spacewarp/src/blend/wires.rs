//! Wires (survey §2.5.5, figures 23–26; Singh and Fiume 1998).
//!
//! A wire is (R, W, s, r): a reference curve R, the wire curve W (same number
//! of points, so the same parameter), a scale s and a radius of influence r.
//! For a point p, u = p_R is the parameter of R's closest point and
//! F(p) = μ(‖p − R(u)‖/r) ∈ [0, 1] (the C² falloff of eq. 46: 1 on the curve,
//! 0 from the distance r). The point is then
//!
//! 1. scaled about R(u): p_s = R(u) + (p − R(u))(1 + (s − 1)F);
//! 2. turned about R(u), around the axis R′(u) × W′(u), by θF, θ the angle
//!    between R′(u) and W′(u);
//! 3. translated: p_def = p_r + (W(u) − R(u))F.
//!
//! Reconstructions, checked by tests: the survey prints the scale as (1 + sF)
//! and the translation without F; we follow Singh and Fiume, where s = 1 means
//! no bulge and every step fades with F, so that space beyond r stays (with
//! the survey's unmodulated translation it would all move).
//!
//! Several wires: Δp_i = p_i − p, each wire applied alone; the survey lost the
//! three blendings, reconstructed from its captions and the original:
//!
//! * [`WireBlending::Displacement`] (figure 24): p + Σ Δp_i ‖Δp_i‖^m / Σ ‖Δp_i‖^m,
//!   omitting the wires with Δp_i = 0 when m < 0, where it is not defined.
//! * [`WireBlending::Product`] (figure 25): the same weights written
//!   w_i ∝ Π_{j≠i} ‖Δp_j‖^{−m} — equal to the first wherever both are defined,
//!   and defined also where one wire's Δp vanishes (at the reference curves'
//!   intersection) for m < 0. Taken over every wire, a wire that does not
//!   reach p (Δp = 0) would take all the weight for m < 0 and hold p, so a
//!   point reached by one wire only would not move, even on that wire's own
//!   reference curve. The sum is therefore over the wires that reach p
//!   (F_i > 0), each fading with its F so that nothing jumps where a wire's
//!   reach ends: w_i = F_i Π_{j≠i} (‖Δp_j‖ + (1 − F_j) L)^{−m}, L the largest
//!   ‖Δp‖ at p. Where every F is 1 this is the printed blending; a wire that
//!   reaches p but is left in place still holds it (figure 26's anchors), the
//!   more the nearer p is to it.
//! * [`WireBlending::Influence`] (figure 26): p + Σ Δp_i F_i^m / Σ F_i^m. F_i
//!   measures proximity, so an unmoved wire (Δp = 0, F > 0) still takes
//!   weight and holds the surface near it as an anchor: on the anchor a point
//!   keeps F^m/(1 + F^m) of another wire's pull (under 10% in the test, m = 4),
//!   the more held the larger m.
//!
//! Where no wire reaches (every weight zero) space does not move.
//!
//! A grid over the wires' support lists, per cell, the wires that can reach
//! it, so a point only searches the curves near it (which changes no bit of
//! the result: the others add nothing to the sums).
//!
//! Two more controls of the original vary a wire's influence along it
//! (reconstructed; the survey only names "other capabilities"):
//!
//! * a **holder** (domain) curve H, with as many points as R and so the same
//!   parameter, bounds the region a wire deforms: the radius at the closest
//!   parameter u is r(u) = ‖H(u) − R(u)‖, so the influence fades from R to
//!   nothing on H, and a holder drawn near a part of the reference keeps the
//!   deformation tight there;
//! * **locators** set s and r at parameters t ∈ [0, 1] along the wire (t = u
//!   over the curve's parameter range), interpolated linearly between them and
//!   held beyond the first and last, so a wire can bulge or reach more at one
//!   end than at the other.

use crate::curve::Curve;
use crate::error::points;
use crate::handle::{Handle, Role, Shape};
use crate::kind::KindSpec;
use crate::math::falloff::mu;
use crate::math::real::powf;
use crate::spec::{default_one, CurveName};
use crate::{Aabb, Deformation, ParamError};
use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A value of s or r set at the parameter t ∈ [0, 1] along a wire.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Locator {
    /// Where along the wire, from 0 (its first point) to 1 (its last).
    pub t: f64,
    /// The scale there, if this locator sets it (> 0).
    pub scale: Option<f64>,
    /// The radius of influence there, if this locator sets it (> 0).
    pub radius: Option<f64>,
}

/// One wire.
#[derive(Clone, Debug, PartialEq)]
pub struct Wire {
    reference: Curve,
    wire: Curve,
    scale: f64,
    radius: f64,
    holder: Option<Curve>,
    /// (t, s) and (t, r) keys, sorted by t.
    scale_keys: Vec<(f64, f64)>,
    radius_keys: Vec<(f64, f64)>,
    /// The largest radius anywhere along the wire.
    max_radius: f64,
    /// Where F can be non-zero.
    reach: Aabb,
}

/// The piecewise-linear interpolation of sorted keys at t, held beyond them.
fn interpolate(keys: &[(f64, f64)], t: f64) -> Option<f64> {
    let (first, last) = (keys.first()?, keys.last()?);
    if t <= first.0 {
        return Some(first.1);
    }
    if t >= last.0 {
        return Some(last.1);
    }
    let k = keys.partition_point(|e| e.0 <= t).clamp(1, keys.len() - 1);
    let ((t0, v0), (t1, v1)) = (keys[k - 1], keys[k]);
    Some(if t1 > t0 { v0 + (v1 - v0) * (t - t0) / (t1 - t0) } else { v1 })
}

impl Wire {
    /// The wire (R, W, s, r).
    ///
    /// # Errors
    /// Curves with different numbers of points, a scale ≤ 0 or a radius ≤ 0.
    pub fn new(reference: Curve, wire: Curve, scale: f64, radius: f64) -> Result<Self, ParamError> {
        reference.check_same_parameter(&wire, "wire", "wire curve")?;
        crate::error::positive("scale", scale)?;
        crate::error::positive("radius", radius)?;
        let reach = reference.bounds(radius);
        Ok(Self {
            reference,
            wire,
            scale,
            radius,
            holder: None,
            scale_keys: Vec::new(),
            radius_keys: Vec::new(),
            max_radius: radius,
            reach,
        })
    }

    /// This wire with a holder curve H bounding its influence: r(u) = ‖H(u) − R(u)‖.
    ///
    /// # Errors
    /// A holder with another number of points than the reference (`holder`),
    /// or radius locators already set (`holder`: both would set r).
    pub fn with_holder(mut self, holder: Curve) -> Result<Self, ParamError> {
        self.reference.check_same_parameter(&holder, "holder", "holder curve")?;
        if !self.radius_keys.is_empty() {
            return Err(ParamError::invalid("holder", "a holder curve and radius locators would both set the radius"));
        }
        // The largest gap, sampled finely along every segment, with a margin for the cubic between samples.
        let end = self.reference.end();
        let samples = 64 * self.reference.points().len();
        let widest = (0..=samples)
            .map(|k| end * k as f64 / samples as f64)
            .map(|u| (holder.eval(u).0 - self.reference.eval(u).0).length())
            .fold(0.0, f64::max);
        if widest <= 0.0 {
            return Err(ParamError::invalid("holder", "the holder curve lies on the reference curve: no influence"));
        }
        self.max_radius = widest * 1.05;
        self.reach = self.reference.bounds(self.max_radius);
        self.holder = Some(holder);
        Ok(self)
    }

    /// This wire with locators setting s and r along it.
    ///
    /// # Errors
    /// A t outside [0, 1], a scale or radius ≤ 0 (`locators[i]…`), or a radius
    /// locator on a wire with a holder.
    pub fn with_locators(mut self, locators: &[Locator]) -> Result<Self, ParamError> {
        for (i, l) in locators.iter().enumerate() {
            let at = format!("locators[{i}]");
            let t = crate::error::finite(&format!("{at}.t"), l.t)?;
            if !(0.0..=1.0).contains(&t) {
                return Err(ParamError::out_of_range(&format!("{at}.t"), t, "0 to 1 along the wire"));
            }
            if let Some(s) = l.scale {
                self.scale_keys.push((t, crate::error::positive(&format!("{at}.scale"), s)?));
            }
            if let Some(r) = l.radius {
                if self.holder.is_some() {
                    return Err(ParamError::invalid(&format!("{at}.radius"), "the holder curve sets the radius"));
                }
                self.radius_keys.push((t, crate::error::positive(&format!("{at}.radius"), r)?));
            }
        }
        self.scale_keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.radius_keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !self.radius_keys.is_empty() {
            self.max_radius = self.radius_keys.iter().map(|k| k.1).fold(0.0, f64::max);
            self.reach = self.reference.bounds(self.max_radius);
        }
        Ok(self)
    }

    /// s and r at the parameter u of the reference curve.
    fn scale_radius(&self, u: f64) -> (f64, f64) {
        let t = if self.reference.end() > 0.0 { u / self.reference.end() } else { 0.0 };
        let scale = interpolate(&self.scale_keys, t).unwrap_or(self.scale);
        let radius = match &self.holder {
            Some(h) => (h.eval(u).0 - self.reference.eval(u).0).length(),
            None => interpolate(&self.radius_keys, t).unwrap_or(self.radius),
        };
        (scale, radius)
    }

    /// The image of p under this wire alone, and F(p).
    #[must_use]
    pub fn deform(&self, p: DVec3) -> (DVec3, f64) {
        if !self.reach.contains(p) {
            return (p, 0.0);
        }
        let Some((u, distance)) = self.reference.closest_within(p, self.max_radius) else {
            return (p, 0.0);
        };
        let (r, dr) = self.reference.eval(u);
        let (scale, radius) = self.scale_radius(u);
        if radius <= 0.0 || distance >= radius {
            return (p, 0.0);
        }
        let f = mu(distance / radius);
        if f == 0.0 {
            return (p, 0.0);
        }
        let (w, dw) = self.wire.eval(u);
        let ps = r + (p - r) * (1.0 + (scale - 1.0) * f);
        let axis = dr.cross(dw);
        let pr = match axis.try_normalize() {
            Some(a) if axis.length() > 1e-12 * dr.length() * dw.length() => {
                let theta = dr.angle_between(dw);
                r + crate::math::rotation::about_axis(a, theta * f) * (ps - r)
            }
            _ => ps,
        };
        (pr + (w - r) * f, f)
    }

    fn bounds(&self) -> Aabb {
        self.reach
    }
}

/// How several wires combine (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WireBlending {
    /// Figure 24: weights ‖Δp_i‖^m.
    Displacement {
        /// The exponent m (any finite number).
        m: f64,
    },
    /// Figure 25: weights Π_{j≠i} ‖Δp_j‖^{−m}.
    Product {
        /// The exponent m (any finite number).
        m: f64,
    },
    /// Figure 26: weights F_i^m; unmoved wires are anchors.
    Influence {
        /// The exponent m (> 0).
        m: f64,
    },
}

/// A validated set of wires.
#[derive(Clone, Debug, PartialEq)]
pub struct Wires {
    wires: Vec<Wire>,
    blending: WireBlending,
    support: Option<Aabb>,
    /// Which wires can reach each cell of the support.
    grid: Option<Reach>,
}

/// A uniform grid over the wires' support listing, per cell, the wires that
/// can reach a point of it: those with a segment whose box is within the
/// wire's largest radius of the cell. Every other wire's closest-point search
/// would find nothing within its radius ([`Curve::closest_within`] skips the
/// segments whose box is farther), so it leaves the cell's points unmoved
/// with F = 0 and adds nothing to any blending's sums: skipping it changes no
/// bit of the result.
#[derive(Clone, Debug, PartialEq)]
struct Reach {
    origin: DVec3,
    /// Cells per unit length, per axis.
    scale: DVec3,
    dims: [usize; 3],
    /// Cell c's wires are `wires[starts[c]..starts[c + 1]]`, in increasing order.
    starts: Vec<u32>,
    wires: Vec<u32>,
}

/// The most cells along an axis of a [`Reach`] grid.
const REACH_CELLS: f64 = 32.0;

/// The most 64-bit words of a [`Reach`] grid's bit sets (32 MB).
const REACH_WORDS: usize = 1 << 22;

impl Reach {
    /// The grid over `support` for `wires`, cells about a third of the smallest radius wide.
    fn new(wires: &[Wire], support: &Aabb) -> Option<Self> {
        let smallest = wires.iter().map(|w| w.max_radius).fold(f64::INFINITY, f64::min);
        let size = support.size();
        if !(smallest.is_finite() && smallest > 0.0 && size.is_finite()) || wires.len() > u32::MAX as usize {
            return None;
        }
        let cells = |extent: f64| (extent / (smallest / 3.0)).ceil().clamp(1.0, REACH_CELLS);
        let n = DVec3::new(cells(size.x), cells(size.y), cells(size.z));
        // Casts of integers in [1, 32].
        let dims = [n.x as usize, n.y as usize, n.z as usize];
        let step = size / n;
        let origin = support.min();
        // Cells grown by far more than the rounding of a point's cell index, so that every point that
        // `Reach::at` puts in a cell lies in the box tested here.
        let margin = 1e-9 * size.max_element().max(1.0);
        let scale = n / size.max(DVec3::splat(f64::MIN_POSITIVE));
        // Per cell, a bit per wire: set where one of the wire's segment boxes is within its radius of the
        // cell. Only the cells of the segment's box grown by the radius are tested.
        let words = wires.len().div_ceil(64);
        let count = dims[0] * dims[1] * dims[2];
        if count * words > REACH_WORDS {
            // Thousands of wires over many cells (8 192 at 32³): no grid; every point visits every wire.
            return None;
        }
        let mut bits = vec![0_u64; count * words];
        let range = |lo: f64, hi: f64, n: usize| {
            // Clamped to the grid before the casts, so they only truncate values in [0, n − 1].
            let first = lo.floor().clamp(0.0, (n - 1) as f64) as usize;
            let last = hi.floor().clamp(0.0, (n - 1) as f64) as usize;
            first..=last
        };
        for (w, wire) in wires.iter().enumerate() {
            let reach = wire.max_radius * (1.0 + 1e-6);
            for b in wire.reference.segment_boxes() {
                let from = (b.min() - reach - margin - origin) * scale;
                let to = (b.max() + reach + margin - origin) * scale;
                for k in range(from.z, to.z, dims[2]) {
                    for j in range(from.y, to.y, dims[1]) {
                        for i in range(from.x, to.x, dims[0]) {
                            let at = DVec3::new(i as f64, j as f64, k as f64);
                            let lo = origin + step * at - margin;
                            let hi = origin + step * (at + 1.0) + margin;
                            // The squared distance between the cell and the segment's box.
                            let gap2 = (b.min() - hi).max(lo - b.max()).max(DVec3::ZERO).length_squared();
                            if gap2 <= reach * reach {
                                let c = (k * dims[1] + j) * dims[0] + i;
                                if let Some(word) = bits.get_mut(c * words + w / 64) {
                                    *word |= 1 << (w % 64);
                                }
                            }
                        }
                    }
                }
            }
        }
        let mut starts = Vec::with_capacity(count + 1);
        let mut list = Vec::new();
        starts.push(0);
        for cell in bits.chunks_exact(words.max(1)) {
            for (k, &word) in cell.iter().enumerate() {
                let mut rest = word;
                while rest != 0 {
                    list.push((k * 64) as u32 + rest.trailing_zeros());
                    rest &= rest - 1;
                }
            }
            starts.push(u32::try_from(list.len()).ok()?);
        }
        Some(Self { origin, scale, dims, starts, wires: list })
    }

    /// The wires that can reach p, a point of the support.
    fn at(&self, p: DVec3) -> &[u32] {
        let f = (p - self.origin) * self.scale;
        // Non-negative values (p lies in the support) truncated to their floor, then clamped to the grid
        // (through u32, whose cast is cheaper than usize's; the grid has at most 32 cells an axis).
        let index = |x: f64, n: usize| (x.max(0.0) as u32 as usize).min(n - 1);
        let (i, j, k) = (index(f.x, self.dims[0]), index(f.y, self.dims[1]), index(f.z, self.dims[2]));
        let c = (k * self.dims[1] + j) * self.dims[0] + i;
        match (self.starts.get(c), self.starts.get(c + 1)) {
            (Some(&a), Some(&b)) => self.wires.get(a as usize..b as usize).unwrap_or(&[]),
            _ => &[],
        }
    }
}

impl Wires {
    /// Wires combined by `blending`.
    ///
    /// # Errors
    /// A non-finite exponent, or m ≤ 0 for the influence blending.
    pub fn new(wires: Vec<Wire>, blending: WireBlending) -> Result<Self, ParamError> {
        match blending {
            WireBlending::Displacement { m } | WireBlending::Product { m } => {
                crate::error::finite("m", m)?;
            }
            WireBlending::Influence { m } => {
                crate::error::positive("m", m)?;
            }
        }
        let support = wires.iter().map(Wire::bounds).reduce(|a, b| a.union(&b));
        let grid = support.and_then(|s| Reach::new(&wires, &s));
        Ok(Self { wires, blending, support, grid })
    }

    /// p moved by `wires`, blended: those that can reach p (the others add nothing to the sums).
    fn blend<'a>(&self, p: DVec3, wires: impl Iterator<Item = &'a Wire>) -> DVec3 {
        let each = wires.map(|w| {
            let (q, f) = w.deform(p);
            (q - p, f)
        });
        // Σ w_i Δp_i and Σ w_i in one pass; the product weights need every length first.
        let (sum, total) = match self.blending {
            WireBlending::Displacement { m } => each.fold((DVec3::ZERO, 0.0), |(s, t), (d, _)| {
                let l = d.length();
                let w = if l == 0.0 && m <= 0.0 { 0.0 } else { powf(l, m) };
                (s + d * w, t + w)
            }),
            WireBlending::Influence { m } => each.fold((DVec3::ZERO, 0.0), |(s, t), (d, f)| {
                // 0^m = 0 (m > 0), and a wire that does not reach p leaves it (d = 0).
                let w = if f == 0.0 { 0.0 } else { powf(f, m) };
                (s + d * w, t + w)
            }),
            WireBlending::Product { m } => {
                // Over the wires that reach p only, each fading with its F (see the module docs).
                let all: Vec<(DVec3, f64)> = each.filter(|e| e.1 > 0.0).collect();
                let scale = all.iter().map(|(d, _)| d.length()).fold(0.0, f64::max);
                let powers: Vec<f64> = all.iter().map(|(d, f)| powf(d.length() + (1.0 - f) * scale, -m)).collect();
                (0..all.len()).fold((DVec3::ZERO, 0.0), |(s, t), i| {
                    let others: f64 = powers.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, x)| *x).product();
                    let w = all[i].1 * others;
                    (s + all[i].0 * w, t + w)
                })
            }
        };
        if total.is_nan() || total <= 0.0 || !total.is_finite() {
            return p;
        }
        p + sum / total
    }
}

impl Deformation for Wires {
    fn apply(&self, p: DVec3) -> DVec3 {
        if !self.support.is_some_and(|b| b.contains(p)) {
            return p;
        }
        // The wires that can reach p, in order (all of them without a grid): the others add nothing.
        match &self.grid {
            Some(g) => self.blend(p, g.at(p).iter().filter_map(|&i| self.wires.get(i as usize))),
            None => self.blend(p, self.wires.iter()),
        }
    }

    fn support(&self) -> Option<Aabb> {
        Some(self.support.unwrap_or(Aabb::new(DVec3::ZERO, DVec3::ZERO)))
    }
}

fn default_two() -> f64 {
    2.0
}

/// One wire (R, W, s, r).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WireSpec {
    /// The reference curve R's points.
    pub reference: Vec<[f64; 3]>,
    /// The wire curve W's points, as many as R's.
    pub wire: Vec<[f64; 3]>,
    /// The scale s about the curve (> 0, default 1: no bulge).
    #[serde(default = "default_one")]
    pub scale: f64,
    /// The radius of influence r (> 0); needed unless a holder curve sets it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// A holder (domain) curve, as many points as R: the radius at each point of R is its distance to the holder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holder: Option<Vec<[f64; 3]>>,
    /// Locators `{ t = 0..1, scale = .., radius = .. }` setting s and r along the wire (linear between them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub locators: Vec<LocatorSpec>,
}

/// A locator of a wire: s and/or r at the parameter t ∈ [0, 1] along it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LocatorSpec {
    /// Where along the wire: 0 at its first point, 1 at its last.
    pub t: f64,
    /// The scale s there (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// The radius r there (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
}

/// How wires combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WireBlendingName {
    /// Weights F_i^m: unmoved wires hold space as anchors (default, figure 26).
    #[default]
    Influence,
    /// Weights ‖Δp_i‖^m (figure 24).
    Displacement,
    /// Weights Π_{j≠i} ‖Δp_j‖^{−m}, defined where a wire does not move for m < 0 (figure 25).
    Product,
}

/// Parameters of `kind = "wires"` (survey §2.5.5; Singh and Fiume 1998).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WiresSpec {
    /// The wires.
    pub wires: Vec<WireSpec>,
    /// "catmull_rom" (default) or "polyline", for every curve.
    #[serde(default)]
    pub curve: CurveName,
    /// "influence" (default), "displacement" or "product".
    #[serde(default)]
    pub blending: WireBlendingName,
    /// The exponent m of the blending (default 2; use m < 0 with "product").
    #[serde(default = "default_two")]
    pub m: f64,
}

impl WiresSpec {
    /// The validated wires.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn technique(&self) -> Result<crate::blend::wires::Wires, ParamError> {
        use crate::blend::wires::{Locator, Wire, WireBlending, Wires};
        use crate::curve::Curve;
        let kind = self.curve.kind();
        let wires = self
            .wires
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let at = format!("wires[{i}]");
                let r = Curve::new(points("reference", &w.reference)?, kind)
                    .map_err(|e| e.at(&format!("{at}.reference")))?;
                let c = Curve::new(points("wire", &w.wire)?, kind).map_err(|e| e.at(&format!("{at}.wire")))?;
                let radius = match (w.radius, &w.holder) {
                    (Some(radius), _) => radius,
                    // Unused: the holder sets the radius.
                    (None, Some(_)) => 1.0,
                    (None, None) => {
                        return Err(ParamError::invalid(
                            &format!("{at}.radius"),
                            "a wire needs a radius of influence, or a holder curve",
                        ))
                    }
                };
                let mut wire = Wire::new(r, c, w.scale, radius).map_err(|e| e.at(&at))?;
                if let Some(h) = &w.holder {
                    let h = Curve::new(points("holder", h)?, kind).map_err(|e| e.at(&format!("{at}.holder")))?;
                    wire = wire.with_holder(h).map_err(|e| e.at(&at))?;
                }
                let locators: Vec<Locator> =
                    w.locators.iter().map(|l| Locator { t: l.t, scale: l.scale, radius: l.radius }).collect();
                wire.with_locators(&locators).map_err(|e| e.at(&at))
            })
            .collect::<Result<Vec<_>, ParamError>>()?;
        let m = self.m;
        Wires::new(
            wires,
            match self.blending {
                WireBlendingName::Influence => WireBlending::Influence { m },
                WireBlendingName::Displacement => WireBlending::Displacement { m },
                WireBlendingName::Product => WireBlending::Product { m },
            },
        )
    }
}

impl KindSpec for WiresSpec {
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError> {
        Ok(Box::new(self.technique()?))
    }
    fn handles(&self) -> Vec<Handle> {
        let kind = self.curve.kind();
        let mut h = Vec::new();
        for (i, w) in self.wires.iter().enumerate() {
            for (role, pts, name) in [(Role::Reference, &w.reference, "reference"), (Role::Deformed, &w.wire, "wire")] {
                if let Some(c) = crate::spec::sampled(pts, kind, 64) {
                    h.push(Handle::new(role, Shape::Polyline(c), format!("wires[{i}].{name}")));
                }
            }
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::CurveKind;
    use crate::testing::cloud;

    fn curve(points: &[[f64; 3]]) -> Curve {
        Curve::new(points.iter().map(|p| DVec3::from_array(*p)).collect(), CurveKind::CatmullRom).unwrap()
    }

    fn line(y: f64) -> Curve {
        curve(&[[-1.0, y, 0.0], [-0.3, y, 0.0], [0.3, y, 0.0], [1.0, y, 0.0]])
    }

    fn moved(c: &Curve, f: impl Fn(DVec3) -> DVec3) -> Curve {
        Curve::new(c.points().iter().map(|p| f(*p)).collect(), CurveKind::CatmullRom).unwrap()
    }

    #[test]
    fn a_wire_equal_to_its_reference_is_the_identity() {
        let r = line(0.0);
        for blending in [
            WireBlending::Displacement { m: 2.0 },
            WireBlending::Product { m: -2.0 },
            WireBlending::Influence { m: 2.0 },
        ] {
            let w = Wires::new(vec![Wire::new(r.clone(), r.clone(), 1.0, 0.5).unwrap()], blending).unwrap();
            for p in cloud(2000, DVec3::ZERO, 1.2) {
                assert!((w.apply(p) - p).length() < 1e-14, "{blending:?}");
            }
        }
    }

    #[test]
    fn points_on_a_translated_wire_move_with_it_exactly() {
        let r = line(0.0);
        let t = DVec3::new(0.1, 0.3, -0.2);
        let wire = Wire::new(r.clone(), moved(&r, |p| p + t), 1.0, 0.4).unwrap();
        let w = Wires::new(vec![wire], WireBlending::Influence { m: 1.0 }).unwrap();
        for k in 0..=30 {
            let p = r.eval(f64::from(k) / 10.0).0;
            assert!((w.apply(p) - (p + t)).length() < 1e-9, "{p:?}");
        }
        // Beyond the radius, nothing moves.
        assert_eq!(w.apply(DVec3::new(0.0, 0.6, 0.0)), DVec3::new(0.0, 0.6, 0.0));
    }

    #[test]
    fn rotation_follows_the_turned_tangent_and_scale_bulges() {
        // W turned 90° about z at the origin: tangent x → y; a point on R near the origin turns with it.
        let r = line(0.0);
        let turn = |p: DVec3| DVec3::new(-p.y, p.x, p.z);
        let wire = Wire::new(r.clone(), moved(&r, turn), 1.0, 0.5).unwrap();
        let p = DVec3::new(0.0, 0.0, 0.05);
        let (q, f) = wire.deform(p);
        assert!(f > 0.9);
        assert!(q.z > 0.0 && (q - p).length() < 0.1, "{q:?}");
        let bulge = Wire::new(r.clone(), r.clone(), 2.0, 0.5).unwrap();
        let (q, f) = bulge.deform(DVec3::new(0.0, 0.1, 0.0));
        assert!((q.y - 0.1 * (1.0 + f)).abs() < 1e-9);
    }

    /// Figure 26: an unmoved wire near a moved one holds its neighbourhood.
    #[test]
    fn an_unmoved_anchor_wire_holds_its_neighbourhood() {
        let moving = Wire::new(line(0.0), moved(&line(0.0), |p| p + DVec3::new(0.0, 0.0, 0.3)), 1.0, 0.6).unwrap();
        let anchor = Wire::new(line(0.3), line(0.3), 1.0, 0.6).unwrap();
        let alone = Wires::new(vec![moving.clone()], WireBlending::Influence { m: 4.0 }).unwrap();
        let held = Wires::new(vec![moving, anchor], WireBlending::Influence { m: 4.0 }).unwrap();
        for k in 0..=10 {
            let p = DVec3::new(-0.5 + 0.1 * f64::from(k), 0.3, 0.0);
            let (a, b) = ((alone.apply(p) - p).length(), (held.apply(p) - p).length());
            assert!(a > 0.01, "the moving wire reaches the anchor: {a}");
            // On the anchor F = 1 takes weight 1 against F_moving^m: the point
            // keeps at most F^m/(1 + F^m) of the pull.
            assert!(b < 0.1 * a, "a point on the anchor mostly stays: {b} against {a} without it");
        }
    }

    /// All three blendings are continuous away from where they are undefined
    /// (two crossing wires, m = 2 and −2).
    #[test]
    fn blendings_are_continuous() {
        let a = Wire::new(line(0.0), moved(&line(0.0), |p| p + DVec3::new(0.0, 0.0, 0.25)), 1.2, 0.5).unwrap();
        let c = curve(&[[0.0, -1.0, 0.1], [0.0, -0.3, 0.1], [0.0, 0.3, 0.1], [0.0, 1.0, 0.1]]);
        let b = Wire::new(c.clone(), moved(&c, |p| p + DVec3::new(0.2, 0.0, 0.0)), 1.0, 0.5).unwrap();
        for blending in [
            WireBlending::Displacement { m: 2.0 },
            WireBlending::Product { m: -2.0 },
            WireBlending::Influence { m: 2.0 },
        ] {
            let w = Wires::new(vec![a.clone(), b.clone()], blending).unwrap();
            let jump = |h: f64| {
                cloud(5000, DVec3::ZERO, 0.9)
                    .into_iter()
                    .map(|p| {
                        let q = p + DVec3::new(h, h, 0.0);
                        ((w.apply(q) - q) - (w.apply(p) - p)).length()
                    })
                    .fold(0.0, f64::max)
            };
            let (coarse, fine) = (jump(1e-3), jump(1e-6));
            assert!(fine < 0.01 * coarse.max(1e-6) + 1e-7, "{blending:?}: {coarse} then {fine}");
        }
    }

    /// The product blending moves a point reached by one wire only with that
    /// wire, on its own reference curve exactly, and an unmoved wire that
    /// reaches a point still holds it.
    #[test]
    fn product_blending_moves_what_one_wire_reaches() {
        let lift = DVec3::new(0.0, 0.0, 0.3);
        let a = Wire::new(line(0.0), moved(&line(0.0), |p| p + lift), 1.0, 0.3).unwrap();
        let c = curve(&[[0.0, -1.0, 0.0], [0.0, -0.3, 0.0], [0.0, 0.3, 0.0], [0.0, 1.0, 0.0]]);
        let b = Wire::new(c.clone(), moved(&c, |p| p + lift), 1.0, 0.3).unwrap();
        let w = Wires::new(vec![a.clone(), b], WireBlending::Product { m: -2.0 }).unwrap();
        // On wire a's reference, beyond b's reach: exactly lifted.
        for x in [-0.9, -0.6, 0.5, 0.8] {
            let p = DVec3::new(x, 0.0, 0.0);
            assert!((w.apply(p) - (p + lift)).length() < 1e-12, "{x}");
        }
        // At the crossing both lift by the same vector: so does the blend.
        assert!((w.apply(DVec3::ZERO) - lift).length() < 1e-12);
        // An unmoved anchor beside a moved wire holds the points on it.
        let anchor = Wire::new(line(0.2), line(0.2), 1.0, 0.3).unwrap();
        let held = Wires::new(vec![a, anchor], WireBlending::Product { m: -2.0 }).unwrap();
        let p = DVec3::new(0.0, 0.2, 0.0);
        assert!((held.apply(p) - p).length() < 1e-12, "on the anchor");
    }

    #[test]
    fn a_holder_curve_bounds_the_influence_along_the_wire() {
        // R along x, the holder above it drawing in from 0.6 at x = −1 to 0.2 at x = 1.
        let r = line(0.0);
        let holder = Curve::new(
            r.points().iter().map(|p| *p + DVec3::new(0.0, 0.4 - 0.2 * p.x, 0.0)).collect(),
            CurveKind::CatmullRom,
        )
        .unwrap();
        let up = moved(&r, |p| p + DVec3::new(0.0, 0.0, 0.2));
        let wire = Wire::new(r.clone(), up, 1.0, 0.3).unwrap().with_holder(holder.clone()).unwrap();
        for k in 0..=20 {
            let u = r.end() * f64::from(k) / 20.0;
            let (c, _) = r.eval(u);
            let gap = (holder.eval(u).0 - c).length();
            // Just inside the holder's distance the point moves, just beyond it does not.
            for (side, expect_moved) in [(0.9, true), (1.02, false)] {
                let p = c + DVec3::new(0.0, 0.0, -gap * side);
                let (q, f) = wire.deform(p);
                assert_eq!(f > 0.0, expect_moved, "u = {u}, side {side}: F = {f}");
                assert_eq!(q != p, expect_moved);
            }
        }
        // Points on R move with the wire exactly, as without a holder.
        let p = r.eval(1.5).0;
        assert!((wire.deform(p).0 - (p + DVec3::new(0.0, 0.0, 0.2))).length() < 1e-12);
        let short = curve(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        assert_eq!(
            Wire::new(r.clone(), r.clone(), 1.0, 0.3).unwrap().with_holder(short).unwrap_err().field(),
            "holder"
        );
    }

    #[test]
    fn locators_vary_scale_and_radius_along_the_wire() {
        let r = line(0.0);
        let base = Wire::new(r.clone(), r.clone(), 1.0, 0.3).unwrap();
        let located = base
            .clone()
            .with_locators(&[
                Locator { t: 0.0, scale: Some(1.0), radius: Some(0.2) },
                Locator { t: 1.0, scale: Some(2.0), radius: Some(0.6) },
            ])
            .unwrap();
        for k in 1..10 {
            let t = f64::from(k) / 10.0;
            let c = r.eval(t * r.end()).0;
            let radius = 0.2 + 0.4 * t;
            let scale = 1.0 + t;
            // The bulge is s at the curve, fading to 1 at the interpolated radius.
            let p = c + DVec3::new(0.0, 0.0, 0.3 * radius);
            let (q, f) = located.deform(p);
            assert!((f - mu(0.3)).abs() < 1e-6, "t = {t}: F = {f}");
            assert!(((q - c).z - 0.3 * radius * (1.0 + (scale - 1.0) * f)).abs() < 1e-6, "t = {t}");
            assert_eq!(located.deform(c + DVec3::new(0.0, 0.0, radius * 1.01)).1, 0.0);
        }
        // Constant locators equal to the wire's values change nothing.
        let same = base.clone().with_locators(&[Locator { t: 0.5, scale: Some(1.0), radius: Some(0.3) }]).unwrap();
        for p in cloud(500, DVec3::ZERO, 1.0) {
            assert_eq!(same.deform(p), base.deform(p));
        }
        let bad = |l: Locator| base.clone().with_locators(&[l]).unwrap_err().field().to_string();
        assert_eq!(bad(Locator { t: 1.5, scale: None, radius: None }), "locators[0].t");
        assert_eq!(bad(Locator { t: 0.5, scale: Some(0.0), radius: None }), "locators[0].scale");
        assert_eq!(bad(Locator { t: 0.5, scale: None, radius: Some(-1.0) }), "locators[0].radius");
    }

    #[test]
    fn bad_wires_are_refused() {
        let short = curve(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        assert!(Wire::new(line(0.0), short, 1.0, 0.5).is_err());
        assert_eq!(Wire::new(line(0.0), line(0.0), 1.0, 0.0).unwrap_err().field(), "radius");
        assert_eq!(Wire::new(line(0.0), line(0.0), -1.0, 1.0).unwrap_err().field(), "scale");
        assert!(Wires::new(vec![], WireBlending::Influence { m: 0.0 }).is_err());
        assert!(Wires::new(vec![], WireBlending::Displacement { m: f64::NAN }).is_err());
    }

    /// The grid of the wires that reach each cell only skips wires that add
    /// nothing: with it, every blending gives the bits it gives over all the
    /// wires, on points spread over the support, on the cells' faces and on
    /// the reference curves, for 70 wires (two words of the cells' bit sets)
    /// of several radii, one with a holder and one with radius locators.
    #[test]
    fn the_reach_grid_changes_no_bit() {
        let mut wires = Vec::new();
        for k in 0..70 {
            let a = f64::from(k) * 0.37;
            let c = DVec3::new(a.cos(), a.sin(), 0.02 * f64::from(k) - 0.7) * (0.3 + 0.01 * f64::from(k));
            let d = DVec3::new(-a.sin(), a.cos(), 0.4).normalize() * 0.3;
            let r = curve(&[(c - d).to_array(), c.to_array(), (c + d).to_array(), (c + d * 2.0).to_array()]);
            let w = moved(&r, |p| p + DVec3::new(0.05, -0.03, 0.08) * (1.0 + 0.1 * f64::from(k % 5)));
            let mut wire =
                Wire::new(r.clone(), w, 1.0 + 0.05 * f64::from(k % 3), 0.1 + 0.02 * f64::from(k % 7)).unwrap();
            if k == 3 {
                wire = wire.with_holder(moved(&r, |p| p + DVec3::new(0.0, 0.0, 0.25))).unwrap();
            }
            if k == 4 {
                wire = wire
                    .with_locators(&[
                        Locator { t: 0.0, scale: None, radius: Some(0.05) },
                        Locator { t: 1.0, scale: None, radius: Some(0.5) },
                    ])
                    .unwrap();
            }
            wires.push(wire);
        }
        let on_curves: Vec<DVec3> =
            wires.iter().flat_map(|w| (0..=30).map(move |j| w.reference.eval(f64::from(j) / 10.0).0)).collect();
        for blending in [
            WireBlending::Displacement { m: 2.0 },
            WireBlending::Displacement { m: -1.0 },
            WireBlending::Product { m: -2.0 },
            WireBlending::Influence { m: 2.0 },
        ] {
            let gridded = Wires::new(wires.clone(), blending).unwrap();
            let grid = gridded.grid.clone().unwrap();
            assert_eq!(grid.dims, [32, 32, 32], "the smallest radius sets the cells");
            let mut plain = gridded.clone();
            plain.grid = None;
            let support = gridded.support.unwrap();
            // Points on the faces between cells (and on the support's own faces).
            let step = support.size() / DVec3::new(32.0, 32.0, 32.0);
            let faces = (0..=32).flat_map(|i| {
                (0..40).map(move |j| {
                    let t = f64::from(j) / 39.0;
                    support.min()
                        + DVec3::new(step.x * f64::from(i), support.size().y * t, support.size().z * (1.0 - t))
                })
            });
            let mut skipped = 0_usize;
            for p in cloud(20_000, support.center(), support.size().max_element() * 0.5)
                .into_iter()
                .chain(faces)
                .chain(on_curves.iter().copied())
            {
                assert_eq!(
                    gridded.apply(p).to_array().map(f64::to_bits),
                    plain.apply(p).to_array().map(f64::to_bits),
                    "{blending:?} at {p:?}"
                );
                if support.contains(p) {
                    skipped += wires.len() - grid.at(p).len();
                }
            }
            // The grid skips most wires at most points: the test is not vacuous.
            assert!(skipped > 20_000 * 60, "{skipped}");
        }
    }
}

/// The kind as recipes write it: fields, files and their errors.
#[cfg(test)]
mod recipe_tests {
    use crate::recipe::Recipe;
    use crate::Deformation;
    use glam::DVec3;

    #[test]
    fn wire_recipes_take_holders_and_locators() {
        let text = |extra: &str| {
            format!(
                "[[deform]]\nkind = \"wires\"\n[[deform.wires]]\nreference = [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]\n\
                 wire = [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.3], [1.0, 0.0, 0.0]]\n{extra}"
            )
        };
        let held = Recipe::from_toml(&text("holder = [[-1.0, 0.5, 0.0], [0.0, 0.5, 0.0], [1.0, 0.2, 0.0]]")).unwrap();
        let f = held.build().unwrap();
        // The holder is 0.5 from the middle of R: a point 0.4 below moves, one 0.55 below does not.
        assert!(f.apply(DVec3::new(0.0, 0.0, -0.4)) != DVec3::new(0.0, 0.0, -0.4));
        assert_eq!(f.apply(DVec3::new(0.0, 0.0, -0.55)), DVec3::new(0.0, 0.0, -0.55));
        let located = Recipe::from_toml(&text(
            "radius = 0.3\nlocators = [{ t = 0.0, radius = 0.1 }, { t = 1.0, radius = 0.5, scale = 1.5 }]",
        ))
        .unwrap();
        assert!(located.build().is_ok());
        let bad = |extra: &str| Recipe::from_toml(&text(extra)).unwrap().build().unwrap_err().field().to_string();
        assert_eq!(bad(""), "deform[0].wires[0].radius");
        assert_eq!(bad("radius = 0.3\nlocators = [{ t = 2.0 }]"), "deform[0].wires[0].locators[0].t");
        assert_eq!(bad("holder = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]"), "deform[0].wires[0].holder");
    }
}
