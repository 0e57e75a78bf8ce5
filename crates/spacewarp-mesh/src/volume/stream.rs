//! Volume meshes deformed as they stream: the file read once, forward, and
//! the result written as it goes, certified cell by cell.
//!
//! What streams ([`streams`]):
//! * Gmsh 4.1 files, ASCII and binary. Their nodes come before their
//!   elements, so each element is measured as it is read, before and after
//!   the deformation, and passed on; every other section is copied as it is
//!   read. What stays in memory is the points, as they were and as they are
//!   moved (48 bytes a point, for the certificate, which reads any cell's
//!   corners), and the node tags' index: not the elements, the data sections
//!   or either file.
//! * VTK legacy files, ASCII and binary, versions up to 5.1. Their points
//!   come first and are moved as they are read; their cells' types come after
//!   all the cells' nodes, so the nodes are held until then, compactly (4
//!   bytes a node and 8 a cell, about 40 MB for 10⁶ hexahedra), and each cell
//!   is measured when its type arrives. The point and cell data that follow
//!   are copied without being read.
//!
//! In both, the output is the one the whole-file path ([`super::VolumeMesh`])
//! writes, byte for byte (tested).
//!
//! XML files (`.vtu`) are read whole: their arrays may be compressed, or
//! appended after the XML in any order with their offsets in the header, so
//! a writer that changed a compressed points array would have to rewrite the
//! offsets before it, and `vtkio` parses whole files only.

use super::forward::{Stop, Visit};
use super::{gmsh, legacy};
use super::{CellKind, Summary, VolumeFormat};
use crate::io::{self, Location, ReadError, WriteError};
use crate::stream::StreamError;
use glam::DVec3;
use spacewarp::Deformation;
use std::collections::BTreeMap;
use std::io::{BufReader, BufWriter, Write};
use std::ops::ControlFlow;
use std::path::Path;

/// What [`deform_file`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct Streamed {
    /// The number of points.
    pub points: usize,
    /// The number of cells of each type, by name.
    pub cells: BTreeMap<String, usize>,
    /// The certificate of the cells before the deformation…
    pub before: Summary,
    /// … and after it.
    pub after: Summary,
    /// The type of the first cell inverted after it, if any.
    pub first_inverted_kind: Option<String>,
    /// Whether the output was written (the caller's `accept` said so).
    pub written: bool,
}

/// Whether [`deform_file`] streams files of `path`'s format (Gmsh's and VTK
/// legacy's).
#[must_use]
pub fn streams(path: &Path) -> bool {
    matches!(VolumeFormat::from_path(path), Some(VolumeFormat::Gmsh | VolumeFormat::VtkLegacy))
}

/// The visitor of a streaming deformation.
struct Deform<'a> {
    f: &'a dyn Deformation,
    before: Vec<DVec3>,
    after: Vec<DVec3>,
    error: Option<spacewarp::NonFinite>,
    /// The cell kinds met so far, and the current one's index.
    kinds: Vec<CellKind>,
    kind: usize,
    report: Streamed,
    cell: usize,
}

impl Visit for Deform<'_> {
    fn nodes(&mut self, first: usize, points: &mut [DVec3]) -> ControlFlow<()> {
        match spacewarp::apply_checked(self.f, points) {
            Ok(moved) => {
                self.before.extend_from_slice(points);
                points.copy_from_slice(&moved);
                self.after.extend_from_slice(&moved);
                ControlFlow::Continue(())
            }
            Err(mut e) => {
                e.index += first;
                self.error = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    fn block(&mut self, kind: &CellKind) {
        self.kind = match self.kinds.iter().position(|k| k == kind) {
            Some(i) => i,
            None => {
                self.kinds.push(kind.clone());
                self.kinds.len() - 1
            }
        };
        self.report.cells.entry(kind.name.clone()).or_insert(0);
    }

    fn element(&mut self, nodes: &[usize]) {
        let (i, kind) = (self.cell, &self.kinds[self.kind]);
        self.report.before.add(i, kind.measure(nodes, &self.before));
        let inverted = self.report.after.inverted;
        self.report.after.add(i, kind.measure(nodes, &self.after));
        if inverted == 0 && self.report.after.inverted == 1 {
            self.report.first_inverted_kind = Some(kind.name.clone());
        }
        if let Some(n) = self.report.cells.get_mut(&kind.name) {
            *n += 1;
        }
        self.cell += 1;
    }
}

/// Deforms the volume mesh `input` by `f` into `output` as it streams (a
/// format of [`streams`]), certifying its cells before and after; `output`
/// is written, atomically, only if `accept` says yes to what was found.
/// `progress` gets the input bytes read so far, from time to time.
///
/// # Errors
/// A malformed input (naming the file and line or byte), an output that
/// cannot be written, or a point sent to a non-finite position; nothing is
/// written then.
pub fn deform_file(
    input: &Path,
    output: &Path,
    f: &dyn Deformation,
    accept: &mut dyn FnMut(&Streamed) -> bool,
    progress: &dyn Fn(u64),
) -> Result<Streamed, StreamError> {
    let read_error = |location, message: String| ReadError { path: input.to_path_buf(), location, message };
    let write_error = |m: String| WriteError { path: output.display().to_string(), message: m };
    if !streams(input) || VolumeFormat::from_path(output) != VolumeFormat::from_path(input) {
        return Err(write_error(format!(
            "streams Gmsh (.msh) to Gmsh and VTK legacy (.vtk) to VTK legacy; read {} whole with VolumeMesh",
            input.display()
        ))
        .into());
    }
    let file = std::fs::File::open(input).map_err(|e| read_error(Location::File, format!("cannot read: {e}")))?;
    let len = file.metadata().map_or(usize::MAX, |m| usize::try_from(m.len()).unwrap_or(usize::MAX));
    if len == 0 {
        return Err(read_error(Location::File, "the file is empty".into()).into());
    }
    let tmp = io::temp_beside(output)?;
    let mut out = BufWriter::with_capacity(1 << 20, tmp);
    let mut visit = Deform {
        f,
        before: Vec::new(),
        after: Vec::new(),
        error: None,
        kinds: vec![gmsh::kind_of(0)],
        kind: 0,
        report: Streamed {
            points: 0,
            cells: BTreeMap::new(),
            before: Summary::default(),
            after: Summary::default(),
            first_inverted_kind: None,
            written: false,
        },
        cell: 0,
    };
    let reader = BufReader::with_capacity(1 << 20, file);
    let mut told = |at: usize| progress(at as u64);
    let result = if VolumeFormat::from_path(input) == Some(VolumeFormat::Gmsh) {
        gmsh::pass(reader, len, Some(&mut out), &mut visit, &mut told)
    } else {
        legacy::pass(reader, len, Some(&mut out), &mut visit, &mut told)
    };
    let points = match result {
        Ok(n) => n,
        Err(Stop::Fault((location, message))) => return Err(read_error(location, message).into()),
        Err(Stop::Output(e)) => return Err(write_error(format!("cannot write: {e}")).into()),
        Err(Stop::Visitor) => {
            return Err(match visit.error {
                Some(e) => e.into(),
                None => write_error("the deformation stopped".into()).into(),
            })
        }
    };
    let mut report = visit.report;
    report.points = points;
    report.cells.retain(|_, n| *n > 0);
    if accept(&report) {
        out.flush().map_err(|e| write_error(format!("cannot write: {e}")))?;
        let tmp = out.into_inner().map_err(|e| write_error(format!("cannot write: {}", e.error())))?;
        io::persist(tmp, output)?;
        report.written = true;
    }
    Ok(report)
}
