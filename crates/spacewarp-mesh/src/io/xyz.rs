//! XYZ point lists: one point per line, 3 numbers or 6 with a normal, separated
//! by whitespace or commas; `#` starts a comment; a first line of words (a CSV
//! header) is skipped.

use super::{mesh_fault, number, Fault};
use crate::Mesh;
use glam::DVec3;
use std::fmt::Write;

/// Reads an XYZ file one line at a time (the whole-file reader and the
/// chunked one of [`crate::stream`] share it).
#[derive(Debug, Default)]
pub(crate) struct Lines {
    width: Option<usize>,
    seen_content: bool,
}

impl Lines {
    /// The point on `raw` (line number `line`): its position and, in files of
    /// 6 numbers, its normal; `None` for a blank, comment or header line.
    pub(crate) fn parse(&mut self, raw: &str, line: usize) -> Result<Option<(DVec3, Option<DVec3>)>, Fault> {
        let content = raw.split('#').next().unwrap_or("");
        let mut toks = [""; 7];
        let mut n = 0;
        for t in content.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()) {
            if n < toks.len() {
                toks[n] = t;
            }
            n += 1;
        }
        if n == 0 {
            return Ok(None);
        }
        let first = !self.seen_content;
        self.seen_content = true;
        if first && toks[..n.min(7)].iter().all(|t| t.parse::<f64>().is_err()) {
            return Ok(None); // a header
        }
        if n != 3 && n != 6 {
            return Err(Fault::line(line, format!("expected 3 numbers (x y z) or 6 (x y z nx ny nz), found {n}")));
        }
        match self.width {
            None => self.width = Some(n),
            Some(w) if w != n => return Err(Fault::line(line, format!("{n} numbers here, {w} on the lines before"))),
            Some(_) => {}
        }
        let mut v = [0.0; 6];
        for k in 0..n {
            v[k] = number(toks[k], line, ["x", "y", "z", "nx", "ny", "nz"][k])?;
        }
        let p = DVec3::new(v[0], v[1], v[2]);
        Ok(Some((p, (n == 6).then(|| DVec3::new(v[3], v[4], v[5])))))
    }
}

pub(crate) fn read(text: &str) -> Result<Mesh, Fault> {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut lines_of = Vec::new();
    let mut lines = Lines::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        if let Some((p, n)) = lines.parse(raw, line)? {
            positions.push(p);
            normals.extend(n);
            lines_of.push(line);
        }
    }
    if positions.is_empty() {
        return Err(Fault::file("no point in the file"));
    }
    let mesh = Mesh::points(positions).map_err(|e| mesh_fault(e, &lines_of, &[]))?;
    if normals.is_empty() {
        Ok(mesh)
    } else {
        mesh.with_normals(normals).map_err(|e| Fault::file(e.to_string()))
    }
}

/// Appends a point's line: shortest round-trip decimals.
pub(crate) fn line(out: &mut String, p: DVec3, n: Option<DVec3>) {
    let _ = match n {
        Some(n) => writeln!(out, "{} {} {} {} {} {}", p.x, p.y, p.z, n.x, n.y, n.z),
        None => writeln!(out, "{} {} {}", p.x, p.y, p.z),
    };
}

pub(crate) fn write(mesh: &Mesh) -> String {
    let mut s = String::with_capacity(mesh.vertex_count() * 64);
    for (i, &p) in mesh.positions().iter().enumerate() {
        line(&mut s, p, mesh.normals().map(|n| n[i]));
    }
    s
}
