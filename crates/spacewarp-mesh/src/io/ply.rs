//! Stanford PLY, ascii and binary (both endiannesses): the `vertex` element's
//! x, y, z (and nx, ny, nz when present) and the `face` element's index list;
//! other elements and properties are read past and dropped.

use super::{mesh_fault, Fault, WriteOptions};
use crate::Mesh;
use glam::DVec3;
use std::fmt::Write;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    pub(crate) fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    pub(crate) fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// The value in the first `size()` bytes of `b`, big- or little-endian.
    pub(crate) fn decode(self, b: &[u8], big: bool) -> f64 {
        let n = self.size();
        let mut a = [0u8; 8];
        a[..n].copy_from_slice(&b[..n]);
        if big {
            a[..n].reverse();
        }
        match self {
            Self::I8 => f64::from(a[0] as i8),
            Self::U8 => f64::from(a[0]),
            Self::I16 => f64::from(i16::from_le_bytes([a[0], a[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([a[0], a[1]])),
            Self::I32 => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Self::U32 => f64::from(u32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Self::F32 => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            Self::F64 => f64::from_le_bytes(a),
        }
    }

    /// Whether `v` is a value of this type: any finite number for the
    /// floating types (a float rounds it), a whole number in range for the
    /// integer types.
    pub(crate) fn holds(self, v: f64) -> bool {
        let (lo, hi) = match self {
            Self::I8 => (f64::from(i8::MIN), f64::from(i8::MAX)),
            Self::U8 => (0.0, f64::from(u8::MAX)),
            Self::I16 => (f64::from(i16::MIN), f64::from(i16::MAX)),
            Self::U16 => (0.0, f64::from(u16::MAX)),
            Self::I32 => (f64::from(i32::MIN), f64::from(i32::MAX)),
            Self::U32 => (0.0, f64::from(u32::MAX)),
            Self::F32 => return v.is_finite() && v.abs() <= f64::from(f32::MAX),
            Self::F64 => return v.is_finite(),
        };
        v >= lo && v <= hi && v.fract() == 0.0
    }

    /// Appends `v` (a value this type [holds](Self::holds)) in binary.
    pub(crate) fn encode(self, v: f64, big: bool, out: &mut Vec<u8>) {
        macro_rules! put {
            ($x:expr) => {{
                let x = $x;
                out.extend_from_slice(&if big { x.to_be_bytes() } else { x.to_le_bytes() })
            }};
        }
        match self {
            Self::I8 => put!(v as i8),
            Self::U8 => put!(v as u8),
            Self::I16 => put!(v as i16),
            Self::U16 => put!(v as u16),
            Self::I32 => put!(v as i32),
            Self::U32 => put!(v as u32),
            Self::F32 => put!(v as f32),
            Self::F64 => put!(v),
        }
    }

    /// Appends `v` (a value this type [holds](Self::holds)) as text that reads
    /// back to the same value: integers as integers, floats as the shortest
    /// decimal of their own precision.
    pub(crate) fn print(self, v: f64, out: &mut String) {
        use std::fmt::Write as _;
        let _ = match self {
            Self::F32 => write!(out, "{}", v as f32),
            Self::F64 => write!(out, "{v}"),
            _ => write!(out, "{}", v as i64),
        };
    }

    /// The type's name in a header.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }
}

#[derive(Debug)]
pub(crate) enum Property {
    Scalar(Scalar, String),
    List(Scalar, Scalar, String),
}

#[derive(Debug)]
pub(crate) struct Element {
    pub name: String,
    pub count: usize,
    pub props: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Encoding {
    Ascii,
    Little,
    Big,
}

/// A PLY header: what its body holds and where the body starts.
#[derive(Debug)]
pub(crate) struct Header {
    pub encoding: Encoding,
    pub elements: Vec<Element>,
    /// The byte offset of the body.
    pub body_start: usize,
    /// The number of lines of the header.
    pub lines: usize,
    /// Its `comment` and `obj_info` lines, as written.
    pub comments: Vec<String>,
}

/// Parses the header at the start of `bytes` (the body may follow, or not).
pub(crate) fn parse_header(bytes: &[u8]) -> Result<Header, Fault> {
    // The header is text up to the line `end_header` (a comment may hold
    // those words: only the whole line ends the header).
    let mut body_start = None;
    let mut at = 0;
    for line in bytes.split_inclusive(|&b| b == b'\n') {
        at += line.len();
        if line.trim_ascii() == b"end_header" {
            body_start = Some(at);
            break;
        }
    }
    let body_start = body_start.ok_or_else(|| Fault::file("no `end_header` line: not a PLY file"))?;
    let header = std::str::from_utf8(&bytes[..body_start])
        .map_err(|e| Fault::byte(e.valid_up_to(), "the header is not text"))?;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut comments = Vec::new();
    let header_lines = header.lines().count();
    for (i, raw) in header.lines().enumerate() {
        let line = i + 1;
        let t: Vec<&str> = raw.split_whitespace().collect();
        match t.first().copied() {
            Some("ply") if line == 1 => {}
            _ if line == 1 => return Err(Fault::line(1, "a PLY file starts with `ply`")),
            Some("format") => {
                encoding = Some(match t.get(1).copied() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::Little,
                    Some("binary_big_endian") => Encoding::Big,
                    other => return Err(Fault::line(line, format!("unknown format `{}`", other.unwrap_or("")))),
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) = (t.get(1), t.get(2).and_then(|c| c.parse().ok())) else {
                    return Err(Fault::line(line, "expected `element NAME COUNT`"));
                };
                if elements.iter().any(|e: &Element| e.name == *name) {
                    return Err(Fault::line(line, format!("a second `{name}` element: each element is declared once")));
                }
                elements.push(Element { name: (*name).to_string(), count, props: Vec::new() });
            }
            Some("property") => {
                let el = elements.last_mut().ok_or_else(|| Fault::line(line, "a property before any element"))?;
                let bad = || Fault::line(line, format!("unknown property type in `{}`", raw.trim()));
                if t.get(1) == Some(&"list") {
                    let (Some(c), Some(i), Some(name)) = (t.get(2), t.get(3), t.get(4)) else {
                        return Err(Fault::line(line, "expected `property list COUNT_TYPE INDEX_TYPE NAME`"));
                    };
                    el.props.push(Property::List(
                        Scalar::parse(c).ok_or_else(bad)?,
                        Scalar::parse(i).ok_or_else(bad)?,
                        (*name).to_string(),
                    ));
                } else {
                    let (Some(ty), Some(name)) = (t.get(1), t.get(2)) else {
                        return Err(Fault::line(line, "expected `property TYPE NAME`"));
                    };
                    el.props.push(Property::Scalar(Scalar::parse(ty).ok_or_else(bad)?, (*name).to_string()));
                }
            }
            Some("comment" | "obj_info") => comments.push(raw.trim_end_matches('\r').to_string()),
            Some("end_header") | None => {}
            Some(other) => return Err(Fault::line(line, format!("unexpected header line starting with `{other}`"))),
        }
    }
    let encoding = encoding.ok_or_else(|| Fault::file("the header has no `format` line"))?;
    Ok(Header { encoding, elements, body_start, lines: header_lines, comments })
}

pub(crate) fn read(bytes: &[u8]) -> Result<Mesh, Fault> {
    let Header { encoding, elements, body_start, lines: header_lines, .. } = parse_header(bytes)?;
    let vertex = elements.iter().find(|e| e.name == "vertex").ok_or_else(|| Fault::file("no `vertex` element"))?;
    let col = |n: &str| vertex.props.iter().position(|p| matches!(p, Property::Scalar(_, m) if m == n));
    let (Some(xi), Some(yi), Some(zi)) = (col("x"), col("y"), col("z")) else {
        return Err(Fault::file("the vertex element needs properties x, y and z"));
    };
    let normal_cols = match (col("nx"), col("ny"), col("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let mut positions = Vec::with_capacity(vertex.count.min(1 << 24));
    let mut normals = Vec::new();
    let mut faces = Vec::new();
    let mut vertex_lines = Vec::new();
    let mut face_lines = Vec::new();
    let mut reader = Reader { bytes, pos: body_start, encoding, line: header_lines, tokens: Vec::new(), next: 0 };
    let mut row: Vec<f64> = Vec::new();
    let mut list: Vec<f64> = Vec::new();
    let mut indices: Vec<f64> = Vec::new();
    for el in &elements {
        for k in 0..el.count {
            reader.start_row(&el.name, k)?;
            row.clear();
            let mut face_list = false;
            for p in &el.props {
                match p {
                    Property::Scalar(s, _) => row.push(reader.value(*s, &el.name, k)?),
                    Property::List(c, i, name) => {
                        let n = reader.value(*c, &el.name, k)?;
                        if !(n >= 0.0 && n.fract() == 0.0) {
                            return Err(reader.fault(format!("bad list length {n} in {} {k}", el.name)));
                        }
                        list.clear();
                        for _ in 0..n as usize {
                            list.push(reader.value(*i, &el.name, k)?);
                        }
                        if name == "vertex_indices" || name == "vertex_index" {
                            face_list = true;
                            std::mem::swap(&mut list, &mut indices);
                        }
                        row.push(f64::NAN);
                    }
                }
            }
            if el.name == "vertex" {
                let p = DVec3::new(row[xi], row[yi], row[zi]);
                positions.push(p);
                if encoding == Encoding::Ascii {
                    vertex_lines.push(reader.line);
                }
                if let Some([a, b, c]) = normal_cols {
                    normals.push(DVec3::new(row[a], row[b], row[c]));
                }
            } else if el.name == "face" {
                if !face_list {
                    return Err(reader.fault("the face element has no `vertex_indices` list".to_string()));
                }
                let idx = &indices;
                if idx.len() < 3 {
                    return Err(reader.fault(format!("face {k} has {} vertices: at least 3 needed", idx.len())));
                }
                let to_u32 = |v: f64| -> Result<u32, Fault> {
                    if v >= 0.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0 {
                        Ok(v as u32)
                    } else {
                        Err(reader.fault(format!("face {k} has an invalid vertex index {v}")))
                    }
                };
                for j in 1..idx.len() - 1 {
                    faces.push([to_u32(idx[0])?, to_u32(idx[j])?, to_u32(idx[j + 1])?]);
                    if encoding == Encoding::Ascii {
                        face_lines.push(reader.line);
                    }
                }
            }
        }
    }
    let (vl, fl) = if encoding == Encoding::Ascii { (vertex_lines, face_lines) } else { (Vec::new(), Vec::new()) };
    let mesh = Mesh::new(positions, faces).map_err(|e| mesh_fault(e, &vl, &fl))?;
    if normal_cols.is_some() {
        return mesh.with_normals(normals).map_err(|e| Fault::file(e.to_string()));
    }
    Ok(mesh)
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    encoding: Encoding,
    line: usize,
    tokens: Vec<&'a str>,
    next: usize,
}

impl<'a> Reader<'a> {
    fn fault(&self, message: String) -> Fault {
        if self.encoding == Encoding::Ascii {
            Fault::line(self.line, message)
        } else {
            Fault::byte(self.pos, message)
        }
    }

    /// In ascii files each element instance is one line.
    fn start_row(&mut self, name: &str, k: usize) -> Result<(), Fault> {
        if self.encoding != Encoding::Ascii {
            return Ok(());
        }
        loop {
            if self.pos >= self.bytes.len() {
                return Err(Fault::file(format!("the file ends before {name} {k}")));
            }
            let end =
                self.bytes[self.pos..].iter().position(|&b| b == b'\n').map_or(self.bytes.len(), |p| self.pos + p);
            let text =
                std::str::from_utf8(&self.bytes[self.pos..end]).map_err(|_| Fault::byte(self.pos, "not text"))?;
            self.line += 1;
            self.pos = (end + 1).min(self.bytes.len());
            self.tokens = text.split_whitespace().collect();
            self.next = 0;
            if !self.tokens.is_empty() {
                return Ok(());
            }
        }
    }

    fn value(&mut self, s: Scalar, name: &str, k: usize) -> Result<f64, Fault> {
        let v = match self.encoding {
            Encoding::Ascii => {
                let tok =
                    self.tokens.get(self.next).ok_or_else(|| self.fault(format!("{name} {k} has too few values")))?;
                self.next += 1;
                let v = tok
                    .parse::<f64>()
                    .map_err(|_| self.fault(format!("expected a number in {name} {k}, found `{tok}`")))?;
                if v.is_finite() && !s.holds(v) {
                    return Err(self.fault(format!("expected a {} in {name} {k}, found `{tok}`", s.name())));
                }
                v
            }
            Encoding::Little | Encoding::Big => {
                let n = s.size();
                let Some(b) = self.bytes.get(self.pos..self.pos + n) else {
                    return Err(Fault::byte(self.pos, format!("the file is truncated inside {name} {k}")));
                };
                self.pos += n;
                s.decode(b, self.encoding == Encoding::Big)
            }
        };
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.fault(format!("{name} {k} has a value that is not finite")))
        }
    }
}

pub(crate) fn write(mesh: &Mesh, options: WriteOptions) -> Vec<u8> {
    let format = if options.ascii {
        "ascii"
    } else if options.big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut h = format!("ply\nformat {format} 1.0\ncomment spacewarp\nelement vertex {}\n", mesh.vertex_count());
    h.push_str("property double x\nproperty double y\nproperty double z\n");
    let normals = mesh.normals();
    if normals.is_some() {
        h.push_str("property double nx\nproperty double ny\nproperty double nz\n");
    }
    if !mesh.is_point_set() {
        let _ = writeln!(h, "element face {}\nproperty list uchar int vertex_indices", mesh.faces().len());
    }
    h.push_str("end_header\n");
    let mut out = h.into_bytes();
    if options.ascii {
        let mut s = String::new();
        for (i, p) in mesh.positions().iter().enumerate() {
            let _ = write!(s, "{} {} {}", p.x, p.y, p.z);
            if let Some(n) = normals {
                let _ = write!(s, " {} {} {}", n[i].x, n[i].y, n[i].z);
            }
            s.push('\n');
        }
        for f in mesh.faces() {
            let _ = writeln!(s, "3 {} {} {}", f[0], f[1], f[2]);
        }
        out.extend_from_slice(s.as_bytes());
        return out;
    }
    let big = options.big_endian;
    let f64b = |v: f64| {
        if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    out.reserve(mesh.vertex_count() * 48 + mesh.faces().len() * 13);
    for (i, p) in mesh.positions().iter().enumerate() {
        for v in p.to_array() {
            out.extend_from_slice(&f64b(v));
        }
        if let Some(n) = normals {
            for v in n[i].to_array() {
                out.extend_from_slice(&f64b(v));
            }
        }
    }
    for f in mesh.faces() {
        out.push(3);
        for &i in f {
            let i = i as i32;
            out.extend_from_slice(&if big { i.to_be_bytes() } else { i.to_le_bytes() });
        }
    }
    out
}
