//! A hexahedral O-grid around a NACA four-digit symmetric section, extruded
//! along z: the kind of body-fitted volume mesh that CFD shape optimisation
//! morphs, made here so that examples and tests need no download.

use super::VolumeMesh;
use glam::DVec3;
use spacewarp::math::real::{powi, sin_cos};

/// The parameters of [`airfoil_grid`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirfoilGrid {
    /// Cells around the section.
    pub around: usize,
    /// Cells from the section out to the far field.
    pub out: usize,
    /// Cell layers along the span (z).
    pub layers: usize,
    /// The thickness as a fraction of the chord (NACA 00tt: 0.12 for 0012).
    pub thickness: f64,
    /// The far field's radius, in chords, about the mid-chord.
    pub radius: f64,
    /// The span (the extrusion's length along z).
    pub span: f64,
}

impl Default for AirfoilGrid {
    fn default() -> Self {
        Self { around: 96, out: 24, layers: 4, thickness: 0.12, radius: 3.0, span: 0.5 }
    }
}

/// The NACA 00tt half-thickness at x ∈ [0, 1] (chord 1, the trailing edge closed).
fn half_thickness(x: f64, t: f64) -> f64 {
    5.0 * t * (0.2969 * x.sqrt() - 0.1260 * x - 0.3516 * x * x + 0.2843 * powi(x, 3) - 0.1036 * powi(x, 4))
}

/// The O-grid: the section (chord from x = 0 to 1, z from 0 to the span)
/// in the middle, a circle of the given radius about (0.5, 0) outside, and
/// rings between them spaced geometrically (fine at the wall). Every cell is
/// a positively oriented hexahedron (VTK's order).
///
/// # Errors
/// Too few cells (at least 8 around, 1 out and 1 layer), a thickness outside
/// (0, 0.4], or a radius or span that is not positive, or a radius that
/// leaves no room around the section.
pub fn airfoil_grid(g: AirfoilGrid) -> Result<VolumeMesh, String> {
    if g.around < 8 || g.out < 1 || g.layers < 1 {
        return Err(format!(
            "need at least 8 cells around, 1 out and 1 layer, got {}, {}, {}",
            g.around, g.out, g.layers
        ));
    }
    if !(g.thickness > 0.0 && g.thickness <= 0.4) {
        return Err(format!("thickness must lie in (0, 0.4], got {}", g.thickness));
    }
    if !(g.radius.is_finite() && g.radius > 1.0 && g.span.is_finite() && g.span > 0.0) {
        return Err(format!("radius must exceed 1 chord and span be positive, got {} and {}", g.radius, g.span));
    }
    let (ni, nj, nk) = (g.around, g.out, g.layers);
    let ring = |i: usize| -> (DVec3, DVec3) {
        let theta = std::f64::consts::TAU * i as f64 / ni as f64;
        let (sin, cos) = sin_cos(theta);
        let x = 0.5 * (1.0 + cos);
        let y = half_thickness(x, g.thickness).copysign(sin);
        let inner = DVec3::new(x, if sin.abs() < 1e-15 { 0.0 } else { y }, 0.0);
        let outer = DVec3::new(0.5 + g.radius * cos, g.radius * sin, 0.0);
        (inner, outer)
    };
    // Geometric spacing, each ring 1.15 times as far from the last as the one before.
    let ratio: f64 = 1.15;
    let total: f64 = (0..nj).map(|j| powi(ratio, j as i32)).sum();
    let mut s = vec![0.0; nj + 1];
    for j in 1..=nj {
        s[j] = s[j - 1] + powi(ratio, j as i32 - 1) / total;
    }
    let index = |i: usize, j: usize, k: usize| (k * (nj + 1) + j) * ni + i % ni;
    let mut points = vec![DVec3::ZERO; ni * (nj + 1) * (nk + 1)];
    for k in 0..=nk {
        let z = g.span * k as f64 / nk as f64;
        for i in 0..ni {
            let (a, b) = ring(i);
            for (j, &sj) in s.iter().enumerate() {
                points[index(i, j, k)] = a.lerp(b, sj) + DVec3::Z * z;
            }
        }
    }
    let mut cells = Vec::with_capacity(ni * nj * nk);
    for k in 0..nk {
        for j in 0..nj {
            for i in 0..ni {
                // Radial, then around, then along z: a right-handed corner.
                let base = [index(i, j, k), index(i, j + 1, k), index(i + 1, j + 1, k), index(i + 1, j, k)];
                let top = base.map(|n| n + (nj + 1) * ni);
                cells.push(("hexahedron", [base, top].concat()));
            }
        }
    }
    VolumeMesh::new(points, &cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cell_is_valid_and_the_wall_is_the_section() {
        let m = airfoil_grid(AirfoilGrid::default()).expect("valid parameters");
        let c = m.certificate();
        assert_eq!((c.summary.measured, c.summary.inverted), (96 * 24 * 4, 0));
        assert!(c.summary.min.is_some_and(|v| v > 0.05 && v <= 1.0), "{:?}", c.summary.min);
        // The inner ring lies on the section, |y| = y_t(x).
        for p in &m.points()[..96] {
            assert!((p.y.abs() - half_thickness(p.x, 0.12)).abs() < 1e-12);
        }
        // NACA 0012 is 12 % thick, at 30 % of the chord.
        assert!((2.0 * half_thickness(0.3, 0.12) - 0.12).abs() < 2e-4);
        assert!(airfoil_grid(AirfoilGrid { around: 4, ..AirfoilGrid::default() }).is_err());
        assert!(airfoil_grid(AirfoilGrid { radius: f64::NAN, ..AirfoilGrid::default() }).is_err());
    }
}
