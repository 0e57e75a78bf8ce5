//! Object File Format: `OFF` (or `NOFF` with normals), counts, vertices, faces.

use super::{mesh_fault, number, Fault};
use crate::Mesh;
use glam::DVec3;
use std::fmt::Write;

pub(crate) fn read(text: &str) -> Result<Mesh, Fault> {
    // Tokens with their line numbers, comments removed.
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty());
    let (hl, header) = lines.next().ok_or_else(|| Fault::file("the file is empty"))?;
    let mut head = header.split_whitespace();
    let magic = head.next().unwrap_or("");
    let with_normals = match magic {
        "OFF" => false,
        "NOFF" => true,
        _ => return Err(Fault::line(hl, format!("expected `OFF` or `NOFF`, found `{magic}`"))),
    };
    let rest: Vec<&str> = head.collect();
    let (cl, counts) = if rest.is_empty() {
        let (l, c) = lines.next().ok_or_else(|| Fault::line(hl, "missing the vertex and face counts"))?;
        (l, c.split_whitespace().collect::<Vec<_>>())
    } else {
        (hl, rest)
    };
    if counts.len() < 2 {
        return Err(Fault::line(cl, "expected the counts `vertices faces edges`"));
    }
    let count = |s: &str, what: &str| {
        s.parse::<usize>().map_err(|_| Fault::line(cl, format!("expected the {what} count, found `{s}`")))
    };
    let (nv, nf) = (count(counts[0], "vertex")?, count(counts[1], "face")?);
    let mut positions = Vec::with_capacity(nv.min(1 << 24));
    let mut normals = Vec::new();
    let mut vertex_lines = Vec::new();
    for k in 0..nv {
        let (l, s) = lines.next().ok_or_else(|| Fault::file(format!("the file ends after {k} of {nv} vertices")))?;
        let t: Vec<&str> = s.split_whitespace().collect();
        let need = if with_normals { 6 } else { 3 };
        if t.len() < need {
            return Err(Fault::line(l, format!("a vertex needs {need} numbers, found {}", t.len())));
        }
        positions.push(DVec3::new(number(t[0], l, "x")?, number(t[1], l, "y")?, number(t[2], l, "z")?));
        if with_normals {
            normals.push(DVec3::new(number(t[3], l, "nx")?, number(t[4], l, "ny")?, number(t[5], l, "nz")?));
        }
        vertex_lines.push(l);
    }
    let mut faces = Vec::new();
    let mut face_lines = Vec::new();
    for k in 0..nf {
        let (l, s) = lines.next().ok_or_else(|| Fault::file(format!("the file ends after {k} of {nf} faces")))?;
        let t: Vec<&str> = s.split_whitespace().collect();
        let n: usize = t
            .first()
            .and_then(|x| x.parse().ok())
            .ok_or_else(|| Fault::line(l, "a face starts with its vertex count"))?;
        if n < 3 || n >= t.len() {
            return Err(Fault::line(l, format!("a face needs at least 3 vertex indices, and its count ({n}) of them")));
        }
        let idx = t[1..=n]
            .iter()
            .map(|x| x.parse::<u32>().map_err(|_| Fault::line(l, format!("expected a vertex index, found `{x}`"))))
            .collect::<Result<Vec<u32>, _>>()?;
        for j in 1..n - 1 {
            faces.push([idx[0], idx[j], idx[j + 1]]);
            face_lines.push(l);
        }
    }
    let mesh = Mesh::new(positions, faces).map_err(|e| mesh_fault(e, &vertex_lines, &face_lines))?;
    if with_normals {
        return mesh.with_normals(normals).map_err(|e| Fault::file(e.to_string()));
    }
    Ok(mesh)
}

pub(crate) fn write(mesh: &Mesh) -> String {
    let mut s = String::new();
    let normals = mesh.normals();
    let _ = writeln!(s, "{}", if normals.is_some() { "NOFF" } else { "OFF" });
    let _ = writeln!(s, "{} {} 0", mesh.vertex_count(), mesh.faces().len());
    for (i, p) in mesh.positions().iter().enumerate() {
        match normals {
            Some(n) => {
                let _ = writeln!(s, "{} {} {} {} {} {}", p.x, p.y, p.z, n[i].x, n[i].y, n[i].z);
            }
            None => {
                let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
            }
        }
    }
    for f in mesh.faces() {
        let _ = writeln!(s, "3 {} {} {}", f[0], f[1], f[2]);
    }
    s
}
