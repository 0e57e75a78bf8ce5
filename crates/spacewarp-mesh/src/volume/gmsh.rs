//! Gmsh 4.1 meshes (`.msh`), ASCII and binary, read in one forward pass.
//!
//! One parser serves three uses: reading a file into memory, writing a mesh
//! back over the file it came from, and deforming a file as it streams
//! ([`super::deform_file`]). It reads the file forward once, hands each block
//! of nodes and each element to a [`Visit`] (which may replace the nodes'
//! coordinates), and copies every other byte to the output when there is one.
//! Only `$MeshFormat`, `$Nodes` and `$Elements` are parsed; every other
//! section (entities, physical names, node and element data, anything
//! unknown) passes through byte for byte, and `$Nodes` keeps its blocks, tags
//! and parametric coordinates. A binary `$Nodes` changes only in its
//! coordinates' bytes; an ASCII one is written anew, each number in its
//! shortest exact form.

use super::forward::{Binary, Collect, Fault, Input, Put, Stop, Visit};
use super::{CellKind, Cells, Shape};
use crate::io::Location;
use glam::DVec3;
use rustc_hash::FxHashMap;
use std::fmt::Write as _;
use std::io::{BufRead, Write};

/// Gmsh's element types: meshio's name, the shape and the number of nodes.
pub(crate) fn element_type(t: i64) -> Option<(&'static str, Shape, usize)> {
    use Shape::*;
    Some(match t {
        1 => ("line", Line, 2),
        2 => ("triangle", Triangle, 3),
        3 => ("quad", Quad, 4),
        4 => ("tetra", Tetra, 4),
        5 => ("hexahedron", Hexahedron, 8),
        6 => ("wedge", Wedge, 6),
        7 => ("pyramid", Pyramid, 5),
        8 => ("line3", Line, 3),
        9 => ("triangle6", Triangle, 6),
        10 => ("quad9", Quad, 9),
        11 => ("tetra10", Tetra, 10),
        12 => ("hexahedron27", Hexahedron, 27),
        13 => ("wedge18", Wedge, 18),
        14 => ("pyramid14", Pyramid, 14),
        15 => ("vertex", Vertex, 1),
        16 => ("quad8", Quad, 8),
        17 => ("hexahedron20", Hexahedron, 20),
        18 => ("wedge15", Wedge, 15),
        19 => ("pyramid13", Pyramid, 13),
        20 => ("triangle9", Triangle, 9),
        21 => ("triangle10", Triangle, 10),
        22 => ("triangle12", Triangle, 12),
        23 => ("triangle15", Triangle, 15),
        24 => ("gmsh type 24 (15-node incomplete triangle)", Triangle, 15),
        25 => ("triangle21", Triangle, 21),
        26 => ("line4", Line, 4),
        27 => ("line5", Line, 5),
        28 => ("line6", Line, 6),
        29 => ("tetra20", Tetra, 20),
        30 => ("tetra35", Tetra, 35),
        31 => ("tetra56", Tetra, 56),
        92 => ("hexahedron64", Hexahedron, 64),
        93 => ("hexahedron125", Hexahedron, 125),
        _ => return None,
    })
}

/// The kind of a Gmsh element type.
pub(crate) fn kind_of(t: i64) -> CellKind {
    match element_type(t) {
        Some((name, shape, _)) => CellKind::new(name, shape),
        None => CellKind::new(format!("gmsh type {t}"), Shape::Other),
    }
}

impl<R: BufRead> Input<'_, R> {
    /// Past the data of a section: nothing but blank lines up to `$End…`,
    /// whose line is written; blank lines are copied while `copy` is on.
    fn end_of_section(&mut self) -> Result<(), Stop> {
        let marker = format!("$End{}", self.section);
        let expected = |s: &Self| s.fault(format!("expected {marker} after the section's data"));
        if !self.line[self.cur.min(self.line.len())..].trim_ascii().is_empty() {
            return Err(expected(self));
        }
        loop {
            let copy = std::mem::replace(&mut self.copy, false);
            let more = self.pull();
            self.copy = copy;
            if !more? {
                return Err(self.fault(format!("the file ends without {marker}")));
            }
            let t = self.line.trim_ascii_start();
            if t.starts_with(marker.as_bytes()) {
                self.cur = self.line.len();
                self.copy = true;
                return Self::emit(&mut self.out, &self.line);
            }
            if !t.is_empty() {
                return Err(expected(self));
            }
            if self.copy {
                Self::emit(&mut self.out, &self.line)?;
            }
        }
    }

    /// A section not parsed: its lines copied up to its `$End…` line.
    fn skip_section(&mut self, name: &str) -> Result<(), Stop> {
        let start = self.place();
        let marker = format!("$End{name}");
        loop {
            if !self.pull()? {
                return Err(Stop::Fault((start, format!("section ${name} has no {marker}"))));
            }
            if self.line.trim_ascii_start().starts_with(marker.as_bytes()) {
                self.cur = self.line.len();
                return Ok(());
            }
        }
    }
}

/// The state of a pass across sections.
#[derive(Default)]
struct Nodes {
    /// Node tag to index.
    index: FxHashMap<u64, usize>,
    count: usize,
    seen: bool,
}

/// `$Nodes`: each block handed to the visitor, and written back with the
/// coordinates it leaves.
fn nodes<R: BufRead>(input: &mut Input<'_, R>, state: &mut Nodes, visit: &mut dyn Visit) -> Result<(), Stop> {
    let ascii = input.binary.is_none();
    // An ASCII section is written anew; a binary one is copied but for its coordinates.
    input.copy = !ascii;
    let mut header = [0u64; 4];
    for (h, what) in header.iter_mut().zip([
        "the number of node blocks",
        "the number of nodes",
        "the least node tag",
        "the largest node tag",
    ]) {
        *h = input.size_any(what)?;
    }
    let mut text = String::new();
    if ascii {
        let _ = writeln!(text, "{} {} {} {}", header[0], header[1], header[2], header[3]);
    }
    let nb = input.count(header[0] as i64, "node block count", 1)?;
    let (mut tags, mut points, mut params) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..nb {
        let h = [
            input.int_any("an entity dimension")?,
            input.int_any("an entity tag")?,
            input.int_any("the parametric flag")?,
        ];
        let n = input.size_any("a block's node count")?;
        let n = input.count(n as i64, "node count", if ascii { 1 } else { 8 })?;
        tags.clear();
        for _ in 0..n {
            tags.push(input.size_any("a node tag")?);
        }
        let per = if h[2] != 0 { h[0].clamp(0, 3) as usize } else { 0 };
        points.clear();
        params.clear();
        input.copy = false;
        for _ in 0..n {
            points.push(DVec3::new(input.real_any("x")?, input.real_any("y")?, input.real_any("z")?));
            for _ in 0..per {
                params.push(input.real_any("a parametric coordinate")?);
            }
        }
        input.copy = !ascii;
        for (j, &tag) in tags.iter().enumerate() {
            if state.index.insert(tag, state.count + j).is_some() {
                return Err(Stop::Fault((Location::File, format!("node tag {tag} appears twice in $Nodes"))));
            }
        }
        if visit.nodes(state.count, &mut points).is_break() {
            return Err(Stop::Visitor);
        }
        state.count += n;
        if input.out.is_none() {
            continue;
        }
        if ascii {
            let _ = writeln!(text, "{} {} {} {}", h[0], h[1], h[2], n);
            for t in &tags {
                let _ = writeln!(text, "{t}");
            }
        }
        for (i, p) in points.iter().enumerate() {
            let extra = &params[i * per..(i + 1) * per];
            if ascii {
                let _ = write!(text, "{:?} {:?} {:?}", p.x, p.y, p.z);
                for u in extra {
                    let _ = write!(text, " {u:?}");
                }
                text.push('\n');
            } else {
                for v in p.to_array().into_iter().chain(extra.iter().copied()) {
                    input.put_real(v)?;
                }
            }
            if text.len() >= 1 << 16 {
                Input::<R>::emit(&mut input.out, text.as_bytes())?;
                text.clear();
            }
        }
        Input::<R>::emit(&mut input.out, text.as_bytes())?;
        text.clear();
    }
    Input::<R>::emit(&mut input.out, text.as_bytes())?;
    input.end_of_section()
}

/// `$Elements`: each block's type and each element handed to the visitor.
fn elements<R: BufRead>(input: &mut Input<'_, R>, state: &Nodes, visit: &mut dyn Visit) -> Result<(), Stop> {
    let ascii = input.binary.is_none();
    input.copy = true;
    let nb = input.size_any("the number of element blocks")?;
    for what in ["the number of elements", "the least element tag", "the largest element tag"] {
        input.size_any(what)?;
    }
    let nb = input.count(nb as i64, "element block count", 1)?;
    let mut ids = Vec::new();
    for _ in 0..nb {
        input.int_any("an entity dimension")?;
        input.int_any("an entity tag")?;
        let type_at = input.at;
        let ty = input.int_any("an element type")?;
        let n = input.size_any("a block's element count")?;
        let n = input.count(n as i64, "element count", if ascii { 1 } else { 8 })?;
        let nodes = element_type(ty).map(|e| e.2);
        if nodes.is_none() && !ascii {
            return Err(Stop::Fault((
                Location::Byte(type_at),
                format!("element type {ty} is not one spacewarp can read in a binary file"),
            )));
        }
        visit.block(&kind_of(ty));
        for _ in 0..n {
            input.size_any("an element tag")?;
            ids.clear();
            let mut one = |input: &mut Input<'_, R>| -> Result<(), Stop> {
                let tag = input.size_any("a node tag")?;
                match state.index.get(&tag) {
                    Some(&i) => {
                        ids.push(i);
                        Ok(())
                    }
                    None => Err(input.fault(format!("node {tag} is not in $Nodes"))),
                }
            };
            match nodes {
                Some(m) => (0..m).try_for_each(|_| one(input))?,
                // An element type of no table (ASCII only): its nodes are the rest of its line.
                None => {
                    while input.more_on_line() {
                        one(input)?;
                    }
                }
            }
            visit.element(&ids);
        }
    }
    input.end_of_section()
}

/// Reads a Gmsh 4.1 file through once: nodes and elements to `visit`, every
/// byte to `out` (if any) but the nodes' coordinates, which are the ones the
/// visitor leaves. `len` is the input's size; `progress` is told the bytes
/// read from time to time. Returns the number of nodes.
pub(crate) fn pass<'o, R: BufRead>(
    r: R,
    len: usize,
    out: Option<&'o mut dyn Write>,
    visit: &mut dyn Visit,
    progress: &'o mut dyn FnMut(usize),
) -> Result<usize, Stop> {
    let mut input = Input::new(r, len, out, progress, "MeshFormat", Some(b'$'));
    let file = |m: &str| Stop::Fault((Location::File, m.to_string()));
    if !input.pull()? || !input.line.starts_with(b"$MeshFormat") {
        return Err(Stop::Fault((Location::Line(1), "a Gmsh file begins with $MeshFormat".into())));
    }
    if !input.pull()? {
        return Err(file("the file ends inside $MeshFormat"));
    }
    let format_line = String::from_utf8_lossy(&input.line).trim().to_string();
    let words: Vec<&str> = format_line.split_whitespace().collect();
    let [version, file_type, data_size] = words[..] else {
        return Err(Stop::Fault((
            Location::Line(2),
            format!("expected `version file-type data-size`, found `{format_line}`"),
        )));
    };
    if version != "4.1" {
        return Err(Stop::Fault((
            Location::Line(2),
            format!("Gmsh format {version}: spacewarp reads version 4.1 (save as 4.1 ASCII or binary in Gmsh)"),
        )));
    }
    match file_type {
        "0" => {}
        "1" => {
            let size_t = match data_size {
                "8" => 8,
                "4" => 4,
                _ => return Err(Stop::Fault((Location::Line(2), format!("data size {data_size}: expected 4 or 8")))),
            };
            let at = input.at;
            if !input.pull()? {
                return Err(file("the file ends inside $MeshFormat"));
            }
            let big_endian = match input.line.get(..4) {
                Some([1, 0, 0, 0]) => false,
                Some([0, 0, 0, 1]) => true,
                _ => {
                    return Err(Stop::Fault((
                        Location::Byte(at),
                        "the binary $MeshFormat's integer 1 is not 1 in either byte order".into(),
                    )))
                }
            };
            input.binary = Some(Binary { big_endian, size_t });
        }
        _ => {
            return Err(Stop::Fault((
                Location::Line(2),
                format!("file type {file_type}: expected 0 (ASCII) or 1 (binary)"),
            )))
        }
    }
    input.skip_section("MeshFormat")?;
    let mut state = Nodes::default();
    while input.pull()? {
        let t = input.line.trim_ascii();
        if t.is_empty() {
            continue;
        }
        if t[0] != b'$' {
            return Err(input.fault("expected a section (`$Name`)"));
        }
        let name = String::from_utf8_lossy(&t[1..]).into_owned();
        input.cur = input.line.len();
        match name.as_str() {
            "Nodes" if state.seen => return Err(input.fault("a second $Nodes section")),
            "Nodes" => {
                input.section = "Nodes";
                nodes(&mut input, &mut state, visit)?;
                state.seen = true;
            }
            "Elements" if !state.seen => return Err(input.fault("$Elements before $Nodes")),
            "Elements" => {
                input.section = "Elements";
                elements(&mut input, &state, visit)?;
            }
            _ => input.skip_section(&name)?,
        }
    }
    if !state.seen {
        return Err(file("the file has no $Nodes section"));
    }
    (input.progress)(input.at);
    Ok(state.count)
}

/// The file, for writing it back.
#[derive(Clone, Debug)]
pub(crate) struct GmshSource {
    bytes: Vec<u8>,
    /// The number of nodes.
    nodes: usize,
}

/// Reads a Gmsh 4.1 file.
pub(crate) fn read(bytes: &[u8]) -> Result<(Vec<DVec3>, Cells, GmshSource), Fault> {
    let mut c = Collect::new();
    let nodes = pass(bytes, bytes.len(), None, &mut c, &mut |_| {}).map_err(Stop::into_fault)?;
    Ok((c.points, c.cells, GmshSource { bytes: bytes.to_vec(), nodes }))
}

impl GmshSource {
    /// The file with `points` in place of its nodes' coordinates.
    pub(crate) fn write(&self, points: &[DVec3]) -> Result<Vec<u8>, String> {
        if points.len() != self.nodes {
            return Err(format!("{} points for the file's {} nodes", points.len(), self.nodes));
        }
        let mut out = Vec::with_capacity(self.bytes.len());
        pass(&self.bytes[..], self.bytes.len(), Some(&mut out), &mut Put(points), &mut |_| {})
            .map_err(|s| s.into_fault().1)?;
        Ok(out)
    }
}
