//! PyGeM's FFD parameter files (`.prm`), read and written.
//!
//! The format is Python's `configparser` INI dialect as PyGeM writes it:
//!
//! ```text
//! [Box info]
//! n control points x: 3        (also y, z)
//! box length x: 2.0            (also y, z)
//! box origin x: -1.0           (also y, z)
//! rotation angle x: 0.0        (degrees; also y, z)
//!
//! [Parameters weights]
//! parameter x: 0   0   0   0.0
//!              1   2   0   0.25
//! parameter y: …               (also z)
//! ```
//!
//! Keys are case-insensitive and take `:` or `=`; lines starting with `#` or
//! `;` are comments; an indented line continues the previous key's value. Each
//! line of a `parameter` value is `i j k weight`, the weight being the control
//! point's displacement along the box's own axis as a fraction of the box's
//! length; entries left out are 0, a repeated entry keeps the last value.
//! PyGeM's FFD from these numbers is [`Prm::to_ffd`]: R = R_x·R_y·R_z about the
//! origin, u = diag(1/L)·Rᵀ·(p − o), u' = u + Σ B B B μ on the closed unit
//! cube, p' = o + R·diag(L)·u' — the Bernstein [`super::ffd::Ffd`].
//!
//! The parser is written here: it is small, it must report line numbers, and no
//! maintained crate reads this dialect's continuation lines.

use glam::DVec3;
use std::fmt::Write as _;

/// An error in a `.prm` file, with its 1-based line (0 when the file as a whole
/// lacks something).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}{message}", if *line > 0 { format!("line {line}: ") } else { String::new() })]
pub struct PrmError {
    /// The line at fault, 1-based; 0 for a missing key.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// The contents of a PyGeM FFD parameter file.
#[derive(Clone, Debug, PartialEq)]
pub struct Prm {
    /// Control points along x, y, z.
    pub control_points: [usize; 3],
    /// Box lengths along its own axes.
    pub lengths: [f64; 3],
    /// The corner of control point (0, 0, 0), the centre of rotation.
    pub origin: [f64; 3],
    /// Rotation angles about x, y, z in degrees.
    pub rotation_deg: [f64; 3],
    /// The weights μ (box units), index (i·n_y + j)·n_z + k.
    pub mu: Vec<DVec3>,
}

impl Default for Prm {
    fn default() -> Self {
        Self {
            control_points: [2, 2, 2],
            lengths: [1.0; 3],
            origin: [0.0; 3],
            rotation_deg: [0.0; 3],
            mu: vec![DVec3::ZERO; 8],
        }
    }
}

/// The largest lattice a `.prm` file may describe: 2^18 control points, far
/// beyond what PyGeM's own FFD evaluates in reasonable time, and small enough
/// that a short file claiming a huge lattice allocates little.
const MAX_POINTS: usize = 1 << 18;

struct Entry {
    section: String,
    key: String,
    line: usize,
    /// (line, text) of the value's lines, the first on the key's line.
    value: Vec<(usize, String)>,
}

fn entries(text: &str) -> Result<Vec<Entry>, PrmError> {
    let mut out: Vec<Entry> = Vec::new();
    let mut section: Option<String> = None;
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') || trimmed.starts_with(';') {
            continue;
        }
        let indented = raw.starts_with([' ', '\t']);
        if indented {
            if let Some(last) = out.last_mut() {
                last.value.push((line, trimmed.to_string()));
                continue;
            }
        }
        if let Some(name) = trimmed.strip_prefix('[') {
            let name = name
                .strip_suffix(']')
                .ok_or_else(|| PrmError { line, message: format!("section header without `]`: {trimmed}") })?;
            section = Some(name.trim().to_lowercase());
            continue;
        }
        let section =
            section.clone().ok_or_else(|| PrmError { line, message: "a key before any [section] header".into() })?;
        let split = trimmed
            .find([':', '='])
            .ok_or_else(|| PrmError { line, message: format!("expected `key: value`, got `{trimmed}`") })?;
        let key = trimmed[..split].trim().to_lowercase();
        let value = trimmed[split + 1..].trim().to_string();
        let value = if value.is_empty() { Vec::new() } else { vec![(line, value)] };
        out.push(Entry { section, key, line, value });
    }
    Ok(out)
}

impl Prm {
    /// Parses the text of a `.prm` file.
    ///
    /// # Errors
    /// A malformed line, a missing key, a bad number or an index outside the
    /// lattice, with its line.
    pub fn parse(text: &str) -> Result<Self, PrmError> {
        let all = entries(text)?;
        let find = |section: &str, key: &str| {
            all.iter().rev().find(|e| e.section == section && e.key == key).ok_or_else(|| PrmError {
                line: 0,
                message: format!("missing `{key}` in section [{}]", title(section)),
            })
        };
        let single = |key: &str| -> Result<(usize, String), PrmError> {
            let e = find("box info", key)?;
            match e.value.as_slice() {
                [(line, v)] => Ok((*line, v.clone())),
                _ => Err(PrmError { line: e.line, message: format!("`{key}` needs one value") }),
            }
        };
        let float = |key: &str| -> Result<f64, PrmError> {
            let (line, v) = single(key)?;
            let x: f64 =
                v.parse().map_err(|_| PrmError { line, message: format!("`{key}`: `{v}` is not a number") })?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(PrmError { line, message: format!("`{key}` must be finite, got {v}") })
            }
        };
        let mut p = Self::default();
        for (a, axis) in ["x", "y", "z"].into_iter().enumerate() {
            let key = format!("n control points {axis}");
            let (line, v) = single(&key)?;
            let n: usize = v
                .parse()
                .ok()
                .filter(|&n| n >= 1)
                .ok_or_else(|| PrmError { line, message: format!("`{key}`: `{v}` is not a count ≥ 1") })?;
            p.control_points[a] = n;
            p.lengths[a] = float(&format!("box length {axis}"))?;
            if p.lengths[a] <= 0.0 {
                let (line, _) = single(&format!("box length {axis}"))?;
                return Err(PrmError { line, message: format!("`box length {axis}` must be > 0") });
            }
            p.origin[a] = float(&format!("box origin {axis}"))?;
            p.rotation_deg[a] = float(&format!("rotation angle {axis}"))?;
        }
        let [nx, ny, nz] = p.control_points;
        let total = nx.checked_mul(ny).and_then(|v| v.checked_mul(nz)).filter(|&t| t <= MAX_POINTS);
        let total = total.ok_or_else(|| PrmError {
            line: find("box info", "n control points z").map_or(0, |e| e.line),
            message: format!("a lattice of {nx}×{ny}×{nz} control points is too large (at most {MAX_POINTS})"),
        })?;
        p.mu = vec![DVec3::ZERO; total];
        for (a, axis) in ["x", "y", "z"].into_iter().enumerate() {
            let key = format!("parameter {axis}");
            let Ok(e) = find("parameters weights", &key) else {
                continue; // all zero
            };
            for (line, row) in &e.value {
                let line = *line;
                let fields: Vec<&str> = row.split_whitespace().collect();
                let [i, j, k, w] = fields.as_slice() else {
                    return Err(PrmError { line, message: format!("`{key}`: expected `i j k weight`, got `{row}`") });
                };
                let index = |s: &str, n: usize, name: &str| {
                    s.parse::<usize>().ok().filter(|&v| v < n).ok_or_else(|| PrmError {
                        line,
                        message: format!("`{key}`: {name} index `{s}` is not in 0..{n}"),
                    })
                };
                let (i, j, k) = (index(i, nx, "x")?, index(j, ny, "y")?, index(k, nz, "z")?);
                let w: f64 = w
                    .parse()
                    .ok()
                    .filter(|w: &f64| w.is_finite())
                    .ok_or_else(|| PrmError { line, message: format!("`{key}`: `{w}` is not a finite number") })?;
                p.mu[(i * ny + j) * nz + k][a] = w;
            }
        }
        Ok(p)
    }

    /// The file's text, byte for byte what PyGeM's `FFD.write_parameters`
    /// writes (its comments, every weight listed, numbers spelt as Python's
    /// `str` spells them); the numbers read back exactly.
    #[must_use]
    pub fn to_text(&self) -> String {
        let axes = ["x", "y", "z"];
        let mut s = String::from(
            "\n[Box info]\n# This section collects all the properties of the FFD bounding box.\n\n\
             # n control points indicates the number of control points in each direction (x, y, z).\n\
             # For example, to create a 2 x 3 x 2 grid, use the following: n control points: 2, 3, 2\n",
        );
        for (a, axis) in axes.iter().enumerate() {
            let _ = writeln!(s, "n control points {axis}: {}", self.control_points[a]);
        }
        s.push_str(
            "\n# box length indicates the length of the FFD bounding box along the three canonical directions (x, y, z).\n\
             # It uses the local coordinate system.\n\
             # For example to create a 2 x 1.5 x 3 meters box use the following: box length: 2.0, 1.5, 3.0\n",
        );
        for (a, axis) in axes.iter().enumerate() {
            let _ = writeln!(s, "box length {axis}: {}", python_float(self.lengths[a]));
        }
        s.push_str(
            "\n# box origin indicates the x, y, and z coordinates of the origin of the FFD bounding box. That is center of\n\
             # rotation of the bounding box. It corresponds to the point coordinates with position [0][0][0].\n\
             # See section \"Parameters weights\" for more details.\n\
             # For example, if the origin is equal to 0., 0., 0., use the following: box origin: 0., 0., 0.\n",
        );
        for (a, axis) in axes.iter().enumerate() {
            let _ = writeln!(s, "box origin {axis}: {}", python_float(self.origin[a]));
        }
        s.push_str(
            "\n# rotation angle indicates the rotation angle around the x, y, and z axis of the FFD bounding box in degrees.\n\
             # The rotation is done with respect to the box origin.\n\
             # For example, to rotate the box by 2 deg along the z direction, use the following: rotation angle: 0., 0., 2.\n",
        );
        for (a, axis) in axes.iter().enumerate() {
            let _ = writeln!(s, "rotation angle {axis}: {}", python_float(self.rotation_deg[a]));
        }
        s.push_str(
            "\n\n[Parameters weights]\n\
             # This section describes the weights of the FFD control points.\n\
             # We adopt the following convention:\n\
             # For example with a 2x2x2 grid of control points we have to fill a 2x2x2 matrix of weights.\n\
             # If a weight is equal to zero you can discard the line since the default is zero.\n\
             #\n\
             # | x index | y index | z index | weight |\n\
             #  --------------------------------------\n\
             # |    0    |    0    |    0    |  1.0   |\n\
             # |    0    |    1    |    1    |  0.0   | --> you can erase this line without effects\n\
             # |    0    |    1    |    0    | -2.1   |\n\
             # |    0    |    0    |    1    |  3.4   |\n",
        );
        let [nx, ny, nz] = self.control_points;
        for (a, axis) in axes.iter().enumerate() {
            let _ = write!(
                s,
                "\n# parameter {axis} collects the displacements along {axis}, normalized with the box length {axis}.\nparameter {axis}:"
            );
            let mut first = true;
            for i in 0..nx {
                for j in 0..ny {
                    for k in 0..nz {
                        let w = self.mu.get((i * ny + j) * nz + k).map_or(0.0, |m| m[a]);
                        let pad = if first { " " } else { "             " };
                        first = false;
                        let _ = writeln!(s, "{pad}{i}   {j}   {k}   {}", python_float(w));
                    }
                }
            }
        }
        s
    }
}

/// A float as Python's `str` (and `repr`) spells it: the shortest digits
/// that read back exactly, as Rust's `{:?}` finds them, in Python's notation
/// (`1e-05`, `1.5e+16`, `inf`, `nan`).
#[must_use]
pub(crate) fn python_float(v: f64) -> String {
    if v.is_nan() {
        return "nan".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let rust = format!("{v:?}");
    let Some((mantissa, exponent)) = rust.split_once('e') else {
        return rust;
    };
    let (sign, digits) = match exponent.strip_prefix('-') {
        Some(d) => ('-', d),
        None => ('+', exponent),
    };
    format!("{mantissa}e{sign}{digits:0>2}")
}

fn title(section: &str) -> &str {
    match section {
        "box info" => "Box info",
        "parameters weights" => "Parameters weights",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Deformation;
    use glam::DMat3;

    const SAMPLE: &str = "
[Box info]
# comment
n control points x: 3
n control points y: 2
N Control Points Z = 2
box length x: 2.0
box length y: 1.5
box length z: 1.0
box origin x: -1.0
box origin y: -0.75
box origin z: -0.5
rotation angle x: 10.0
rotation angle y: -20.0
rotation angle z: 30.0

[Parameters weights]
parameter x: 1   0   0   0.2
             1   1   1   -0.1

; another comment style
parameter y: 2   1   0   0.3
parameter z:
    0 0 1 0.05
    0 0 1 0.15
";

    #[test]
    fn parses_pygem_files() {
        let p = Prm::parse(SAMPLE).unwrap();
        assert_eq!(p.control_points, [3, 2, 2]);
        assert_eq!(p.lengths, [2.0, 1.5, 1.0]);
        assert_eq!(p.origin, [-1.0, -0.75, -0.5]);
        assert_eq!(p.rotation_deg, [10.0, -20.0, 30.0]);
        let at = |i: usize, j: usize, k: usize| p.mu[(i * 2 + j) * 2 + k];
        assert_eq!(at(1, 0, 0), DVec3::new(0.2, 0.0, 0.0));
        assert_eq!(at(1, 1, 1), DVec3::new(-0.1, 0.0, 0.0));
        assert_eq!(at(2, 1, 0), DVec3::new(0.0, 0.3, 0.0));
        assert_eq!(at(0, 0, 1), DVec3::new(0.0, 0.0, 0.15), "the last repeated entry wins");
        assert_eq!(p.mu.iter().filter(|m| **m != DVec3::ZERO).count(), 4);
    }

    proptest::proptest! {
        /// Hostile input never panics: every text parses or gives an error with a line.
        #[test]
        fn arbitrary_text_never_panics(text in "[\\[\\]a-z :=#;0-9.\\-\n\t]{0,400}") {
            let _ = Prm::parse(&text);
        }

        /// Mutations of a valid file either parse or name a line.
        #[test]
        fn mutated_files_fail_cleanly(cut in 0usize..700, insert in "[ 0-9a-z:=\n.-]{0,12}") {
            let mut text = SAMPLE.to_string();
            let at = (0..=cut.min(text.len())).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
            text.insert_str(at, &insert);
            if let Err(e) = Prm::parse(&text) {
                proptest::prop_assert!(e.line <= text.lines().count());
            }
        }
    }

    #[test]
    fn round_trips_exactly() {
        let mut p = Prm::parse(SAMPLE).unwrap();
        p.mu[3] = DVec3::new(0.1 + 0.2, -1.0 / 3.0, 1e-300);
        p.origin[1] = std::f64::consts::PI;
        let q = Prm::parse(&p.to_text()).unwrap();
        assert_eq!(p, q);
    }

    /// Python's own `repr` of these floats (CPython 3.11), the spelling
    /// PyGeM's files have.
    #[test]
    fn floats_are_spelt_as_python_spells_them() {
        for (v, python) in [
            (2.0, "2.0"),
            (0.25, "0.25"),
            (-0.1, "-0.1"),
            (1e-5, "1e-05"),
            (1.2345e-7, "1.2345e-07"),
            (0.0001, "0.0001"),
            (1e16, "1e+16"),
            (1.5e16, "1.5e+16"),
            (1e15, "1000000000000000.0"),
            (123_456_789_012_345_680.0, "1.2345678901234568e+17"),
            (5e-324, "5e-324"),
            (-0.0, "-0.0"),
            (1.0 / 3.0, "0.3333333333333333"),
            (1e300, "1e+300"),
            (-2.5e-10, "-2.5e-10"),
            (f64::INFINITY, "inf"),
            (f64::NAN, "nan"),
        ] {
            assert_eq!(python_float(v), python, "{v:e}");
            if v.is_finite() {
                assert_eq!(python.parse::<f64>().ok(), Some(v), "{python} reads back");
            }
        }
    }

    /// PyGeM's own files (written by its `FFD.write_parameters`, in
    /// `tests/pygem_reference/` of the Python crate): read, written again,
    /// the same bytes.
    #[test]
    fn pygems_written_files_are_written_again_byte_for_byte() {
        for text in [
            include_str!("../../../spacewarp-py/tests/pygem_reference/ffd_default_written.prm"),
            include_str!("../../../spacewarp-py/tests/pygem_reference/ffd_2x3x2_written.prm"),
        ] {
            assert_eq!(Prm::parse(text).unwrap().to_text(), text);
        }
    }

    #[test]
    fn errors_name_the_line() {
        let bad_index = SAMPLE.replace("2   1   0   0.3", "3   1   0   0.3");
        let e = Prm::parse(&bad_index).unwrap_err();
        assert_eq!(e.line, 22);
        assert!(e.to_string().contains("x index `3` is not in 0..3"), "{e}");
        let e = Prm::parse(&SAMPLE.replace("box length y: 1.5", "box length y: nan")).unwrap_err();
        assert_eq!(e.line, 8, "{e}");
        let e = Prm::parse(&SAMPLE.replace("box length y: 1.5", "box length y: -1")).unwrap_err();
        assert_eq!(e.line, 8, "{e}");
        let e = Prm::parse(&SAMPLE.replace("box origin z: -0.5\n", "")).unwrap_err();
        assert!(e.to_string().contains("missing `box origin z` in section [Box info]"), "{e}");
        let e = Prm::parse(&SAMPLE.replace("             1   1   1   -0.1", "             1   1   -0.1")).unwrap_err();
        assert_eq!(e.line, 19, "{e}");
        assert!(Prm::parse("n control points x: 3").unwrap_err().to_string().contains("line 1"));
        let e = Prm::parse(&SAMPLE.replace("n control points x: 3", "n control points x: 10000000")).unwrap_err();
        assert!(e.to_string().contains("too large"), "{e}");
    }

    /// PyGeM's FFD written out from its documented formula, term by term, as an
    /// independent reference: explicit binomials and powers, the rotation as the
    /// product of the three elementary matrices, and the map back.
    fn pygem_reference(p: &Prm, x: DVec3) -> DVec3 {
        let r = |a: f64, axis: usize| {
            let (s, c) = a.to_radians().sin_cos();
            match axis {
                0 => DMat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c]),
                1 => DMat3::from_cols_array(&[c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c]),
                _ => DMat3::from_cols_array(&[c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0]),
            }
        };
        let rot = r(p.rotation_deg[0], 0) * r(p.rotation_deg[1], 1) * r(p.rotation_deg[2], 2);
        let o = DVec3::from_array(p.origin);
        let l = DVec3::from_array(p.lengths);
        let u = (rot.transpose() * (x - o)) / l;
        if u.min_element() < 0.0 || u.max_element() > 1.0 {
            return x;
        }
        let [nx, ny, nz] = p.control_points;
        let binom = |n: usize, k: usize| (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64);
        let b = |n: usize, i: usize, t: f64| binom(n - 1, i) * t.powi(i as i32) * (1.0 - t).powi((n - 1 - i) as i32);
        let mut shift = DVec3::ZERO;
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    shift += b(nx, i, u.x) * b(ny, j, u.y) * b(nz, k, u.z) * p.mu[(i * ny + j) * nz + k];
                }
            }
        }
        o + rot * ((u + shift) * l)
    }

    #[test]
    fn agrees_with_pygems_formula() {
        let mut p = Prm::parse(SAMPLE).unwrap();
        // Every weight non-zero, boundary ones included (PyGeM allows them).
        for (n, m) in p.mu.iter_mut().enumerate() {
            let t = n as f64;
            *m += DVec3::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 1.3).sin()) * 0.2;
        }
        let f = p.to_ffd().unwrap();
        let lattice = f.lattice();
        let mut inside = 0;
        for q in crate::testing::cloud(5000, DVec3::ZERO, 1.2) {
            let expected = pygem_reference(&p, q);
            inside += usize::from(expected != q);
            assert!((f.apply(q) - expected).length() < 1e-10, "{q:?}: {:?} vs {expected:?}", f.apply(q));
        }
        assert!(inside > 800, "{inside} points inside the rotated box");
        // On the boundary (faces, edges, corners), where u is exactly 0 or 1: an
        // unrotated box with dyadic numbers, so that u is computed exactly.
        let mut q = p.clone();
        q.rotation_deg = [0.0; 3];
        q.lengths = [2.0, 1.0, 0.5];
        q.origin = [-1.0, -0.75, -0.25];
        let g = q.to_ffd().unwrap();
        for n in 0..27 {
            let u = DVec3::new(f64::from(n % 3), f64::from((n / 3) % 3), f64::from(n / 9)) * 0.5;
            let x = g.lattice().to_world(u);
            let expected = pygem_reference(&q, x);
            assert!((g.apply(x) - expected).length() < 1e-10, "boundary {u:?}");
            if n != 13 {
                assert_ne!(expected, x, "the boundary point {u:?} moves: boundary weights are not zero");
            }
        }
        // Outside, just past a face: unchanged.
        let x = lattice.to_world(DVec3::new(1.0 + 1e-9, 0.5, 0.5));
        assert_eq!(f.apply(x), x);
        assert_eq!(pygem_reference(&p, x), x);
    }
}
