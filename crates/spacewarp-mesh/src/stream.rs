//! Point files deformed a chunk at a time: point sets larger than memory.
//!
//! A space deformation moves each point on its own, so a point file need not
//! be in memory to be deformed. [`deform_file`] runs three stages at once: a
//! reader thread decodes the next chunk, the calling thread deforms one (on
//! rayon's threads), and a writer thread encodes and writes the one before.
//! Memory stays bounded by a few chunks whatever the file's size, and the
//! output is written atomically (a temporary file beside it, renamed when
//! complete; nothing is left on error).
//!
//! What streams ([`streams`]): XYZ/CSV point lists; PLY files whose only
//! element with entries is `vertex`, with scalar properties only (ascii or
//! binary); LAS and LAZ. Meshes (with faces) load whole through [`crate::io`].
//!
//! Each chunk moves as in memory, by [`Mesh::deform`] on a point set of the
//! chunk, so the result equals reading the whole file, deforming it and
//! writing it, bit for bit, whatever the chunk size (tested).
//!
//! What the output keeps:
//! - PLY to PLY: every property of the vertex element, with its type, and
//!   the header's comments; a `float` coordinate is rounded to single
//!   precision, an integer one to the nearest integer (out of range is an
//!   error naming the point). The encoding is the writer options' (binary
//!   little-endian by default), not necessarily the input's.
//! - LAS/LAZ to LAS/LAZ: every byte of each point record but X, Y and Z, the
//!   header's scale, offset, point format, VLRs and EVLRs; X, Y and Z are
//!   re-quantised with the file's own scale and offset (rounded to the
//!   nearest step; a point that leaves the range of 32-bit integers is an
//!   error naming it). The bounds are recomputed. `.laz` output is compressed.
//! - Otherwise positions, and normals where the input has them (XYZ with 6
//!   numbers, PLY with nx, ny, nz), as [`crate::io`] writes them. A LAS file
//!   is only written from a LAS input: its scale and offset come from there.

use crate::io::ply::{Encoding, Property, Scalar};
use crate::io::{self, xyz, Fault, Format, ReadError, WriteError, WriteOptions};
use crate::Mesh;
use glam::DVec3;
use spacewarp::combine::Compose;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::sync_channel;

/// Points per chunk by default: 2¹⁸, a few megabytes per stage.
pub const CHUNK: usize = 1 << 18;

/// Input bytes between two syncs of the output while it is written.
const SYNC_EVERY: u64 = 128 << 20;

/// Bytes of a PLY header read at most.
const MAX_HEADER: usize = 1 << 20;

/// How a file is streamed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    /// Points per chunk (at least 1).
    pub chunk: usize,
    /// The writer's options (PLY encoding).
    pub write: WriteOptions,
}

impl Default for Options {
    fn default() -> Self {
        Self { chunk: CHUNK, write: WriteOptions::default() }
    }
}

/// Why a file could not be streamed.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// The input is malformed or unreadable.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The output cannot be written (or cannot hold a result).
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The deformation sent a point to a non-finite position: its index
    /// (counted from 0 in the whole input) and coordinates in the input.
    #[error(transparent)]
    NonFinite(#[from] spacewarp::NonFinite),
}

/// What a run did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Summary {
    /// Points deformed and written.
    pub points: u64,
}

/// Whether `path` is a point file that [`deform_file`] streams: XYZ/CSV, LAS
/// and LAZ, and PLY point sets with scalar vertex properties. A file whose
/// header cannot be read is not (the whole-file reader reports what is wrong).
#[must_use]
pub fn streams(path: &Path) -> bool {
    match Format::from_path(path) {
        Some(Format::Xyz) => true,
        Some(Format::Las) => cfg!(feature = "las"),
        Some(Format::Ply) => ply_layout(path).is_ok_and(|l| l.is_some()),
        _ => false,
    }
}

/// Deforms the points of `input` by `f` into `output`, a chunk at a time;
/// `progress` gets the input bytes consumed so far, after each chunk written.
///
/// # Errors
/// A malformed input (naming the file and the line, byte or point), an
/// output that cannot be written or cannot hold a point (naming it), or a
/// point the deformation sends to infinity. Nothing is written on error.
pub fn deform_file(
    input: &Path,
    output: &Path,
    f: &Compose,
    options: Options,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Summary, StreamError> {
    // The reading thread decodes LAZ, which needs a deep stack.
    #[cfg(feature = "las")]
    if Format::from_path(input) == Some(Format::Las) {
        return io::las::on_a_deep_stack(|| deform_file_here(input, output, f, options, progress))
            .map_err(|message| ReadError { path: input.to_path_buf(), location: io::Location::File, message })?;
    }
    deform_file_here(input, output, f, options, progress)
}

fn deform_file_here(
    input: &Path,
    output: &Path,
    f: &Compose,
    options: Options,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Summary, StreamError> {
    let chunk = options.chunk.max(1);
    let mut source = Source::open(input)?;
    let tmp = io::temp_beside(output)?;
    let mut sink = Sink::create(&tmp, output, &source, options.write)?;
    let sync_file = tmp.as_file().try_clone().map_err(|e| write_error(output, format!("cannot write: {e}")))?;
    // The reader stays on this thread (a LAS reader cannot move between
    // threads); the deformer and the writer get their own.
    let (points, sink) = std::thread::scope(|s| -> Result<(u64, Sink), StreamError> {
        let (to_deform, deformable) = sync_channel::<Chunk>(1);
        let (to_write, writable) = sync_channel::<Chunk>(1);
        let deformer = s.spawn(move || -> Result<u64, StreamError> {
            let mut points = 0;
            for mut c in deformable {
                deform_chunk(&mut c, f)?;
                points += c.positions.len() as u64;
                if to_write.send(c).is_err() {
                    break; // the writer failed: its error is below
                }
            }
            Ok(points)
        });
        // The disk writes what is written while the next chunks are computed,
        // rather than all of it at the final sync.
        let (to_sync, syncable) = sync_channel::<()>(1);
        s.spawn(move || {
            for () in syncable {
                let _ = sync_file.sync_data();
            }
        });
        let writer = s.spawn(move || -> Result<Sink, WriteError> {
            let mut synced = 0;
            for c in writable {
                let consumed = c.consumed;
                sink.write(c)?;
                progress(consumed);
                if consumed - synced >= SYNC_EVERY {
                    synced = consumed;
                    let _ = to_sync.try_send(());
                }
            }
            Ok(sink)
        });
        let mut failure = None;
        loop {
            match source.next(chunk) {
                Ok(Some(c)) => {
                    if to_deform.send(c).is_err() {
                        break; // the deformer stopped: its error is below
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
        }
        drop(to_deform);
        let thread_failed = |what: &str| write_error(output, format!("the {what} thread failed"));
        let points = deformer.join().map_err(|_| thread_failed("deforming"))?;
        let sink = writer.join().map_err(|_| thread_failed("writing"))?;
        if let Some(e) = failure {
            return Err(e.into());
        }
        Ok((points?, sink?))
    })?;
    sink.finish(points)?;
    io::persist(tmp, output)?;
    Ok(Summary { points })
}

fn write_error(path: &Path, message: String) -> WriteError {
    WriteError { path: path.display().to_string(), message }
}

/// Points in flight between the stages.
#[derive(Debug, Default)]
struct Chunk {
    /// The index of its first point in the input.
    first: u64,
    positions: Vec<DVec3>,
    /// Empty when the input has none.
    normals: Vec<DVec3>,
    /// A PLY input's property values, point after point.
    values: Vec<f64>,
    /// A LAS input's point records.
    raw: Vec<u8>,
    /// Input bytes consumed up to the end of this chunk.
    consumed: u64,
}

/// Moves a chunk's points (and normals) as [`Mesh::deform`] moves a point set.
fn deform_chunk(c: &mut Chunk, f: &Compose) -> Result<(), StreamError> {
    let first = usize::try_from(c.first).unwrap_or(usize::MAX);
    // The readers refuse non-finite input, so this is not reached.
    let not_finite =
        |e: crate::MeshError| StreamError::Write(WriteError { path: String::new(), message: e.to_string() });
    let mut mesh = Mesh::points(std::mem::take(&mut c.positions)).map_err(not_finite)?;
    if !c.normals.is_empty() {
        mesh = mesh.with_normals(std::mem::take(&mut c.normals)).map_err(not_finite)?;
    }
    // The input's coordinates name a point that a later part sends astray.
    let given = (f.parts().len() > 1).then(|| mesh.positions().to_vec());
    for part in f.parts() {
        mesh.try_deform(part.as_ref()).map_err(|mut e| {
            if let Some(p) = given.as_ref().and_then(|g| g.get(e.index)) {
                e.input = *p;
            }
            e.index = first.saturating_add(e.index);
            StreamError::NonFinite(e)
        })?;
    }
    let (positions, normals, _) = mesh.into_parts();
    c.positions = positions;
    c.normals = normals.unwrap_or_default();
    Ok(())
}

/// A PLY point set's vertex layout.
#[derive(Clone, Debug)]
struct PlyLayout {
    encoding: Encoding,
    /// Every property of a vertex, in order.
    props: Vec<(Scalar, String)>,
    xyz: [usize; 3],
    normals: Option<[usize; 3]>,
    count: u64,
    body_start: usize,
    header_lines: usize,
    comments: Vec<String>,
}

impl PlyLayout {
    fn stride(&self) -> usize {
        self.props.iter().map(|(s, _)| s.size()).sum()
    }

    /// The byte offset of each property in a binary vertex.
    fn offsets(&self) -> Vec<usize> {
        self.props
            .iter()
            .scan(0, |at, (s, _)| {
                let here = *at;
                *at += s.size();
                Some(here)
            })
            .collect()
    }
}

/// The layout of a PLY point set, `None` for a PLY that is not one (faces,
/// or list properties on vertices).
fn ply_layout(path: &Path) -> Result<Option<PlyLayout>, ReadError> {
    let fail = |f: Fault| ReadError { path: path.to_path_buf(), location: f.location, message: f.message };
    let mut file = File::open(path).map_err(|e| fail(Fault::file(format!("cannot read: {e}"))))?;
    let mut head = Vec::new();
    // The header, and perhaps some of the body.
    (&mut file)
        .take(MAX_HEADER as u64)
        .read_to_end(&mut head)
        .map_err(|e| fail(Fault::file(format!("cannot read: {e}"))))?;
    let header = io::ply::parse_header(&head).map_err(fail)?;
    let mut vertex = None;
    for el in &header.elements {
        if el.name == "vertex" {
            vertex = Some(el);
        } else if el.count > 0 {
            return Ok(None);
        }
    }
    let Some(vertex) = vertex else { return Ok(None) };
    let mut props = Vec::new();
    for p in &vertex.props {
        match p {
            Property::Scalar(s, name) => props.push((*s, name.clone())),
            Property::List(..) => return Ok(None),
        }
    }
    let col = |n: &str| props.iter().position(|(_, m)| m == n);
    let (Some(x), Some(y), Some(z)) = (col("x"), col("y"), col("z")) else { return Ok(None) };
    let normals = match (col("nx"), col("ny"), col("nz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    Ok(Some(PlyLayout {
        encoding: header.encoding,
        props,
        xyz: [x, y, z],
        normals,
        count: vertex.count as u64,
        body_start: header.body_start,
        header_lines: header.lines,
        comments: header.comments,
    }))
}

/// A point file being read.
enum Source {
    Xyz {
        path: PathBuf,
        reader: BufReader<File>,
        lines: xyz::Lines,
        line: usize,
        text: String,
        consumed: u64,
        read: u64,
    },
    Ply {
        path: PathBuf,
        reader: BufReader<File>,
        layout: PlyLayout,
        read: u64,
        line: usize,
        consumed: u64,
        text: String,
    },
    #[cfg(feature = "las")]
    Las { path: PathBuf, points: io::las::Points },
}

impl Source {
    fn open(path: &Path) -> Result<Self, ReadError> {
        let fail = |f: Fault| ReadError { path: path.to_path_buf(), location: f.location, message: f.message };
        let open = || {
            File::open(path)
                .map(|f| BufReader::with_capacity(1 << 20, f))
                .map_err(|e| fail(Fault::file(format!("cannot read: {e}"))))
        };
        let path_buf = path.to_path_buf();
        match Format::from_path(path) {
            Some(Format::Xyz) => Ok(Self::Xyz {
                path: path_buf,
                reader: open()?,
                lines: xyz::Lines::default(),
                line: 0,
                text: String::new(),
                consumed: 0,
                read: 0,
            }),
            Some(Format::Ply) => {
                let layout = ply_layout(path)?
                    .ok_or_else(|| fail(Fault::file("not a point set of scalar vertex properties: it loads whole")))?;
                let mut reader = open()?;
                reader
                    .seek(SeekFrom::Start(layout.body_start as u64))
                    .map_err(|e| fail(Fault::file(format!("cannot read: {e}"))))?;
                let (line, consumed) = (layout.header_lines, layout.body_start as u64);
                Ok(Self::Ply { path: path_buf, reader, layout, read: 0, line, consumed, text: String::new() })
            }
            #[cfg(feature = "las")]
            Some(Format::Las) => {
                let file = open()?;
                Ok(Self::Las { path: path_buf, points: io::las::Points::new(file).map_err(fail)? })
            }
            _ => Err(fail(Fault::file("not a point file that streams (.xyz .csv .txt .pts .ply .las .laz)"))),
        }
    }

    /// The next chunk of at most `max` points; `None` at the end.
    fn next(&mut self, max: usize) -> Result<Option<Chunk>, ReadError> {
        let fail =
            |path: &Path, f: Fault| ReadError { path: path.to_path_buf(), location: f.location, message: f.message };
        match self {
            Self::Xyz { path, reader, lines, line, text, consumed, read } => {
                let mut c = Chunk { first: *read, ..Chunk::default() };
                while c.positions.len() < max {
                    text.clear();
                    let n = reader
                        .read_line(text)
                        .map_err(|e| fail(path, Fault::line(*line + 1, format!("cannot read: {e}"))))?;
                    if n == 0 {
                        break;
                    }
                    *line += 1;
                    *consumed += n as u64;
                    if let Some((p, normal)) = lines.parse(text, *line).map_err(|f| fail(path, f))? {
                        c.positions.push(p);
                        c.normals.extend(normal);
                    }
                }
                if c.positions.is_empty() {
                    if *read == 0 {
                        return Err(fail(path, Fault::file("no point in the file")));
                    }
                    return Ok(None);
                }
                *read += c.positions.len() as u64;
                c.consumed = *consumed;
                Ok(Some(c))
            }
            Self::Ply { path, reader, layout, read, line, consumed, text } => {
                let n = (layout.count - *read).min(max as u64) as usize;
                if n == 0 {
                    return Ok(None);
                }
                let width = layout.props.len();
                let mut c = Chunk { first: *read, ..Chunk::default() };
                c.values.reserve(n * width);
                match layout.encoding {
                    Encoding::Ascii => {
                        for k in 0..n {
                            let index = *read + k as u64;
                            // Blank lines are passed over, as the whole-file reader does.
                            let toks = loop {
                                text.clear();
                                let got = reader
                                    .read_line(text)
                                    .map_err(|e| fail(path, Fault::line(*line + 1, format!("cannot read: {e}"))))?;
                                if got == 0 {
                                    return Err(fail(
                                        path,
                                        Fault::file(format!("the file ends before vertex {index}")),
                                    ));
                                }
                                *line += 1;
                                *consumed += got as u64;
                                if !text.trim().is_empty() {
                                    break text.split_whitespace();
                                }
                            };
                            let mut toks = toks;
                            for (s, _) in &layout.props {
                                let Some(t) = toks.next() else {
                                    return Err(fail(
                                        path,
                                        Fault::line(*line, format!("vertex {index} has too few values")),
                                    ));
                                };
                                let v = t.parse::<f64>().map_err(|_| {
                                    fail(
                                        path,
                                        Fault::line(*line, format!("expected a number in vertex {index}, found `{t}`")),
                                    )
                                })?;
                                if !v.is_finite() {
                                    return Err(fail(
                                        path,
                                        Fault::line(*line, format!("vertex {index} has a value that is not finite")),
                                    ));
                                }
                                if !s.holds(v) {
                                    let m = format!("expected a {} in vertex {index}, found `{t}`", s.name());
                                    return Err(fail(path, Fault::line(*line, m)));
                                }
                                c.values.push(v);
                            }
                        }
                    }
                    Encoding::Little | Encoding::Big => {
                        let big = layout.encoding == Encoding::Big;
                        let stride = layout.stride();
                        let mut bytes = vec![0u8; n * stride];
                        if let Err(e) = reader.read_exact(&mut bytes) {
                            let at = *consumed as usize;
                            let message = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                                format!("the file is truncated inside the vertices {}..{}", *read, *read + n as u64)
                            } else {
                                format!("cannot read: {e}")
                            };
                            return Err(fail(path, Fault::byte(at, message)));
                        }
                        // Column by column: the type is matched once per column.
                        let offsets = layout.offsets();
                        for ((s, _), &off) in layout.props.iter().zip(&offsets) {
                            if matches!(s, Scalar::F32 | Scalar::F64) {
                                if let Some(k) =
                                    column(&bytes, stride, off, *s, big).iter().position(|v| !v.is_finite())
                                {
                                    let at = *consumed as usize + k * stride + off;
                                    let index = *read + k as u64;
                                    let m = format!("vertex {index} has a value that is not finite");
                                    return Err(fail(path, Fault::byte(at, m)));
                                }
                            }
                        }
                        let triples = |cols: [usize; 3]| -> Vec<DVec3> {
                            let types = cols.map(|i| layout.props[i].0);
                            triple(&bytes, stride, cols.map(|i| offsets[i]), types, big)
                        };
                        c.positions = triples(layout.xyz);
                        if let Some(cols) = layout.normals {
                            c.normals = triples(cols);
                        }
                        *consumed += bytes.len() as u64;
                        c.raw = bytes;
                    }
                }
                if layout.encoding == Encoding::Ascii {
                    let [x, y, z] = layout.xyz;
                    c.positions = c.values.chunks_exact(width).map(|r| DVec3::new(r[x], r[y], r[z])).collect();
                    if let Some([a, b, d]) = layout.normals {
                        c.normals = c.values.chunks_exact(width).map(|r| DVec3::new(r[a], r[b], r[d])).collect();
                    }
                }
                *read += n as u64;
                c.consumed = *consumed;
                Ok(Some(c))
            }
            #[cfg(feature = "las")]
            Self::Las { path, points } => {
                let mut c = Chunk { first: points.read, ..Chunk::default() };
                if points.next(max as u64, &mut c.raw, &mut c.positions).map_err(|f| fail(path, f))? == 0 {
                    if points.read == 0 {
                        return Err(fail(path, Fault::file("no point in the file")));
                    }
                    return Ok(None);
                }
                c.consumed = points.read * points.record_len() as u64;
                Ok(Some(c))
            }
        }
    }

    /// A PLY input's layout.
    fn ply(&self) -> Option<&PlyLayout> {
        match self {
            Self::Ply { layout, .. } => Some(layout),
            _ => None,
        }
    }

    /// The number of points, where the header declares it.
    fn count(&self) -> Option<u64> {
        match self {
            Self::Xyz { .. } => None,
            Self::Ply { layout, .. } => Some(layout.count),
            #[cfg(feature = "las")]
            Self::Las { points, .. } => Some(points.count),
        }
    }
}

/// A point file being written, into a temporary file.
enum Sink {
    Xyz {
        out: BufWriter<File>,
        path: PathBuf,
        text: String,
    },
    Ply {
        out: BufWriter<File>,
        path: PathBuf,
        /// The input's layout, kept; `None`: positions (and normals) as doubles.
        layout: Option<PlyLayout>,
        encoding: Encoding,
        /// Where the vertex count is, when the input did not declare it.
        count_at: Option<u64>,
        /// Whether the doubles layout has normals (decided on the first chunk).
        normals: Option<bool>,
        bytes: Vec<u8>,
        text: String,
        header: Vec<String>,
    },
    #[cfg(feature = "las")]
    Las {
        /// Never dropped unclosed: the `las` writer's `Drop` closes it and
        /// panics if that fails (a header the crate refuses at close, found by
        /// fuzzing). On an error it is leaked; the temporary file goes anyway.
        writer: std::mem::ManuallyDrop<Box<las::Writer<BufWriter<File>>>>,
        path: PathBuf,
        quantum: io::las::Quantum,
        header: las::Header,
    },
}

impl Sink {
    fn create(
        tmp: &tempfile::NamedTempFile,
        path: &Path,
        source: &Source,
        options: WriteOptions,
    ) -> Result<Self, WriteError> {
        let fail = |m: String| write_error(path, m);
        let file = tmp.as_file().try_clone().map_err(|e| fail(format!("cannot write: {e}")))?;
        let out = BufWriter::with_capacity(1 << 20, file);
        let path_buf = path.to_path_buf();
        match Format::from_path(path) {
            Some(Format::Xyz) => Ok(Self::Xyz { out, path: path_buf, text: String::new() }),
            Some(Format::Ply) => {
                let encoding = if options.ascii {
                    Encoding::Ascii
                } else if options.big_endian {
                    Encoding::Big
                } else {
                    Encoding::Little
                };
                let layout = source.ply().cloned();
                let mut header = vec!["ply".to_string(), format!("format {} 1.0", encoding_name(encoding))];
                match &layout {
                    Some(l) => header.extend(l.comments.iter().cloned()),
                    None => header.push("comment spacewarp".into()),
                }
                Ok(Self::Ply {
                    out,
                    path: path_buf,
                    layout,
                    encoding,
                    count_at: None,
                    normals: None,
                    bytes: Vec::new(),
                    text: String::new(),
                    header,
                })
            }
            #[cfg(feature = "las")]
            Some(Format::Las) => {
                let Source::Las { points, .. } = source else {
                    return Err(fail(
                        "LAS files are written from LAS inputs only, whose scale, offset and attributes they keep; \
                         write .ply or .xyz"
                            .into(),
                    ));
                };
                let compressed = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("laz"));
                let mut builder = las::Builder::from(points.header().clone());
                builder.point_format.is_compressed = compressed;
                // The writer adds its own laszip record to a compressed file.
                builder.vlrs.retain(|v| !(v.user_id == "laszip encoded" && v.record_id == 22204));
                let header = builder.into_header().map_err(|e| fail(format!("cannot write this LAS header: {e}")))?;
                let writer = las::Writer::new(out, header.clone())
                    .map_err(|e| fail(format!("cannot write this LAS header: {e}")))?;
                Ok(Self::Las {
                    writer: std::mem::ManuallyDrop::new(Box::new(writer)),
                    path: path_buf,
                    quantum: points.quantum(),
                    header,
                })
            }
            Some(other) => Err(fail(format!(
                "a point file streams into .ply, .xyz (.csv .txt .pts) or .las/.laz, not .{}",
                other.extension()
            ))),
            None => Err(fail(format!("unknown extension: use one of {}", Format::EXTENSIONS))),
        }
        .and_then(|mut sink| {
            sink.start(source.count())?;
            Ok(sink)
        })
    }

    /// Writes what comes before the points, where it is known now.
    fn start(&mut self, count: Option<u64>) -> Result<(), WriteError> {
        if let Self::Ply { layout: Some(layout), .. } = self {
            let props = layout.props.clone();
            return self.ply_header(count, &props);
        }
        Ok(())
    }

    /// The PLY header, with `props`; a count to fill in at the end if `count`
    /// is not known.
    fn ply_header(&mut self, count: Option<u64>, props: &[(Scalar, String)]) -> Result<(), WriteError> {
        let Self::Ply { out, path, count_at, header, .. } = self else { return Ok(()) };
        let mut h = header.join("\n");
        h.push_str("\nelement vertex ");
        match count {
            Some(n) => h.push_str(&n.to_string()),
            None => {
                *count_at = Some(h.len() as u64);
                h.push_str(&format!("{:020}", 0));
            }
        }
        h.push('\n');
        for (s, name) in props {
            h.push_str(&format!("property {} {name}\n", s.name()));
        }
        h.push_str("end_header\n");
        out.write_all(h.as_bytes()).map_err(|e| write_error(path, format!("cannot write: {e}")))
    }

    fn write(&mut self, mut c: Chunk) -> Result<(), WriteError> {
        match self {
            Self::Xyz { out, path, text } => {
                text.clear();
                for (i, &p) in c.positions.iter().enumerate() {
                    xyz::line(text, p, c.normals.get(i).copied());
                }
                out.write_all(text.as_bytes()).map_err(|e| write_error(path, format!("cannot write: {e}")))
            }
            Self::Ply { layout: None, normals: None, .. } => {
                let has = !c.normals.is_empty();
                if let Self::Ply { normals, .. } = self {
                    *normals = Some(has);
                }
                let names: &[&str] = if has { &["x", "y", "z", "nx", "ny", "nz"] } else { &["x", "y", "z"] };
                let props: Vec<(Scalar, String)> = names.iter().map(|n| (Scalar::F64, (*n).to_string())).collect();
                self.ply_header(None, &props)?;
                self.write(c)
            }
            Self::Ply { out, path, layout, encoding, normals, bytes, text, .. } => {
                let fail = |e: std::io::Error| write_error(path, format!("cannot write: {e}"));
                let big = *encoding == Encoding::Big;
                let Some(l) = layout else {
                    // Positions (and normals) as doubles.
                    let with_normals = normals.unwrap_or(false);
                    let props = if with_normals { 6 } else { 3 };
                    let rows = c.positions.iter().enumerate().map(|(i, p)| {
                        let n = c.normals.get(i).copied().unwrap_or(DVec3::ZERO);
                        [p.x, p.y, p.z, n.x, n.y, n.z]
                    });
                    if *encoding == Encoding::Ascii {
                        text.clear();
                        for row in rows {
                            for (k, v) in row[..props].iter().enumerate() {
                                if k > 0 {
                                    text.push(' ');
                                }
                                Scalar::F64.print(*v, text);
                            }
                            text.push('\n');
                        }
                        return out.write_all(text.as_bytes()).map_err(fail);
                    }
                    bytes.clear();
                    for row in rows {
                        for v in &row[..props] {
                            Scalar::F64.encode(*v, big, bytes);
                        }
                    }
                    return out.write_all(bytes).map_err(fail);
                };
                // The input's layout: x, y, z (and normals) fitted to their
                // types (a double holds every finite value: nothing to check).
                let triples = [Some((l.xyz, &c.positions)), l.normals.zip(Some(&c.normals))];
                let mut columns: Vec<(usize, &[DVec3], usize)> = Vec::with_capacity(6);
                for (cols, points) in triples.into_iter().flatten() {
                    for (k, &col) in cols.iter().enumerate() {
                        let (s, name) = &l.props[col];
                        if *s != Scalar::F64 {
                            if let Some((i, v)) =
                                points.iter().map(|p| p.to_array()[k]).enumerate().find(|(_, v)| fit(*s, *v).is_none())
                            {
                                let i = c.first + i as u64;
                                let m = format!("point {i} (from 0): {name} = {v} does not fit its type {}", s.name());
                                return Err(write_error(path, m));
                            }
                        }
                        columns.push((col, points.as_slice(), k));
                    }
                }
                let stride = l.stride();
                let offsets = l.offsets();
                if l.encoding != Encoding::Ascii && l.encoding == *encoding {
                    // The records as they came, with their coordinates replaced.
                    let mut raw = std::mem::take(&mut c.raw);
                    for (col, points, k) in columns {
                        let s = l.props[col].0;
                        put_column(&mut raw, stride, offsets[col], s, big, fitted(s, points, k));
                    }
                    return out.write_all(&raw).map_err(fail);
                }
                // Another encoding: every value, row by row.
                let width = l.props.len();
                let mut values = if l.encoding == Encoding::Ascii {
                    std::mem::take(&mut c.values)
                } else {
                    let in_big = l.encoding == Encoding::Big;
                    let columns: Vec<Vec<f64>> =
                        (0..width).map(|i| column(&c.raw, stride, offsets[i], l.props[i].0, in_big)).collect();
                    (0..c.positions.len()).flat_map(|r| columns.iter().map(move |col| col[r])).collect()
                };
                for (col, points, k) in columns {
                    for (row, v) in values.chunks_exact_mut(width).zip(fitted(l.props[col].0, points, k)) {
                        row[col] = v;
                    }
                }
                if *encoding == Encoding::Ascii {
                    text.clear();
                    for row in values.chunks_exact(width) {
                        for (k, (&v, (s, _))) in row.iter().zip(&l.props).enumerate() {
                            if k > 0 {
                                text.push(' ');
                            }
                            s.print(v, text);
                        }
                        text.push('\n');
                    }
                    return out.write_all(text.as_bytes()).map_err(fail);
                }
                bytes.clear();
                for row in values.chunks_exact(width) {
                    for (&v, (s, _)) in row.iter().zip(&l.props) {
                        s.encode(v, big, bytes);
                    }
                }
                out.write_all(bytes).map_err(fail)
            }
            #[cfg(feature = "las")]
            Self::Las { writer, path, quantum, header } => {
                let mut raw = std::mem::take(&mut c.raw);
                let len = raw.len() / c.positions.len().max(1);
                // The writer checks at its close what the reader does not: a
                // return number above 5 in a file before LAS 1.4 reads, but
                // does not write (formats 0 to 5 keep it in byte 14's low 3 bits).
                let legacy = header.version() < las::Version::new(1, 4);
                for (i, rec) in raw.chunks_exact_mut(len.max(1)).enumerate() {
                    if legacy && rec.len() > 14 && rec[14] & 0x07 > 5 {
                        return Err(write_error(
                            path,
                            format!(
                                "point {} (from 0) has return number {}, which a LAS {} file cannot hold (1 to 5): \
                                 write .ply or .xyz",
                                c.first + i as u64,
                                rec[14] & 0x07,
                                header.version()
                            ),
                        ));
                    }
                    quantum
                        .encode(c.positions[i], rec)
                        .map_err(|m| write_error(path, format!("point {} (from 0): {m}", c.first + i as u64)))?;
                }
                let data = las::PointDataBuilder::new()
                    .for_header(header)
                    .build_from_bytes(raw)
                    .map_err(|e| write_error(path, format!("cannot write: {e}")))?;
                writer.write_points(&data).map_err(|e| write_error(path, format!("cannot write: {e}")))
            }
        }
    }

    /// Completes the file: the vertex count where it was not known, the
    /// LAS header's counts and bounds, everything flushed.
    fn finish(self, points: u64) -> Result<(), WriteError> {
        match self {
            Self::Xyz { mut out, path, .. } => {
                out.flush().map_err(|e| write_error(&path, format!("cannot write: {e}")))
            }
            Self::Ply { mut out, path, count_at, normals, layout, .. } => {
                let fail = |e: std::io::Error| write_error(&path, format!("cannot write: {e}"));
                if layout.is_none() && normals.is_none() {
                    // No chunk came: an empty file cannot happen (the readers refuse it).
                    return Err(write_error(&path, "no point to write".into()));
                }
                out.flush().map_err(fail)?;
                if let Some(at) = count_at {
                    let file = out.get_mut();
                    file.seek(SeekFrom::Start(at)).map_err(fail)?;
                    file.write_all(format!("{points:020}").as_bytes()).map_err(fail)?;
                }
                Ok(())
            }
            #[cfg(feature = "las")]
            Self::Las { mut writer, path, .. } => {
                let fail = |e: las::Error| write_error(&path, format!("cannot write: {e}"));
                writer.close().map_err(fail)?;
                // Closed: dropping it now is safe.
                let mut out = std::mem::ManuallyDrop::into_inner(writer).into_inner().map_err(fail)?;
                out.flush().map_err(|e| write_error(&path, format!("cannot write: {e}")))
            }
        }
    }
}

/// The values of one property of binary records `raw` (`stride` bytes each,
/// the property at `off`).
fn column(raw: &[u8], stride: usize, off: usize, s: Scalar, big: bool) -> Vec<f64> {
    macro_rules! col {
        ($t:ty) => {{
            const N: usize = std::mem::size_of::<$t>();
            raw.chunks_exact(stride)
                .map(|r| {
                    let b: [u8; N] = r[off..off + N].try_into().unwrap_or([0; N]);
                    f64::from(if big { <$t>::from_be_bytes(b) } else { <$t>::from_le_bytes(b) })
                })
                .collect()
        }};
    }
    match s {
        Scalar::I8 => col!(i8),
        Scalar::U8 => col!(u8),
        Scalar::I16 => col!(i16),
        Scalar::U16 => col!(u16),
        Scalar::I32 => col!(i32),
        Scalar::U32 => col!(u32),
        Scalar::F32 => col!(f32),
        Scalar::F64 => col!(f64),
    }
}

/// Three properties of binary records as points: in one pass where they
/// share a floating type (x, y, z almost always do), else column by column.
fn triple(raw: &[u8], stride: usize, off: [usize; 3], types: [Scalar; 3], big: bool) -> Vec<DVec3> {
    macro_rules! tri {
        ($t:ty) => {{
            const N: usize = std::mem::size_of::<$t>();
            let get = |r: &[u8], o: usize| {
                let b: [u8; N] = r[o..o + N].try_into().unwrap_or([0; N]);
                f64::from(if big { <$t>::from_be_bytes(b) } else { <$t>::from_le_bytes(b) })
            };
            raw.chunks_exact(stride).map(|r| DVec3::new(get(r, off[0]), get(r, off[1]), get(r, off[2]))).collect()
        }};
    }
    match types {
        [Scalar::F64, Scalar::F64, Scalar::F64] => tri!(f64),
        [Scalar::F32, Scalar::F32, Scalar::F32] => tri!(f32),
        _ => {
            let [a, b, d] = [0, 1, 2].map(|k| column(raw, stride, off[k], types[k], big));
            a.iter().zip(&b).zip(&d).map(|((&a, &b), &d)| DVec3::new(a, b, d)).collect()
        }
    }
}

/// Stores `values` (which type `s` holds) as one property of binary records
/// `raw`, as [`column`] reads them.
fn put_column(raw: &mut [u8], stride: usize, off: usize, s: Scalar, big: bool, values: impl Iterator<Item = f64>) {
    macro_rules! put {
        ($t:ty) => {{
            const N: usize = std::mem::size_of::<$t>();
            for (r, v) in raw.chunks_exact_mut(stride).zip(values) {
                let v = v as $t;
                r[off..off + N].copy_from_slice(&if big { v.to_be_bytes() } else { v.to_le_bytes() });
            }
        }};
    }
    match s {
        Scalar::I8 => put!(i8),
        Scalar::U8 => put!(u8),
        Scalar::I16 => put!(i16),
        Scalar::U16 => put!(u16),
        Scalar::I32 => put!(i32),
        Scalar::U32 => put!(u32),
        Scalar::F32 => put!(f32),
        Scalar::F64 => put!(f64),
    }
}

/// Coordinate `k` of `points`, fitted to type `s` (checked before).
fn fitted(s: Scalar, points: &[DVec3], k: usize) -> impl Iterator<Item = f64> + '_ {
    points.iter().map(move |p| {
        let v = p.to_array()[k];
        fit(s, v).unwrap_or(v)
    })
}

/// `v` as the nearest value of type `s`, if it has one.
fn fit(s: Scalar, v: f64) -> Option<f64> {
    let v = match s {
        Scalar::F64 => v,
        Scalar::F32 => f64::from(v as f32),
        _ => v.round(),
    };
    s.holds(v).then_some(v)
}

fn encoding_name(e: Encoding) -> &'static str {
    match e {
        Encoding::Ascii => "ascii",
        Encoding::Little => "binary_little_endian",
        Encoding::Big => "binary_big_endian",
    }
}

#[cfg(test)]
mod tests;
