//! VTK legacy unstructured grids (`.vtk`), ASCII and binary, read in one
//! forward pass: the reader behind streaming them ([`super::deform_file`])
//! and behind writing one back over the file it came from.
//!
//! A legacy file lists its points, then every cell's nodes (`CELLS`, in the
//! counted form of versions up to 5.0 or the `OFFSETS` and `CONNECTIVITY`
//! arrays of 5.1), then every cell's type (`CELL_TYPES`), then its point and
//! cell data. The points are handed to the [`Visit`] in blocks as they are
//! read, and written back with the coordinates it leaves; the connectivity is
//! held, compactly (a `u32` a node and a `u64` a cell), until the types
//! arrive, and then each cell is handed on. Everything after the types (the
//! data sections, whatever they hold) is copied byte for byte without being
//! read: [`super::VolumeMesh::read`] checks those sections through `vtkio`,
//! a stream carries them through unchanged.
//!
//! A binary file changes only in its coordinates' bytes. In an ASCII file the
//! points are written anew, a point a line, each number in its shortest exact
//! form (single precision for a `float` file, whose points are rounded to it);
//! every other byte is the file's. This module is hand-written because
//! `vtkio` parses and writes whole files only.

use super::forward::{Binary, Input, Stop, Visit};
use super::{vtk, CellKind};
use crate::io::Location;
use glam::DVec3;
use std::fmt::Write as _;
use std::io::{BufRead, Write};

/// Points handed to the visitor at a time.
const BLOCK: usize = 1 << 16;

/// The next token, upper-cased, for keywords.
fn keyword<R: BufRead>(input: &mut Input<'_, R>, what: &str) -> Result<String, Stop> {
    let t = input.token(what)?;
    Ok(input.text(t).to_ascii_uppercase())
}

/// A count in a section's header line, bounded by what the rest of the file
/// could hold at `each` bytes an entry.
fn count<R: BufRead>(input: &mut Input<'_, R>, what: &str, each: usize) -> Result<usize, Stop> {
    let n = input.int(what)?;
    input.count(n, what, each)
}

/// The end of a header line: nothing may follow on it (binary data starts
/// on the next byte).
fn end_of_header<R: BufRead>(input: &mut Input<'_, R>, header: &str) -> Result<(), Stop> {
    if input.more_on_line() {
        let t = input.token("the end of the line")?;
        let extra = input.text(t).to_string();
        return Err(input.fault(format!("unexpected `{extra}` after `{header}`")));
    }
    Ok(())
}

/// A non-negative integer of a data section, in the file's encoding
/// (binary: `int32`, or `vtktypeint64` where `wide`).
fn index<R: BufRead>(input: &mut Input<'_, R>, what: &str, wide: bool) -> Result<u64, Stop> {
    let v = match (input.binary.is_some(), wide) {
        (false, _) => input.int(what)?,
        (true, false) => input.bin_int(what)?,
        (true, true) => i64::try_from(input.bin_size(what)?).unwrap_or(-1),
    };
    u64::try_from(v).map_err(|_| input.fault(format!("{what} is negative: {v}")))
}

/// A coordinate, `f32` where `single`; not finite is a fault.
fn coordinate<R: BufRead>(input: &mut Input<'_, R>, single: bool) -> Result<f64, Stop> {
    let at = input.place();
    let v = match (input.binary.is_some(), single) {
        (true, true) => f64::from(f32::from_be_bytes(input.take::<4>("a point coordinate")?)),
        (true, false) => f64::from_be_bytes(input.take::<8>("a point coordinate")?),
        (false, true) => {
            let t = input.token("a point coordinate")?;
            let s = input.text(t);
            let v = s
                .parse::<f32>()
                .map_err(|_| input.fault(format!("expected a number for a point coordinate, found `{s}`")))?;
            f64::from(v)
        }
        (false, false) => {
            let t = input.token("a point coordinate")?;
            let s = input.text(t);
            s.parse::<f64>()
                .map_err(|_| input.fault(format!("expected a number for a point coordinate, found `{s}`")))?
        }
    };
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Stop::Fault((at, "a point coordinate is not finite".into())))
    }
}

/// `POINTS n type` and its data: handed to `visit` a block at a time and
/// written back with the coordinates it leaves. Returns the count.
fn points<R: BufRead>(input: &mut Input<'_, R>, visit: &mut dyn Visit) -> Result<usize, Stop> {
    let binary = input.binary.is_some();
    let n = count(input, "the number of points", if binary { 12 } else { 3 })?;
    let ty = keyword(input, "the points' data type")?;
    let single = match ty.as_str() {
        "FLOAT" => true,
        "DOUBLE" => false,
        other => {
            return Err(input.fault(format!(
                "points of type `{}`: spacewarp reads float or double points",
                other.to_ascii_lowercase()
            )))
        }
    };
    end_of_header(input, "POINTS n type")?;
    input.copy = false;
    let mut block = Vec::with_capacity(n.min(BLOCK));
    let mut text = String::new();
    let mut first = 0;
    while first < n {
        block.clear();
        for _ in first..n.min(first + BLOCK) {
            let p = [coordinate(input, single)?, coordinate(input, single)?, coordinate(input, single)?];
            block.push(DVec3::from_array(p));
        }
        if visit.nodes(first, &mut block).is_break() {
            return Err(Stop::Visitor);
        }
        first += block.len();
        if input.out.is_none() {
            continue;
        }
        for p in &block {
            if binary && single {
                for c in p.to_array() {
                    Input::<R>::emit(&mut input.out, &(c as f32).to_be_bytes())?;
                }
            } else if binary {
                for c in p.to_array() {
                    Input::<R>::emit(&mut input.out, &c.to_be_bytes())?;
                }
            } else if single {
                let _ = writeln!(text, "{:?} {:?} {:?}", p.x as f32, p.y as f32, p.z as f32);
            } else {
                let _ = writeln!(text, "{:?} {:?} {:?}", p.x, p.y, p.z);
            }
        }
        Input::<R>::emit(&mut input.out, text.as_bytes())?;
        text.clear();
    }
    // The rest of the last coordinates' line, if it holds more than its end.
    if !binary && input.more_on_line() {
        let rest = input.line[input.cur..].to_vec();
        Input::<R>::emit(&mut input.out, &rest)?;
    }
    input.cur = input.line.len();
    input.copy = true;
    Ok(n)
}

/// A `METADATA` block: its lines copied up to an empty one (or the end).
fn metadata<R: BufRead>(input: &mut Input<'_, R>) -> Result<(), Stop> {
    input.cur = input.line.len();
    while input.pull()? {
        if input.line.trim_ascii().is_empty() {
            input.cur = input.line.len();
            return Ok(());
        }
    }
    Ok(())
}

/// The cells' nodes, held until their types come: cell `i`'s nodes are
/// `nodes[ends[i - 1]..ends[i]]` (from 0 for the first).
#[derive(Default)]
struct Connectivity {
    ends: Vec<u64>,
    nodes: Vec<u32>,
}

/// A node of cell `cell`, checked against the points.
fn node<R: BufRead>(input: &mut Input<'_, R>, cell: usize, points: usize, wide: bool) -> Result<u32, Stop> {
    let v = index(input, "a cell's node", wide)?;
    if v >= points as u64 {
        return Err(input.fault(format!("cell {cell} (counted from 0) names point {v}, past the {points} points")));
    }
    u32::try_from(v).map_err(|_| input.fault("more than 2³² points: spacewarp streams fewer".to_string()))
}

/// `CELLS n size` and its data, either form.
fn cells<R: BufRead>(input: &mut Input<'_, R>, points: usize) -> Result<Connectivity, Stop> {
    let binary = input.binary.is_some();
    let n = count(input, "the number of cells", if binary { 4 } else { 1 })?;
    let size = count(input, "the size of the cell list", if binary { 4 } else { 1 })?;
    end_of_header(input, "CELLS n size")?;
    let mut c = Connectivity::default();
    // VTK 5.1's form begins with `OFFSETS`; the counted form with a number
    // (in binary, a big-endian int32 whose first byte is 0 for any cell of
    // fewer than 2²⁴ nodes).
    // VTK 5.1's form begins with `OFFSETS`; the counted form with a number
    // (in binary, a big-endian int32 whose first byte is 0 for any cell of
    // fewer than 2²⁴ nodes). In ASCII the first word is read here, and is
    // either the keyword or the first cell's node count.
    let (modern, pending) = if n == 0 {
        (false, None)
    } else if binary {
        let next =
            input.r.fill_buf().map_err(|e| Stop::Fault((Location::Byte(input.at), format!("cannot read: {e}"))))?;
        (next.first().is_some_and(|b| b.is_ascii_alphabetic() || b.is_ascii_whitespace()), None)
    } else {
        let word = keyword(input, "the cell list")?;
        (word == "OFFSETS", Some(word))
    };
    if modern {
        for (tag, len) in [("OFFSETS", n), ("CONNECTIVITY", size)] {
            let word = match (&pending, tag) {
                (Some(w), "OFFSETS") => w.clone(),
                _ => keyword(input, tag)?,
            };
            if word != tag {
                return Err(input.fault(format!("expected `{tag} vtktypeint64`, found `{word}`")));
            }
            let ty = keyword(input, "the array's type")?;
            if ty != "VTKTYPEINT64" {
                return Err(input.fault(format!("{tag} of type `{ty}`: expected vtktypeint64")));
            }
            end_of_header(input, tag)?;
            if tag == "OFFSETS" {
                // VTK writes a leading 0 and an end per cell; `vtkio` writes
                // the ends alone. A first offset of 0 is taken as VTK's.
                let first = index(input, "an offset", true)?;
                let cells = if first == 0 { n - 1 } else { n };
                c.ends.reserve(cells);
                if first != 0 {
                    c.ends.push(first);
                }
                let mut last = first;
                if last > size as u64 {
                    return Err(input.fault(format!("cell 0's offset {last} is past the {size} nodes")));
                }
                for i in c.ends.len()..cells {
                    let end = index(input, "an offset", true)?;
                    if end < last || end > size as u64 {
                        return Err(
                            input.fault(format!("cell {i}'s offset {end} is out of order or past the {size} nodes"))
                        );
                    }
                    c.ends.push(end);
                    last = end;
                }
                if last != size as u64 {
                    return Err(
                        input.fault(format!("the offsets end at {last}, not at the {size} nodes of CONNECTIVITY"))
                    );
                }
            } else {
                c.nodes.reserve(len);
                let mut cell = 0;
                for k in 0..len {
                    while c.ends.get(cell).is_some_and(|&e| e as usize <= k) {
                        cell += 1;
                    }
                    c.nodes.push(node(input, cell, points, true)?);
                }
            }
        }
    } else {
        c.ends.reserve(n);
        c.nodes.reserve(size.saturating_sub(n));
        let mut read = 0usize;
        for i in 0..n {
            let m = match (i, &pending) {
                (0, Some(w)) => {
                    w.parse::<usize>().map_err(|_| input.fault(format!("expected a cell's node count, found `{w}`")))?
                }
                _ => index(input, "a cell's node count", false)? as usize,
            };
            read += 1 + m;
            if read > size {
                return Err(input.fault(format!("cell {i} runs past the {size} numbers of the cell list")));
            }
            for _ in 0..m {
                c.nodes.push(node(input, i, points, false)?);
            }
            c.ends.push(c.nodes.len() as u64);
        }
        if read != size {
            return Err(input.fault(format!("the cell list holds {read} numbers, not the {size} its header says")));
        }
    }
    Ok(c)
}

/// `CELL_TYPES n` and its data: each cell handed to `visit` with its type.
fn cell_types<R: BufRead>(input: &mut Input<'_, R>, c: &Connectivity, visit: &mut dyn Visit) -> Result<(), Stop> {
    let n = count(input, "the number of cell types", if input.binary.is_some() { 4 } else { 1 })?;
    if n != c.ends.len() {
        return Err(input.fault(format!("{n} cell types for {} cells", c.ends.len())));
    }
    end_of_header(input, "CELL_TYPES n")?;
    let mut kinds: Vec<Option<CellKind>> = vec![None; 256];
    let (mut last, mut start, mut ids) = (None, 0usize, Vec::new());
    for (i, &end) in c.ends.iter().enumerate() {
        let t = index(input, "a cell type", false)?;
        let ty = u8::try_from(t).ok().and_then(|t| vtk::ALL.iter().copied().find(|&k| k as u8 == t));
        let Some(ty) = ty else {
            return Err(input.fault(format!("cell {i} (counted from 0) has type {t}, not a VTK cell type")));
        };
        if last != Some(ty as u8) {
            let kind = kinds[ty as usize].get_or_insert_with(|| vtk::kind(ty));
            visit.block(kind);
            last = Some(ty as u8);
        }
        ids.clear();
        ids.extend(c.nodes[start..end as usize].iter().map(|&v| v as usize));
        visit.element(&ids);
        start = end as usize;
    }
    Ok(())
}

/// Reads a VTK legacy unstructured grid through once: points and cells to
/// `visit`, every byte to `out` (if any) but the points' coordinates, which
/// are the ones the visitor leaves. `len` is the input's size; `progress` is
/// told the bytes read from time to time. Returns the number of points.
pub(crate) fn pass<'o, R: BufRead>(
    r: R,
    len: usize,
    out: Option<&'o mut dyn Write>,
    visit: &mut dyn Visit,
    progress: &'o mut dyn FnMut(usize),
) -> Result<usize, Stop> {
    let mut input = Input::new(r, len, out, progress, "the header", None);
    // The three header lines: version, title, encoding.
    loop {
        if !input.pull()? {
            return Err(Stop::Fault((Location::File, "the file is empty".into())));
        }
        if !input.line.trim_ascii().is_empty() {
            break;
        }
    }
    let first = String::from_utf8_lossy(input.line.trim_ascii()).to_ascii_lowercase();
    let words: Vec<&str> = first.split_whitespace().collect();
    if !matches!(words[..], ["#", "vtk", "datafile", "version", _]) {
        return Err(input.fault("a VTK legacy file begins with `# vtk DataFile Version x.y`"));
    }
    if !input.pull()? {
        return Err(input.fault("the file ends after its first line (a title line follows it)"));
    }
    if !input.pull()? {
        return Err(input.fault("the file ends after its title (ASCII or BINARY follows it)"));
    }
    match input.line.trim_ascii().to_ascii_uppercase().as_slice() {
        b"ASCII" => {}
        b"BINARY" => input.binary = Some(Binary { big_endian: true, size_t: 8 }),
        other => {
            let found = String::from_utf8_lossy(other).into_owned();
            return Err(input.fault(format!("the third line says `{found}`: expected ASCII or BINARY")));
        }
    }
    input.cur = input.line.len();
    let word = keyword(&mut input, "DATASET")?;
    let set = keyword(&mut input, "the data set's type")?;
    if word != "DATASET" || set != "UNSTRUCTURED_GRID" {
        return Err(input.fault(format!(
            "found `{word} {set}`: spacewarp reads VTK unstructured grids (DATASET UNSTRUCTURED_GRID)"
        )));
    }
    let word = keyword(&mut input, "POINTS")?;
    if word != "POINTS" {
        return Err(input.fault(format!("expected POINTS, found `{word}`")));
    }
    let n = points(&mut input, visit)?;
    let mut word = keyword(&mut input, "CELLS")?;
    if word == "METADATA" {
        metadata(&mut input)?;
        word = keyword(&mut input, "CELLS")?;
    }
    if word != "CELLS" {
        return Err(input.fault(format!("expected CELLS after the points, found `{word}`")));
    }
    let c = cells(&mut input, n)?;
    let word = keyword(&mut input, "CELL_TYPES")?;
    if word != "CELL_TYPES" {
        return Err(input.fault(format!("expected CELL_TYPES after the cells, found `{word}`")));
    }
    cell_types(&mut input, &c, visit)?;
    if input.out.is_some() {
        input.copy_rest()?;
    }
    (input.progress)(input.at);
    Ok(n)
}
