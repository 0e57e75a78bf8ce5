//! Curves that control deformations (survey §2.2, §2.5.5): polylines and
//! uniform Catmull–Rom splines through control points, with evaluation,
//! tangents and the closest point to a point of space.
//!
//! Four kinds: polylines, uniform Catmull–Rom splines (through the points),
//! uniform cubic B-splines (approximating, with the end points mirrored so
//! that they are interpolated) and single Bézier curves of degree n − 1 on the
//! points (de Casteljau). A curve of n points has the parameter u ∈ [0, n − 1]:
//! segment ⌊u⌋, local t = u − ⌊u⌋ (for a Bézier curve, the global parameter
//! u/(n − 1), its segments being the pieces between those values). Two curves with the same number of points share their
//! parametrisation, which is how a wire's reference and deformed curves
//! correspond (§2.5.5).

use crate::ParamError;
use glam::DVec3;

/// How a curve passes through its points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CurveKind {
    /// Straight segments: tangents jump at the points.
    Polyline,
    /// The uniform Catmull–Rom spline (C¹), end tangents from the end segments.
    #[default]
    CatmullRom,
    /// The uniform cubic B-spline (C²) of the points, ends mirrored: it passes
    /// through the first and last points only.
    BSpline,
    /// The Bézier curve of degree n − 1 with the points as control polygon.
    Bezier,
}

/// A validated curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    points: Vec<DVec3>,
    kind: CurveKind,
    /// Per segment, a box that holds it (its Bézier control points' box).
    boxes: Vec<crate::Aabb>,
    /// Per segment, its Bézier control points over its local parameter [0, 1].
    hulls: Vec<Poly>,
    /// Per segment, the four vectors [`Curve::eval`] combines: a B-spline's
    /// four points around it ([`Curve::neighbours`]); a Catmull–Rom segment's
    /// twice power-basis coefficients (2p₁, p₂ − p₀, 2p₀ − 5p₁ + 4p₂ − p₃,
    /// 3p₁ − p₀ − 3p₂ + p₃).
    quads: Vec<[DVec3; 4]>,
    /// The halvings of every segment's Bézier polygon in the closest-point
    /// search, made once: they depend on the curve alone, not on the point.
    pieces: Vec<Piece>,
    /// Per segment, the index of its whole piece in `pieces` (curved kinds).
    roots: Vec<u32>,
}

/// A piece of a segment in the closest-point subdivision: the box of its
/// Bézier polygon, its local parameters, its chord and, unless it is flat,
/// its two halves.
#[derive(Clone, Debug, PartialEq)]
struct Piece {
    lo: DVec3,
    hi: DVec3,
    t0: f64,
    t1: f64,
    a: DVec3,
    chord: DVec3,
    len2: f64,
    /// The largest distance from a control point to the chord (the segment
    /// from a to a + chord): the piece, in their hull, lies as near to it.
    reach: f64,
    /// Bounds over the piece, in the segment's parameter t: |C′| ≥ `speed`
    /// (0 when the polygon does not show one) and |C″| ≤ `bend`, and every
    /// point within `spread` of `a`. Where speed² > (|p − a| + spread)·bend,
    /// the squared distance to p is strictly convex along the piece
    /// (½ d²/dt² |C − p|² = |C′|² + (C − p)·C″), so Newton's iteration there
    /// finds its one minimum and the piece's ends need not be compared.
    speed: f64,
    bend: f64,
    spread: f64,
    halves: Option<(u32, u32)>,
}

impl Piece {
    /// The squared distance from p to the piece's box.
    fn box_distance2(&self, p: DVec3) -> f64 {
        (self.lo - p).max(p - self.hi).max(DVec3::ZERO).length_squared()
    }
}

/// The pieces of the Bézier polygon `ctrl` over [t0, t1], halved until flat
/// (or `DEPTH` halvings deep), appended to `out`: the index of the whole.
fn subdivide(ctrl: &[DVec3], t0: f64, t1: f64, depth: u32, out: &mut Vec<Piece>) -> u32 {
    let (lo, hi) = ctrl
        .iter()
        .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(a, b), q| (a.min(*q), b.max(*q)));
    let (a, b) = (ctrl[0], ctrl[ctrl.len() - 1]);
    let chord = b - a;
    let len2 = chord.length_squared();
    let bulge = ctrl
        .iter()
        .map(|q| {
            let w = *q - a;
            (w - chord * (w.dot(chord) / len2.max(1e-300))).length_squared()
        })
        .fold(0.0, f64::max);
    let reach = ctrl
        .iter()
        .map(|q| {
            let s = if len2 > 0.0 { ((*q - a).dot(chord) / len2).clamp(0.0, 1.0) } else { 0.0 };
            (*q - a - chord * s).length()
        })
        .fold(0.0, f64::max);
    let (speed, bend, spread) = convexity(ctrl, t1 - t0);
    let index = u32::try_from(out.len()).unwrap_or(u32::MAX);
    out.push(Piece { lo, hi, t0, t1, a, chord, len2, reach, speed, bend, spread, halves: None });
    if depth < DEPTH && bulge > FLAT * FLAT * len2 {
        let (left, right) = split(ctrl, 0.5);
        let tm = 0.5 * (t0 + t1);
        let l = subdivide(&left, t0, tm, depth + 1, out);
        let r = subdivide(&right, tm, t1, depth + 1, out);
        if let Some(piece) = out.get_mut(index as usize) {
            piece.halves = Some((l, r));
        }
    }
    index
}

/// For the Bézier polygon `ctrl` of a piece `width` long in its segment's
/// parameter: a lower bound of |C′| (the least component of the derivative's
/// control points along the chord, which their hull and so C′ exceed; 0 when
/// it is not positive), an upper bound of |C″| (the largest of its second
/// derivative's control points) and the farthest control point from the
/// first, which bounds every point's distance from it (convex hull).
fn convexity(ctrl: &[DVec3], width: f64) -> (f64, f64, f64) {
    let (first, last) = (ctrl[0], ctrl[ctrl.len() - 1]);
    let spread = ctrl.iter().map(|q| (*q - first).length()).fold(0.0, f64::max);
    let Some(along) = (last - first).try_normalize() else { return (0.0, f64::INFINITY, spread) };
    if width.is_nan() || width <= 0.0 {
        return (0.0, f64::INFINITY, spread);
    }
    let n = (ctrl.len() - 1) as f64;
    let speed = ctrl.windows(2).map(|w| (w[1] - w[0]).dot(along) * n).fold(f64::INFINITY, f64::min) / width;
    let bend = ctrl.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).length() * n * (n - 1.0)).fold(0.0, f64::max)
        / (width * width);
    (speed.max(0.0), bend, spread)
}

/// A flat piece met by a closest-point search, left for Newton's refinement.
#[derive(Clone, Copy)]
struct Flat {
    /// A lower bound of the squared distance from the point to the piece.
    lower: f64,
    /// Where the iteration starts: the parameter of the chord's nearest point.
    start: f64,
    /// The piece's global parameters.
    lo: f64,
    hi: f64,
    /// Whether the squared distance is strictly convex along the piece.
    convex: bool,
}

/// A Bézier control polygon, inline up to a cubic's 4 points.
type Poly = smallvec::SmallVec<[DVec3; 4]>;

/// The most halvings of a segment in the closest-point subdivision.
const DEPTH: u32 = 10;

/// A piece is flat when its control points are within this fraction of its chord from the chord.
const FLAT: f64 = 0.02;

impl Curve {
    /// A curve through `points` (at least 2, finite, consecutive points distinct).
    ///
    /// # Errors
    /// Too few points, a non-finite one (`points[i]`) or a repeated one.
    pub fn new(points: Vec<DVec3>, kind: CurveKind) -> Result<Self, ParamError> {
        if points.len() < 2 {
            return Err(ParamError::invalid("points", "a curve needs at least 2 points"));
        }
        if u32::try_from(points.len()).is_err() {
            return Err(ParamError::invalid("points", "a curve has at most 2³² − 1 points"));
        }
        for (i, p) in points.iter().enumerate() {
            crate::error::finite3(&format!("points[{i}]"), p.to_array())?;
        }
        if let Some(i) = points.windows(2).position(|w| w[0] == w[1]) {
            return Err(ParamError::invalid(&format!("points[{}]", i + 1), "repeats the point before it"));
        }
        let mut c = Self {
            points,
            kind,
            boxes: Vec::new(),
            hulls: Vec::new(),
            quads: Vec::new(),
            pieces: Vec::new(),
            roots: Vec::new(),
        };
        c.quads = (0..c.points.len() - 1)
            .map(|i| {
                let (p0, p1, p2, p3) = c.neighbours(i);
                if kind == CurveKind::CatmullRom {
                    [2.0 * p1, p2 - p0, 2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3, 3.0 * p1 - p0 - 3.0 * p2 + p3]
                } else {
                    [p0, p1, p2, p3]
                }
            })
            .collect();
        c.hulls = (0..c.points.len() - 1)
            .map(|i| {
                let (p0, p1, p2, p3) = c.neighbours(i);
                match kind {
                    CurveKind::Polyline => smallvec::smallvec![p1, p2],
                    // The segment as a cubic Bézier: p1, p1 + (p2 − p0)/6, p2 − (p3 − p1)/6, p2.
                    CurveKind::CatmullRom => smallvec::smallvec![p1, p1 + (p2 - p0) / 6.0, p2 - (p3 - p1) / 6.0, p2],
                    CurveKind::BSpline => smallvec::smallvec![
                        (p0 + 4.0 * p1 + p2) / 6.0,
                        (2.0 * p1 + p2) / 3.0,
                        (p1 + 2.0 * p2) / 3.0,
                        (p1 + 4.0 * p2 + p3) / 6.0,
                    ],
                    // The control points of the piece over [i, i + 1]/(n − 1), by de Casteljau subdivision.
                    CurveKind::Bezier => {
                        let n = (c.points.len() - 1) as f64;
                        let right = split(&c.points, i as f64 / n).1;
                        let rest = 1.0 - i as f64 / n;
                        split(&right, if rest > 0.0 { (1.0 / n) / rest } else { 1.0 }).0
                    }
                }
            })
            .collect();
        c.boxes = c
            .hulls
            .iter()
            .map(|h| crate::Aabb::from_points(h.iter().copied()).unwrap_or(crate::Aabb::new(h[0], h[0])))
            .collect();
        if kind != CurveKind::Polyline {
            let mut pieces = Vec::new();
            c.roots = c.hulls.iter().map(|h| subdivide(h, 0.0, 1.0, 0, &mut pieces)).collect();
            c.pieces = pieces;
        }
        Ok(c)
    }

    /// The four points around segment i (the ends mirrored past the curve's ends).
    fn neighbours(&self, i: usize) -> (DVec3, DVec3, DVec3, DVec3) {
        let p = &self.points;
        let p0 = if i == 0 { 2.0 * p[0] - p[1] } else { p[i - 1] };
        let p3 = if i + 2 < p.len() { p[i + 2] } else { 2.0 * p[i + 1] - p[i] };
        (p0, p[i], p[i + 1], p3)
    }

    /// Per segment, a box that holds it: the boxes [`Curve::closest_within`]
    /// tests first (a segment whose box is farther than the limit is skipped).
    #[must_use]
    pub(crate) fn segment_boxes(&self) -> &[crate::Aabb] {
        &self.boxes
    }

    /// The distance from `p` to the box of segment i: a lower bound of its distance to the segment.
    #[cfg(test)]
    fn box_distance(&self, i: usize, p: DVec3) -> f64 {
        let b = &self.boxes[i];
        (b.min() - p).max(p - b.max()).max(DVec3::ZERO).length()
    }

    /// Whether `other` shares this curve's parameter (as many points): the
    /// error names `field` and calls `other` `what` otherwise.
    ///
    /// # Errors
    /// Different point counts.
    pub fn check_same_parameter(&self, other: &Self, field: &str, what: &str) -> Result<(), ParamError> {
        if self.points.len() == other.points.len() {
            return Ok(());
        }
        Err(ParamError::invalid(
            field,
            format!(
                "the {what} has {} points and the reference {}: they must match",
                other.points.len(),
                self.points.len()
            ),
        ))
    }

    /// The points.
    #[must_use]
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// The largest parameter, n − 1.
    #[must_use]
    pub fn end(&self) -> f64 {
        (self.points.len() - 1) as f64
    }

    /// The segment and local parameter of u (clamped to the curve).
    fn segment(&self, u: f64) -> (usize, f64) {
        let u = u.clamp(0.0, self.end());
        // u ≥ 0 (or NaN, which casts to 0 as its floor does): the cast truncates to its floor. Through
        // u32 (a curve has far fewer points), whose cast from f64 is one instruction and a clamp on
        // x86-64; usize's needs a dozen.
        let i = (u as u32 as usize).min(self.points.len() - 2);
        (i, u - i as f64)
    }

    /// C(u) and C′(u).
    #[must_use]
    #[inline]
    pub fn eval(&self, u: f64) -> (DVec3, DVec3) {
        let (i, t) = self.segment(u);
        let p = &self.points;
        match self.kind {
            CurveKind::Polyline => (p[i] + (p[i + 1] - p[i]) * t, p[i + 1] - p[i]),
            CurveKind::BSpline => {
                let [p0, p1, p2, p3] = self.quads[i];
                let s = 1.0 - t;
                let pos = self.position(u);
                let tan =
                    (p0 * (-s * s) + p1 * (3.0 * t * t - 4.0 * t) + p2 * (-3.0 * t * t + 2.0 * t + 1.0) + p3 * (t * t))
                        * 0.5;
                (pos, tan)
            }
            CurveKind::Bezier => {
                // de Casteljau at the global parameter; the derivative from the last level.
                let n = p.len() - 1;
                let tg = u.clamp(0.0, self.end()) / n as f64;
                let mut level = p.clone();
                for j in 1..n {
                    for k in 0..=n - j {
                        level[k] = level[k] * (1.0 - tg) + level[k + 1] * tg;
                    }
                }
                let (a, b) = (level[0], level[1]);
                // dC/dt = n (b − a); dC/du = dC/dt / n.
                (a * (1.0 - tg) + b * tg, b - a)
            }
            CurveKind::CatmullRom => {
                let [_, c1, c2, c3] = self.quads[i];
                let tan = 0.5 * (c1 + c2 * (2.0 * t) + c3 * (3.0 * (t * t)));
                (self.position(u), tan)
            }
        }
    }

    /// C(u) alone: [`Curve::eval`]'s position, which it takes from here.
    #[inline(always)]
    fn position(&self, u: f64) -> DVec3 {
        match self.kind {
            CurveKind::CatmullRom => {
                let (i, t) = self.segment(u);
                let [c0, c1, c2, c3] = self.quads[i];
                let (t2, t3) = (t * t, t * t * t);
                0.5 * (c0 + c1 * t + c2 * t2 + c3 * t3)
            }
            CurveKind::BSpline => {
                let (i, t) = self.segment(u);
                let [p0, p1, p2, p3] = self.quads[i];
                let s = 1.0 - t;
                (p0 * (s * s * s)
                    + p1 * (3.0 * t * t * t - 6.0 * t * t + 4.0)
                    + p2 * (-3.0 * t * t * t + 3.0 * t * t + 3.0 * t + 1.0)
                    + p3 * (t * t * t))
                    / 6.0
            }
            CurveKind::Polyline | CurveKind::Bezier => self.eval(u).0,
        }
    }

    /// The parameter of the point of the curve closest to `p`: exact on
    /// polylines; on the other kinds by Crespin's subdivision — each
    /// segment's Bézier polygon halved recursively, nearer half first, the
    /// pieces whose box is farther than the best point found skipped, and the
    /// flat pieces left refined by Newton's iteration on
    /// (C(u) − p)·C′(u) = 0. Segments whose box is farther are skipped too.
    ///
    /// The halvings depend on the curve alone, so they are made once, in
    /// [`Curve::new`], each piece with its box, chord and the largest distance
    /// r from its control points to the chord. A search walks them; a flat
    /// piece whose chord is farther than the best distance plus r is skipped
    /// before its chord point or Newton step is computed (its points, in the
    /// control points' hull, are within r of the chord), which changes no
    /// answer.
    #[must_use]
    pub fn closest(&self, p: DVec3) -> f64 {
        self.closest_within(p, f64::INFINITY).map_or(0.0, |c| c.0)
    }

    /// As [`Curve::closest`], but only looking within `limit` of `p`: the
    /// parameter and the distance, or `None` when the curve is farther. The
    /// search starts with `limit` as the best distance, so the pieces
    /// farther than it are skipped from the start (the answer within the
    /// limit is the same: such a piece cannot hold it).
    #[must_use]
    pub fn closest_within(&self, p: DVec3, limit: f64) -> Option<(f64, f64)> {
        let pts = &self.points;
        // (squared distance, parameter): the parameter stays NaN until a point within the limit is found.
        let cap = limit * limit;
        let mut best = (if cap.is_finite() { cap * (1.0 + 1e-12) } else { f64::INFINITY }, f64::NAN);
        // The segments whose box is within the limit, nearest first (squared distances: no root taken).
        let mut order: smallvec::SmallVec<[(f64, usize); 16]> = smallvec::SmallVec::new();
        for (i, b) in self.boxes.iter().enumerate() {
            let lower2 = (b.min() - p).max(p - b.max()).max(DVec3::ZERO).length_squared();
            if lower2 <= best.0 {
                order.push((lower2, i));
            }
        }
        if order.len() > 1 {
            order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        }
        // Depth-first, two pieces pushed per halving: never more than DEPTH + 2 waiting.
        let mut stack = [(0_u32, 0.0_f64); DEPTH as usize + 2];
        let mut flat: smallvec::SmallVec<[Flat; 16]> = smallvec::SmallVec::new();
        for &(lower2, i) in &order {
            if lower2 > best.0 {
                break;
            }
            if self.kind == CurveKind::Polyline {
                let ab = pts[i + 1] - pts[i];
                let t = ((p - pts[i]).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                let d = (pts[i] + ab * t - p).length_squared();
                if d < best.0 {
                    best = (d, i as f64 + t);
                }
                continue;
            }
            // Crespin's subdivision over the segment's pieces (made once, in `new`): nearer half first,
            // skipping the pieces whose box is farther than the best point found, down to flat pieces;
            // the point of a flat piece nearest to p is near its chord's. The flat pieces that may still
            // hold the minimum are refined by Newton at the end.
            let Some(&root) = self.roots.get(i) else { continue };
            let Some(whole) = self.pieces.get(root as usize) else { continue };
            stack[0] = (root, whole.box_distance2(p));
            let mut waiting = 1;
            flat.clear();
            while waiting > 0 {
                waiting -= 1;
                let (k, lower) = stack[waiting];
                if lower > best.0 {
                    continue;
                }
                let piece = &self.pieces[k as usize];
                let Some((l, r)) = piece.halves else {
                    let s = if piece.len2 > 0.0 {
                        ((p - piece.a).dot(piece.chord) / piece.len2).clamp(0.0, 1.0)
                    } else {
                        0.5
                    };
                    // Every point of the piece is at least |p − chord| − reach from p. Farther than the best
                    // point (with a margin far above rounding), neither its chord's point nor Newton can
                    // improve on it: the piece is skipped, which changes no answer.
                    let gap = (p - (piece.a + piece.chord * s)).length() - piece.reach;
                    if gap > 0.0 && gap * gap > best.0 * (1.0 + 1e-9) {
                        continue;
                    }
                    let u = i as f64 + piece.t0 + s * (piece.t1 - piece.t0);
                    let d = (self.position(u) - p).length_squared();
                    if d < best.0 {
                        best = (d, u);
                    }
                    // The piece's points are no nearer than its box, nor than the chord's point less the reach.
                    let near = lower.max(if gap > 0.0 { gap * gap } else { 0.0 });
                    // With a margin far above rounding: a strictly convex distance along the piece.
                    let convex =
                        piece.speed * piece.speed > ((p - piece.a).length() + piece.spread) * piece.bend * (1.0 + 1e-6);
                    flat.push(Flat { lower: near, start: u, lo: i as f64 + piece.t0, hi: i as f64 + piece.t1, convex });
                    continue;
                };
                let (dl, dr) = (self.pieces[l as usize].box_distance2(p), self.pieces[r as usize].box_distance2(p));
                let (near, far) = if dl <= dr { ((l, dl), (r, dr)) } else { ((r, dr), (l, dl)) };
                stack[waiting] = far;
                stack[waiting + 1] = near;
                waiting += 2;
            }
            for f in &flat {
                if f.lower <= best.0 {
                    let (d, u) = self.newton(p, f.start, f.lo, f.hi, f.convex);
                    if d < best.0 {
                        best = (d, u);
                    }
                }
            }
        }
        (!best.1.is_nan() && best.0.sqrt() <= limit).then(|| (best.1, best.0.sqrt()))
    }

    /// The squared distance to the closest point of the curve over [lo, hi]
    /// (global parameters), and its parameter: Newton's iteration on
    /// (C(u) − p)·C′(u) = 0 from `start` (the chord's nearest point), kept
    /// in the interval, against both ends — unless the squared distance is
    /// `convex` over the interval and the iteration converged: then its one
    /// minimum is where the iteration stopped (inside, or at the end it was
    /// held to).
    fn newton(&self, p: DVec3, start: f64, lo: f64, hi: f64, convex: bool) -> (f64, f64) {
        let dist = |u: f64| (self.position(u) - p).length_squared();
        let mut u = start.clamp(lo, hi);
        let mut converged = false;
        // [lo, hi] lies in one segment (its middle names it, never the next one's start), whose Bézier
        // polygon gives C, C′ and C″ at once.
        let (i, _) = self.segment(0.5 * (lo + hi));
        let hull = &self.hulls[i];
        for _ in 0..8 {
            // g = (C − p)·C′, g′ = C′·C′ + (C − p)·C″.
            let (c, d, dd) = bezier_derivatives(hull, u - i as f64);
            let (g, g1) = ((c - p).dot(d), d.dot(d) + (c - p).dot(dd));
            if g1 <= 0.0 {
                break;
            }
            let next = (u - g / g1).clamp(lo, hi);
            // Newton converges quadratically: after a step of δ the error is about Kδ² (K = |g″/2g′|), so
            // a step under 1e-7 leaves about 1e-14 K, and another step would change u by no more.
            let done = (next - u).abs() < 1e-7;
            u = next;
            if done {
                converged = true;
                break;
            }
        }
        let d = dist(u);
        if convex && converged {
            return (d, u);
        }
        let (at_lo, at_hi) = (dist(lo), dist(hi));
        let mut best = if at_lo <= at_hi { (at_lo, lo) } else { (at_hi, hi) };
        if d < best.0 {
            best = (d, u);
        }
        best
    }

    /// The curve's points' box grown by `margin`.
    #[must_use]
    pub fn bounds(&self, margin: f64) -> crate::Aabb {
        // Catmull–Rom segments stay near their points; pad by the longest segment.
        let pad = match self.kind {
            // B-splines and Bézier curves stay in their control polygon's hull.
            CurveKind::Polyline | CurveKind::BSpline | CurveKind::Bezier => 0.0,
            CurveKind::CatmullRom => self.points.windows(2).map(|w| (w[1] - w[0]).length()).fold(0.0, f64::max) * 0.5,
        };
        crate::Aabb::from_points(self.points.iter().copied())
            .unwrap_or(crate::Aabb::new(self.points[0], self.points[0]))
            .expanded(margin + pad)
    }
}

/// C(t), C′(t) and C″(t) of a Bézier control polygon, by de Casteljau's
/// algorithm down to its last three points.
#[inline]
fn bezier_derivatives(ctrl: &[DVec3], t: f64) -> (DVec3, DVec3, DVec3) {
    let n = ctrl.len() - 1;
    if n == 0 {
        return (ctrl[0], DVec3::ZERO, DVec3::ZERO);
    }
    if n == 1 {
        return (ctrl[0] * (1.0 - t) + ctrl[1] * t, ctrl[1] - ctrl[0], DVec3::ZERO);
    }
    let s = 1.0 - t;
    let (a, b, c) = if let &[q0, q1, q2, q3] = ctrl {
        // A cubic (every kind but long Bézier curves): its one level written out.
        (q0 * s + q1 * t, q1 * s + q2 * t, q2 * s + q3 * t)
    } else {
        let mut level: Poly = ctrl.into();
        for j in 0..n - 2 {
            for k in 0..n - j {
                level[k] = level[k] * s + level[k + 1] * t;
            }
        }
        (level[0], level[1], level[2])
    };
    let (l, r) = (a * s + b * t, b * s + c * t);
    let nf = n as f64;
    (l * s + r * t, (r - l) * nf, (a - 2.0 * b + c) * (nf * (nf - 1.0)))
}

/// De Casteljau's split of a Bézier control polygon at t: the polygons of [0, t] and [t, 1].
fn split(points: &[DVec3], t: f64) -> (Poly, Poly) {
    let mut level: Poly = points.into();
    let n = level.len();
    let mut left = Poly::with_capacity(n);
    let mut right = Poly::with_capacity(n);
    for j in 0..n {
        left.push(level[0]);
        right.push(level[n - 1 - j]);
        for k in 0..n - 1 - j {
            level[k] = level[k] * (1.0 - t) + level[k + 1] * t;
        }
    }
    right.reverse();
    (left, right)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bsplines_and_bezier_curves_evaluate_and_differentiate() {
        let pts = vec![DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0), DVec3::new(2.0, -1.0, 0.5), DVec3::new(3.0, 0.0, 0.0)];
        for kind in [CurveKind::BSpline, CurveKind::Bezier] {
            let c = Curve::new(pts.clone(), kind).unwrap();
            // Both pass through the end points.
            assert!((c.eval(0.0).0 - pts[0]).length() < 1e-14 && (c.eval(3.0).0 - pts[3]).length() < 1e-14, "{kind:?}");
            let h = 1e-6;
            for k in 1..30 {
                let u = f64::from(k) / 10.0;
                let fd = (c.eval(u + h).0 - c.eval(u - h).0) / (2.0 * h);
                assert!((c.eval(u).1 - fd).length() < 1e-6, "{kind:?} at {u}");
                // Every point lies in its segment's box.
                let (i, _) = c.segment(u);
                assert!(c.box_distance(i, c.eval(u).0) < 1e-12, "{kind:?} at {u}");
            }
        }
        // The cubic Bézier of four points in closed form.
        let c = Curve::new(pts.clone(), CurveKind::Bezier).unwrap();
        let t: f64 = 0.3;
        let s = 1.0 - t;
        let expect = pts[0] * s.powi(3) + pts[1] * 3.0 * s * s * t + pts[2] * 3.0 * s * t * t + pts[3] * t.powi(3);
        assert!((c.eval(3.0 * t).0 - expect).length() < 1e-14);
        // The B-spline's C² joins.
        let b = Curve::new(pts, CurveKind::BSpline).unwrap();
        for u in [1.0, 2.0] {
            assert!((b.eval(u - 1e-9).1 - b.eval(u + 1e-9).1).length() < 1e-6);
        }
    }

    #[test]
    fn catmull_rom_interpolates_with_continuous_tangents() {
        let c = Curve::new(
            vec![DVec3::ZERO, DVec3::new(1.0, 0.5, 0.0), DVec3::new(2.0, -0.5, 0.3), DVec3::new(3.0, 0.0, 0.0)],
            CurveKind::CatmullRom,
        )
        .unwrap();
        for (i, p) in c.points().iter().enumerate() {
            assert!((c.eval(i as f64).0 - *p).length() < 1e-14);
        }
        for u in [1.0, 2.0] {
            let (a, b) = (c.eval(u - 1e-9).1, c.eval(u + 1e-9).1);
            assert!((a - b).length() < 1e-6);
        }
        let h = 1e-6;
        for k in 1..30 {
            let u = f64::from(k) / 10.0;
            let fd = (c.eval(u + h).0 - c.eval(u - h).0) / (2.0 * h);
            assert!((c.eval(u).1 - fd).length() < 1e-6);
        }
    }

    /// Closest points on a curve with several local minima (an S whose two
    /// arms pass near the query point): the global one is found.
    #[test]
    fn closest_points_are_global() {
        let pts: Vec<DVec3> = (0..9)
            .map(|k| {
                let a = f64::from(k) / 8.0 * std::f64::consts::TAU;
                DVec3::new(a.cos() * (1.0 + 0.1 * f64::from(k)), a.sin(), 0.0)
            })
            .collect();
        for kind in [CurveKind::Polyline, CurveKind::CatmullRom, CurveKind::BSpline, CurveKind::Bezier] {
            let c = Curve::new(pts.clone(), kind).unwrap();
            for q in crate::testing::cloud(200, DVec3::ZERO, 2.0) {
                let u = c.closest(q);
                let d = (c.eval(u).0 - q).length();
                let brute =
                    (0..=8000).map(|k| (c.eval(f64::from(k) / 1000.0).0 - q).length()).fold(f64::INFINITY, f64::min);
                assert!(d <= brute + 1e-9, "{kind:?} {q:?}: {d} vs {brute}");
            }
        }
    }

    /// Every piece's bounds hold along it: |C′| ≥ speed, |C″| ≤ bend and
    /// |C − a| ≤ spread, sampled on curves of each curved kind (the closest
    /// point skips a piece's ends on them).
    #[test]
    fn the_pieces_bounds_hold_along_them() {
        let pts: Vec<DVec3> = (0..9)
            .map(|k| {
                let a = f64::from(k) / 8.0 * std::f64::consts::TAU;
                DVec3::new(a.cos() * (1.0 + 0.1 * f64::from(k)), a.sin(), 0.2 * (a * 3.0).sin())
            })
            .collect();
        let mut convex = 0;
        for kind in [CurveKind::CatmullRom, CurveKind::BSpline, CurveKind::Bezier] {
            let c = Curve::new(pts.clone(), kind).unwrap();
            for (i, &root) in c.roots.iter().enumerate() {
                let mut todo = vec![root];
                while let Some(k) = todo.pop() {
                    let piece = &c.pieces[k as usize];
                    if let Some((l, r)) = piece.halves {
                        todo.extend([l, r]);
                    }
                    convex += usize::from(piece.speed > 0.0 && piece.bend.is_finite());
                    for j in 0..=50 {
                        let t = piece.t0 + (piece.t1 - piece.t0) * f64::from(j) / 50.0;
                        let (pos, d, dd) = bezier_derivatives(&c.hulls[i], t);
                        assert!(
                            d.length() >= piece.speed * (1.0 - 1e-12),
                            "{kind:?} {i} {t}: {} < {}",
                            d.length(),
                            piece.speed
                        );
                        assert!(dd.length() <= piece.bend * (1.0 + 1e-12) + 1e-12, "{kind:?} {i} {t}");
                        assert!((pos - piece.a).length() <= piece.spread * (1.0 + 1e-12) + 1e-12, "{kind:?} {i} {t}");
                    }
                }
            }
        }
        // The bounds are not vacuous: most pieces show a speed.
        assert!(convex > 20, "{convex}");
    }

    #[test]
    fn bad_curves_are_refused() {
        assert!(Curve::new(vec![DVec3::ZERO], CurveKind::Polyline).is_err());
        assert_eq!(Curve::new(vec![DVec3::ZERO, DVec3::ZERO], CurveKind::Polyline).unwrap_err().field(), "points[1]");
        assert!(Curve::new(vec![DVec3::ZERO, DVec3::NAN], CurveKind::CatmullRom).is_err());
    }
}
