//! Gmsh 4.1 meshes (`.msh`), ASCII and binary.
//!
//! The file is kept as its sections; writing it back replaces the node
//! coordinates in `$Nodes` and copies every other byte. Only `$MeshFormat`,
//! `$Nodes` and `$Elements` are parsed.

use super::{CellKind, Cells, Shape};
use crate::io::Location;
use glam::DVec3;
use rustc_hash::FxHashMap;
use std::fmt::Write as _;
use std::ops::Range;

type Fault = (Location, String);

/// The `$Nodes` header and its blocks, each with its points.
type NodeSection = ([u64; 4], Vec<(NodeBlock, Vec<DVec3>)>);

/// The encoding of a binary file.
#[derive(Clone, Copy, Debug)]
struct Binary {
    big_endian: bool,
    /// The size of Gmsh's size_t in bytes (4 or 8).
    size_t: usize,
}

/// One block of nodes as the file has it.
#[derive(Clone, Debug)]
struct NodeBlock {
    header: [i64; 3],
    tags: Vec<u64>,
    /// The parametric coordinates (entity dimension of them per node) if any.
    params: Vec<f64>,
    /// The byte offset of the block's first coordinate (binary files).
    coords_at: usize,
}

/// The file, for writing it back.
#[derive(Clone, Debug)]
pub(crate) struct GmshSource {
    bytes: Vec<u8>,
    /// The body of `$Nodes`: after its line, up to `$EndNodes`.
    nodes: Range<usize>,
    header: [u64; 4],
    blocks: Vec<NodeBlock>,
    binary: Option<Binary>,
}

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

/// The line of byte `at` (from 1).
fn line_of(bytes: &[u8], at: usize) -> usize {
    1 + bytes[..at.min(bytes.len())].iter().filter(|&&b| b == b'\n').count()
}

/// The ASCII tokens of a section, with their byte offsets.
struct Tokens<'a> {
    bytes: &'a [u8],
    at: usize,
    end: usize,
}

impl<'a> Tokens<'a> {
    fn fault(&self, at: usize, m: impl Into<String>) -> Fault {
        (Location::Line(line_of(self.bytes, at)), m.into())
    }

    fn skip_space(&mut self, newlines: bool) {
        while self.at < self.end
            && self.bytes[self.at].is_ascii_whitespace()
            && (newlines || self.bytes[self.at] != b'\n')
        {
            self.at += 1;
        }
    }

    fn next(&mut self, what: &str) -> Result<(&'a str, usize), Fault> {
        self.skip_space(true);
        let start = self.at;
        while self.at < self.end && !self.bytes[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        if start == self.at {
            return Err(self.fault(start, format!("the section ends where {what} was expected")));
        }
        let s = std::str::from_utf8(&self.bytes[start..self.at]).map_err(|_| self.fault(start, "not ASCII text"))?;
        Ok((s, start))
    }

    /// Whether more tokens follow on the current line.
    fn more_on_line(&mut self) -> bool {
        self.skip_space(false);
        self.at < self.end && self.bytes[self.at] != b'\n'
    }

    fn int(&mut self, what: &str) -> Result<i64, Fault> {
        let (s, at) = self.next(what)?;
        s.parse().map_err(|_| self.fault(at, format!("expected an integer for {what}, found `{s}`")))
    }

    fn real(&mut self, what: &str) -> Result<f64, Fault> {
        let (s, at) = self.next(what)?;
        let v: f64 = s.parse().map_err(|_| self.fault(at, format!("expected a number for {what}, found `{s}`")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.fault(at, format!("{what} is not finite: `{s}`")))
        }
    }
}

/// Binary values of a section.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    enc: Binary,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], Fault> {
        let b: [u8; N] = self
            .bytes
            .get(self.at..self.at + N)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| (Location::Byte(self.at), format!("the file ends where {what} was expected")))?;
        self.at += N;
        Ok(b)
    }

    fn int(&mut self, what: &str) -> Result<i64, Fault> {
        let b = self.take::<4>(what)?;
        Ok(i64::from(if self.enc.big_endian { i32::from_be_bytes(b) } else { i32::from_le_bytes(b) }))
    }

    fn size(&mut self, what: &str) -> Result<u64, Fault> {
        Ok(if self.enc.size_t == 4 {
            let b = self.take::<4>(what)?;
            u64::from(if self.enc.big_endian { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) })
        } else {
            let b = self.take::<8>(what)?;
            if self.enc.big_endian {
                u64::from_be_bytes(b)
            } else {
                u64::from_le_bytes(b)
            }
        })
    }

    fn real(&mut self, what: &str) -> Result<f64, Fault> {
        let at = self.at;
        let b = self.take::<8>(what)?;
        let v = if self.enc.big_endian { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) };
        if v.is_finite() {
            Ok(v)
        } else {
            Err((Location::Byte(at), format!("{what} is not finite")))
        }
    }
}

/// A count read from the file, bounded by what the rest of the file could hold.
fn count(n: i64, at: usize, what: &str, left: usize, line: Option<usize>) -> Result<usize, Fault> {
    let loc = line.map_or(Location::Byte(at), Location::Line);
    usize::try_from(n)
        .ok()
        .filter(|&n| n <= left)
        .ok_or_else(|| (loc, format!("{what} {n} is negative or more than the file can hold")))
}

/// The sections of the file: (name, body range, whole range).
fn sections(bytes: &[u8], binary: Option<Binary>) -> Result<Vec<(String, Range<usize>)>, Fault> {
    let mut out = Vec::new();
    let mut at = 0usize;
    loop {
        while at < bytes.len() && bytes[at].is_ascii_whitespace() {
            at += 1;
        }
        if at >= bytes.len() {
            return Ok(out);
        }
        if bytes[at] != b'$' {
            return Err((Location::Line(line_of(bytes, at)), "expected a section (`$Name`)".into()));
        }
        let line_end = bytes[at..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |k| at + k);
        let name = String::from_utf8_lossy(&bytes[at + 1..line_end]).trim().to_string();
        let body = (line_end + 1).min(bytes.len());
        let marker = format!("$End{name}");
        let end = if let Some(enc) = binary.filter(|_| name == "Nodes" || name == "Elements") {
            // Binary bodies are skipped by their parsed length, where a search
            // could stop inside the data.
            let len = if name == "Nodes" {
                parse_nodes_binary(bytes, body, enc)?.1
            } else {
                parse_elements_binary(bytes, body, enc, &FxHashMap::default(), false)?.1
            };
            let mut e = len;
            while e < bytes.len() && bytes[e].is_ascii_whitespace() {
                e += 1;
            }
            if !bytes[e..].starts_with(marker.as_bytes()) {
                return Err((Location::Byte(e), format!("expected {marker} after the section's data")));
            }
            e
        } else {
            find(bytes, marker.as_bytes(), body)
                .ok_or_else(|| (Location::Line(line_of(bytes, at)), format!("section ${name} has no {marker}")))?
        };
        out.push((name, body..end));
        at = end + marker.len();
    }
}

fn find(hay: &[u8], needle: &[u8], from: usize) -> Option<usize> {
    hay.get(from..)?.windows(needle.len()).position(|w| w == needle).map(|k| from + k)
}

/// Binary nodes from `at`: the header, the blocks, the points and where they end.
fn parse_nodes_binary(bytes: &[u8], at: usize, enc: Binary) -> Result<(NodeSection, usize), Fault> {
    let mut r = Reader { bytes, at, enc };
    let header = [
        r.size("the number of node blocks")?,
        r.size("the number of nodes")?,
        r.size("the least node tag")?,
        r.size("the largest node tag")?,
    ];
    let nb = count(header[0] as i64, r.at, "node block count", bytes.len(), None)?;
    let mut blocks = Vec::with_capacity(nb.min(1 << 16));
    for _ in 0..nb {
        let h = [r.int("an entity dimension")?, r.int("an entity tag")?, r.int("the parametric flag")?];
        let n = r.size("a block's node count")?;
        let n = count(n as i64, r.at, "node count", bytes.len() / 8, None)?;
        let tags = (0..n).map(|_| r.size("a node tag")).collect::<Result<Vec<_>, _>>()?;
        let per = if h[2] != 0 { h[0].clamp(0, 3) as usize } else { 0 };
        let coords_at = r.at;
        let mut points = Vec::with_capacity(n);
        let mut params = Vec::with_capacity(n * per);
        for _ in 0..n {
            points.push(DVec3::new(r.real("x")?, r.real("y")?, r.real("z")?));
            for _ in 0..per {
                params.push(r.real("a parametric coordinate")?);
            }
        }
        blocks.push((NodeBlock { header: h, tags, params, coords_at }, points));
    }
    Ok(((header, blocks), r.at))
}

/// ASCII nodes of a body.
fn parse_nodes_ascii(bytes: &[u8], body: &Range<usize>) -> Result<NodeSection, Fault> {
    let mut t = Tokens { bytes, at: body.start, end: body.end };
    let mut header = [0u64; 4];
    for (h, what) in header.iter_mut().zip([
        "the number of node blocks",
        "the number of nodes",
        "the least node tag",
        "the largest node tag",
    ]) {
        let at = t.at;
        let v = t.int(what)?;
        *h = u64::try_from(v).map_err(|_| t.fault(at, format!("{what} is negative")))?;
    }
    let left = body.len();
    let nb = count(header[0] as i64, 0, "node block count", left, Some(line_of(bytes, body.start)))?;
    let mut blocks = Vec::with_capacity(nb);
    for _ in 0..nb {
        let start = t.at;
        let h = [t.int("an entity dimension")?, t.int("an entity tag")?, t.int("the parametric flag")?];
        let n = t.int("a block's node count")?;
        let n = count(n, 0, "node count", left, Some(line_of(bytes, start)))?;
        let mut tags = Vec::with_capacity(n);
        for _ in 0..n {
            let at = t.at;
            let v = t.int("a node tag")?;
            tags.push(u64::try_from(v).map_err(|_| t.fault(at, "a node tag is negative"))?);
        }
        let per = if h[2] != 0 { h[0].clamp(0, 3) as usize } else { 0 };
        let mut points = Vec::with_capacity(n);
        let mut params = Vec::with_capacity(n * per);
        for _ in 0..n {
            points.push(DVec3::new(t.real("x")?, t.real("y")?, t.real("z")?));
            for _ in 0..per {
                params.push(t.real("a parametric coordinate")?);
            }
        }
        blocks.push((NodeBlock { header: h, tags, params, coords_at: 0 }, points));
    }
    Ok((header, blocks))
}

/// The kind of a Gmsh element type.
fn kind_of(t: i64) -> CellKind {
    match element_type(t) {
        Some((name, shape, _)) => CellKind::new(name, shape),
        None => CellKind::new(format!("gmsh type {t}"), Shape::Other),
    }
}

/// Binary elements from `at`, nodes mapped through `index` when `map`; returns the cells and the end.
fn parse_elements_binary(
    bytes: &[u8],
    at: usize,
    enc: Binary,
    index: &FxHashMap<u64, usize>,
    map: bool,
) -> Result<(Cells, usize), Fault> {
    let mut r = Reader { bytes, at, enc };
    let nb = r.size("the number of element blocks")?;
    let _ = (r.size("the number of elements")?, r.size("the least element tag")?, r.size("the largest element tag")?);
    let nb = count(nb as i64, r.at, "element block count", bytes.len(), None)?;
    let mut cells = Cells::new();
    for _ in 0..nb {
        let (_, _, ty) = (r.int("an entity dimension")?, r.int("an entity tag")?, r.int("an element type")?);
        let type_at = r.at - 4;
        let n = r.size("a block's element count")?;
        let n = count(n as i64, r.at, "element count", bytes.len() / 8, None)?;
        let Some((_, _, nodes)) = element_type(ty) else {
            return Err((
                Location::Byte(type_at),
                format!("element type {ty} is not one spacewarp can read in a binary file"),
            ));
        };
        let k = cells.kind_index(kind_of(ty));
        let mut ids = Vec::with_capacity(nodes);
        for _ in 0..n {
            r.size("an element tag")?;
            ids.clear();
            for _ in 0..nodes {
                let tag_at = r.at;
                let tag = r.size("a node tag")?;
                if map {
                    ids.push(
                        *index
                            .get(&tag)
                            .ok_or_else(|| (Location::Byte(tag_at), format!("node {tag} is not in $Nodes")))?,
                    );
                }
            }
            if map {
                cells.push(k, ids.iter().copied());
            }
        }
    }
    Ok((cells, r.at))
}

/// ASCII elements of a body.
fn parse_elements_ascii(bytes: &[u8], body: &Range<usize>, index: &FxHashMap<u64, usize>) -> Result<Cells, Fault> {
    let mut t = Tokens { bytes, at: body.start, end: body.end };
    let start = t.at;
    let nb = t.int("the number of element blocks")?;
    for what in ["the number of elements", "the least element tag", "the largest element tag"] {
        t.int(what)?;
    }
    let nb = count(nb, 0, "element block count", body.len(), Some(line_of(bytes, start)))?;
    let mut cells = Cells::new();
    let mut ids = Vec::new();
    for _ in 0..nb {
        let start = t.at;
        let (_, _, ty) = (t.int("an entity dimension")?, t.int("an entity tag")?, t.int("an element type")?);
        let n = t.int("a block's element count")?;
        let n = count(n, 0, "element count", body.len(), Some(line_of(bytes, start)))?;
        let k = cells.kind_index(kind_of(ty));
        let nodes = element_type(ty).map(|e| e.2);
        for _ in 0..n {
            t.int("an element tag")?;
            ids.clear();
            let mut read_one = |t: &mut Tokens<'_>| -> Result<(), Fault> {
                let at = t.at;
                let v = t.int("a node tag")?;
                let tag = u64::try_from(v).map_err(|_| t.fault(at, "a node tag is negative"))?;
                ids.push(*index.get(&tag).ok_or_else(|| t.fault(at, format!("node {tag} is not in $Nodes")))?);
                Ok(())
            };
            match nodes {
                Some(m) => (0..m).try_for_each(|_| read_one(&mut t))?,
                // An element type of no table: its nodes are the rest of its line.
                None => {
                    while t.more_on_line() {
                        read_one(&mut t)?;
                    }
                }
            }
            cells.push(k, ids.iter().copied());
        }
    }
    Ok(cells)
}

/// Reads a Gmsh 4.1 file.
pub(crate) fn read(bytes: &[u8]) -> Result<(Vec<DVec3>, Cells, GmshSource), Fault> {
    let file = |m: &str| (Location::File, m.to_string());
    if !bytes.starts_with(b"$MeshFormat") {
        return Err((Location::Line(1), "a Gmsh file begins with $MeshFormat".into()));
    }
    let first = bytes.iter().position(|&b| b == b'\n').ok_or_else(|| file("the file ends after $MeshFormat"))?;
    let rest = &bytes[first + 1..];
    let line_end = rest.iter().position(|&b| b == b'\n').ok_or_else(|| file("the file ends inside $MeshFormat"))?;
    let format_line = String::from_utf8_lossy(&rest[..line_end]);
    let words: Vec<&str> = format_line.split_whitespace().collect();
    let [version, file_type, data_size] = words[..] else {
        return Err((Location::Line(2), format!("expected `version file-type data-size`, found `{format_line}`")));
    };
    if version != "4.1" {
        return Err((
            Location::Line(2),
            format!("Gmsh format {version}: spacewarp reads version 4.1 (save as 4.1 ASCII or binary in Gmsh)"),
        ));
    }
    let binary = match file_type {
        "0" => None,
        "1" => {
            let at = first + 1 + line_end + 1;
            let one = bytes.get(at..at + 4).ok_or_else(|| file("the file ends inside $MeshFormat"))?;
            let big_endian = match one {
                [1, 0, 0, 0] => false,
                [0, 0, 0, 1] => true,
                _ => {
                    return Err((
                        Location::Byte(at),
                        "the binary $MeshFormat's integer 1 is not 1 in either byte order".into(),
                    ))
                }
            };
            let size_t = match data_size {
                "8" => 8,
                "4" => 4,
                _ => return Err((Location::Line(2), format!("data size {data_size}: expected 4 or 8"))),
            };
            Some(Binary { big_endian, size_t })
        }
        _ => return Err((Location::Line(2), format!("file type {file_type}: expected 0 (ASCII) or 1 (binary)"))),
    };
    let sections = sections(bytes, binary)?;
    let find_section = |name: &str| sections.iter().find(|(n, _)| n == name).map(|(_, r)| r.clone());
    let nodes_body = find_section("Nodes").ok_or_else(|| file("the file has no $Nodes section"))?;
    let (header, blocks) = match binary {
        Some(enc) => parse_nodes_binary(bytes, nodes_body.start, enc)?.0,
        None => parse_nodes_ascii(bytes, &nodes_body)?,
    };
    let mut points = Vec::new();
    let mut index = FxHashMap::default();
    let mut kept = Vec::with_capacity(blocks.len());
    for (block, ps) in blocks {
        for (j, &tag) in block.tags.iter().enumerate() {
            if index.insert(tag, points.len() + j).is_some() {
                return Err((Location::File, format!("node tag {tag} appears twice in $Nodes")));
            }
        }
        points.extend(ps);
        kept.push(block);
    }
    let cells = match find_section("Elements") {
        None => Cells::new(),
        Some(body) => match binary {
            Some(enc) => parse_elements_binary(bytes, body.start, enc, &index, true)?.0,
            None => parse_elements_ascii(bytes, &body, &index)?,
        },
    };
    let source = GmshSource { bytes: bytes.to_vec(), nodes: nodes_body, header, blocks: kept, binary };
    Ok((points, cells, source))
}

impl GmshSource {
    /// The file with `points` in place of its nodes' coordinates.
    pub(crate) fn write(&self, points: &[DVec3]) -> Result<Vec<u8>, String> {
        let total: usize = self.blocks.iter().map(|b| b.tags.len()).sum();
        if points.len() != total {
            return Err(format!("{} points for the file's {total} nodes", points.len()));
        }
        if let Some(enc) = self.binary {
            // The same layout: each coordinate overwritten in place.
            let mut out = self.bytes.clone();
            let mut k = 0;
            for b in &self.blocks {
                let per = b.params.len().checked_div(b.tags.len()).unwrap_or(0);
                let stride = 8 * (3 + per);
                for i in 0..b.tags.len() {
                    for (c, v) in points[k].to_array().into_iter().enumerate() {
                        let at = b.coords_at + i * stride + 8 * c;
                        let bytes = if enc.big_endian { v.to_be_bytes() } else { v.to_le_bytes() };
                        out[at..at + 8].copy_from_slice(&bytes);
                    }
                    k += 1;
                }
            }
            return Ok(out);
        }
        let mut s = String::with_capacity(self.nodes.len() + points.len() * 16);
        let h = self.header;
        let _ = writeln!(s, "{} {} {} {}", h[0], h[1], h[2], h[3]);
        let mut k = 0;
        for b in &self.blocks {
            let _ = writeln!(s, "{} {} {} {}", b.header[0], b.header[1], b.header[2], b.tags.len());
            for t in &b.tags {
                let _ = writeln!(s, "{t}");
            }
            let per = b.params.len().checked_div(b.tags.len()).unwrap_or(0);
            for i in 0..b.tags.len() {
                let p = points[k];
                let _ = write!(s, "{:?} {:?} {:?}", p.x, p.y, p.z);
                for u in &b.params[i * per..(i + 1) * per] {
                    let _ = write!(s, " {u:?}");
                }
                s.push('\n');
                k += 1;
            }
        }
        let mut out = Vec::with_capacity(self.bytes.len() + s.len());
        out.extend_from_slice(&self.bytes[..self.nodes.start]);
        out.extend_from_slice(s.as_bytes());
        out.extend_from_slice(&self.bytes[self.nodes.end..]);
        Ok(out)
    }
}
