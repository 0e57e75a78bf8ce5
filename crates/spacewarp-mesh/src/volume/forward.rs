//! The input of a one-pass reader of a mesh file: read forward once, its
//! place kept for messages, what is read copied to an output while copying
//! is on. Gmsh's reader ([`super::gmsh`]) and VTK legacy's
//! ([`super::legacy`]) are built on it.

use super::{CellKind, Cells};
use crate::io::Location;
use glam::DVec3;
use std::io::{BufRead, Write};
use std::ops::ControlFlow;

pub(crate) type Fault = (Location, String);

/// Why a pass stopped.
#[derive(Debug)]
pub(crate) enum Stop {
    /// The input is malformed or unreadable.
    Fault(Fault),
    /// The output could not be written.
    Output(std::io::Error),
    /// The visitor stopped it (and keeps why).
    Visitor,
}

impl Stop {
    /// The fault, for passes that neither write nor stop.
    pub(crate) fn into_fault(self) -> Fault {
        match self {
            Self::Fault(f) => f,
            Self::Output(e) => (Location::File, format!("cannot write: {e}")),
            Self::Visitor => (Location::File, "the pass was stopped".into()),
        }
    }
}

/// What a pass hands on, in file order.
pub(crate) trait Visit {
    /// Nodes `first..first + points.len()`, one block of the file; the visitor
    /// may overwrite `points` with the coordinates to write in their place.
    fn nodes(&mut self, first: usize, points: &mut [DVec3]) -> ControlFlow<()>;
    /// The elements that follow are of type `kind`.
    fn block(&mut self, kind: &CellKind);
    /// An element: its nodes' indices (counted from 0 in file order).
    fn element(&mut self, nodes: &[usize]);
}

/// The encoding of a binary file.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Binary {
    pub(crate) big_endian: bool,
    /// The size of Gmsh's size_t in bytes (4 or 8).
    pub(crate) size_t: usize,
}

/// Bytes read between two calls of the progress callback.
pub(crate) const PROGRESS_EVERY: usize = 4 << 20;

/// The input, read forward: its place kept for messages, and what is read
/// copied to the output while `copy` is on.
pub(crate) struct Input<'o, R> {
    pub(crate) r: R,
    /// Bytes read so far.
    pub(crate) at: usize,
    /// The input's size in bytes (a bound on the counts it holds).
    pub(crate) len: usize,
    /// The current line (read whole, for ASCII parts), its number from 1, and
    /// the place reached in it.
    pub(crate) line: Vec<u8>,
    pub(crate) line_no: usize,
    pub(crate) cur: usize,
    pub(crate) out: Option<&'o mut dyn Write>,
    pub(crate) copy: bool,
    /// The section being read, for messages.
    pub(crate) section: &'static str,
    /// Gmsh's `$`, which opens a section line and so cannot begin a token;
    /// `None` for formats without one.
    pub(crate) mark: Option<u8>,
    pub(crate) binary: Option<Binary>,
    pub(crate) progress: &'o mut dyn FnMut(usize),
    pub(crate) next_progress: usize,
}

impl<'o, R: BufRead> Input<'o, R> {
    /// The start of `r`, of `len` bytes, copied to `out` if any; `section`
    /// names where it is for messages, `mark` is the format's section mark.
    pub(crate) fn new(
        r: R,
        len: usize,
        out: Option<&'o mut dyn Write>,
        progress: &'o mut dyn FnMut(usize),
        section: &'static str,
        mark: Option<u8>,
    ) -> Self {
        Self {
            r,
            at: 0,
            len,
            line: Vec::new(),
            line_no: 0,
            cur: 0,
            out,
            copy: true,
            section,
            mark,
            binary: None,
            progress,
            next_progress: PROGRESS_EVERY,
        }
    }
}

impl<R: BufRead> Input<'_, R> {
    /// A fault at the place reached: a line in an ASCII file, a byte in a binary one.
    pub(crate) fn fault(&self, m: impl Into<String>) -> Stop {
        Stop::Fault((self.place(), m.into()))
    }

    pub(crate) fn place(&self) -> Location {
        if self.binary.is_some() {
            Location::Byte(self.at)
        } else {
            Location::Line(self.line_no)
        }
    }

    pub(crate) fn emit(out: &mut Option<&mut dyn Write>, bytes: &[u8]) -> Result<(), Stop> {
        match out {
            Some(o) => o.write_all(bytes).map_err(Stop::Output),
            None => Ok(()),
        }
    }

    pub(crate) fn advance(&mut self, n: usize) {
        self.at += n;
        if self.at >= self.next_progress {
            (self.progress)(self.at);
            self.next_progress = self.at + PROGRESS_EVERY;
        }
    }

    /// Reads the next line whole (copied while `copy` is on); false at the end.
    pub(crate) fn pull(&mut self) -> Result<bool, Stop> {
        self.line.clear();
        self.cur = 0;
        let n = self
            .r
            .read_until(b'\n', &mut self.line)
            .map_err(|e| Stop::Fault((Location::Byte(self.at), format!("cannot read: {e}"))))?;
        self.advance(n);
        self.line_no += 1;
        if self.copy {
            Self::emit(&mut self.out, &self.line)?;
        }
        Ok(n > 0)
    }

    /// The next whitespace-separated token of an ASCII section, as a range of `line`.
    pub(crate) fn token(&mut self, what: &str) -> Result<std::ops::Range<usize>, Stop> {
        loop {
            while self.cur < self.line.len() && self.line[self.cur].is_ascii_whitespace() {
                self.cur += 1;
            }
            if self.cur < self.line.len() {
                break;
            }
            if !self.pull()? {
                let s = self.section;
                if self.mark.is_none() {
                    // The place is the last line, not the one past it.
                    let place = match self.place() {
                        Location::Line(n) => Location::Line(n.saturating_sub(1)),
                        other => other,
                    };
                    return Err(Stop::Fault((place, format!("the file ends where {what} was expected"))));
                }
                return Err(self.fault(format!("the file ends inside ${s} where {what} was expected (no $End{s})")));
            }
        }
        let start = self.cur;
        while self.cur < self.line.len() && !self.line[self.cur].is_ascii_whitespace() {
            self.cur += 1;
        }
        if Some(self.line[start]) == self.mark {
            return Err(self.fault(format!("the section ends where {what} was expected")));
        }
        Ok(start..self.cur)
    }

    pub(crate) fn text(&self, t: std::ops::Range<usize>) -> &str {
        std::str::from_utf8(&self.line[t]).unwrap_or("(not ASCII text)")
    }

    pub(crate) fn int(&mut self, what: &str) -> Result<i64, Stop> {
        let t = self.token(what)?;
        let s = self.text(t);
        s.parse().map_err(|_| self.fault(format!("expected an integer for {what}, found `{s}`")))
    }

    pub(crate) fn real(&mut self, what: &str) -> Result<f64, Stop> {
        let t = self.token(what)?;
        let s = self.text(t);
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.fault(format!("{what} is not finite: `{s}`"))),
            Err(_) => Err(self.fault(format!("expected a number for {what}, found `{s}`"))),
        }
    }

    /// Whether more tokens follow on the current line.
    pub(crate) fn more_on_line(&mut self) -> bool {
        while self.cur < self.line.len() && self.line[self.cur].is_ascii_whitespace() {
            self.cur += 1;
        }
        self.cur < self.line.len()
    }

    /// `N` bytes of a binary section.
    pub(crate) fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], Stop> {
        let mut b = [0u8; N];
        self.r.read_exact(&mut b).map_err(|e| {
            let m = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                format!("the file ends where {what} was expected")
            } else {
                format!("cannot read: {e}")
            };
            Stop::Fault((Location::Byte(self.at), m))
        })?;
        self.advance(N);
        if self.copy {
            Self::emit(&mut self.out, &b)?;
        }
        Ok(b)
    }

    pub(crate) fn enc(&self) -> Binary {
        self.binary.unwrap_or(Binary { big_endian: false, size_t: 8 })
    }

    pub(crate) fn bin_int(&mut self, what: &str) -> Result<i64, Stop> {
        let b = self.take::<4>(what)?;
        Ok(i64::from(if self.enc().big_endian { i32::from_be_bytes(b) } else { i32::from_le_bytes(b) }))
    }

    pub(crate) fn bin_size(&mut self, what: &str) -> Result<u64, Stop> {
        let big = self.enc().big_endian;
        Ok(if self.enc().size_t == 4 {
            let b = self.take::<4>(what)?;
            u64::from(if big { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) })
        } else {
            let b = self.take::<8>(what)?;
            if big {
                u64::from_be_bytes(b)
            } else {
                u64::from_le_bytes(b)
            }
        })
    }

    pub(crate) fn bin_real(&mut self, what: &str) -> Result<f64, Stop> {
        let at = self.at;
        let b = self.take::<8>(what)?;
        let v = if self.enc().big_endian { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) };
        if v.is_finite() {
            Ok(v)
        } else {
            Err(Stop::Fault((Location::Byte(at), format!("{what} is not finite"))))
        }
    }

    pub(crate) fn put_real(&mut self, v: f64) -> Result<(), Stop> {
        let b = if self.enc().big_endian { v.to_be_bytes() } else { v.to_le_bytes() };
        Self::emit(&mut self.out, &b)
    }

    /// A count read from the file, bounded by what the rest of it could hold
    /// at `each` bytes an entry.
    pub(crate) fn count(&self, n: i64, what: &str, each: usize) -> Result<usize, Stop> {
        let left = self.len.saturating_sub(self.at) / each.max(1);
        usize::try_from(n)
            .ok()
            .filter(|&n| n <= left)
            .ok_or_else(|| self.fault(format!("{what} {n} is negative or more than the file can hold")))
    }

    /// An integer of the section in the file's encoding.
    pub(crate) fn int_any(&mut self, what: &str) -> Result<i64, Stop> {
        if self.binary.is_some() {
            self.bin_int(what)
        } else {
            self.int(what)
        }
    }

    /// A size (a count or a tag) in the file's encoding: not negative.
    pub(crate) fn size_any(&mut self, what: &str) -> Result<u64, Stop> {
        if self.binary.is_some() {
            return self.bin_size(what);
        }
        let v = self.int(what)?;
        u64::try_from(v).map_err(|_| self.fault(format!("{what} is negative")))
    }

    pub(crate) fn real_any(&mut self, what: &str) -> Result<f64, Stop> {
        if self.binary.is_some() {
            self.bin_real(what)
        } else {
            self.real(what)
        }
    }

    /// The rest of the input, copied as it is (while `copy` is on).
    pub(crate) fn copy_rest(&mut self) -> Result<(), Stop> {
        loop {
            let chunk =
                self.r.fill_buf().map_err(|e| Stop::Fault((Location::Byte(self.at), format!("cannot read: {e}"))))?;
            let n = chunk.len();
            if n == 0 {
                return Ok(());
            }
            if self.copy {
                Self::emit(&mut self.out, chunk)?;
            }
            self.r.consume(n);
            self.advance(n);
        }
    }
}

/// A visitor that keeps what it is handed.
pub(crate) struct Collect {
    pub(crate) points: Vec<DVec3>,
    pub(crate) cells: Cells,
    kind: u32,
}

impl Collect {
    pub(crate) fn new() -> Self {
        Self { points: Vec::new(), cells: Cells::new(), kind: 0 }
    }
}

impl Visit for Collect {
    fn nodes(&mut self, _first: usize, points: &mut [DVec3]) -> ControlFlow<()> {
        self.points.extend_from_slice(points);
        ControlFlow::Continue(())
    }

    fn block(&mut self, kind: &CellKind) {
        self.kind = self.cells.kind_index(kind);
    }

    fn element(&mut self, nodes: &[usize]) {
        self.cells.push(self.kind, nodes.iter().copied());
    }
}

/// A visitor that puts given coordinates in place of the file's.
pub(crate) struct Put<'a>(pub(crate) &'a [DVec3]);

impl Visit for Put<'_> {
    fn nodes(&mut self, first: usize, points: &mut [DVec3]) -> ControlFlow<()> {
        match self.0.get(first..first + points.len()) {
            Some(p) => {
                points.copy_from_slice(p);
                ControlFlow::Continue(())
            }
            None => ControlFlow::Break(()),
        }
    }

    fn block(&mut self, _kind: &CellKind) {}

    fn element(&mut self, _nodes: &[usize]) {}
}
