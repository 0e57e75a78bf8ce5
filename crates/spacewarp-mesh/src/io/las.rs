//! LAS and LAZ point clouds (ASPRS LAS 1.0–1.4), read and written by the
//! `las` crate (LAZ through its `laz` feature, which is pure Rust).
//!
//! X, Y and Z are stored as 32-bit integers with the header's scale and
//! offset per axis: a coordinate is `scale · X + offset`, and a written
//! coordinate is rounded to the nearest step (`las::Transform`). Every point
//! record format (0–10) starts with X, Y and Z, so [`crate::stream`] rewrites
//! those 12 bytes of each record and keeps the rest (intensity, return
//! numbers, classification, scan angle, GPS time, colour, NIR, wave packets,
//! extra bytes) byte for byte.

use super::{Fault, Location};
use crate::Mesh;
use glam::DVec3;
use std::io::{Read, Seek, SeekFrom};

/// Points read at a time.
const CHUNK: u64 = 1 << 16;

/// Bytes of point records read at a time at most (a record can claim 65 535
/// bytes).
const CHUNK_BYTES: usize = 8 << 20;

/// The scale and offset of each axis, as the header gives them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Quantum([las::Transform; 3]);

impl Quantum {
    pub(crate) fn of(header: &las::Header) -> Self {
        let t = header.transforms();
        Self([t.x, t.y, t.z])
    }

    /// The position stored in a point record.
    pub(crate) fn decode(&self, record: &[u8]) -> DVec3 {
        let axis = |k: usize| {
            let b = [record[4 * k], record[4 * k + 1], record[4 * k + 2], record[4 * k + 3]];
            self.0[k].direct(i32::from_le_bytes(b))
        };
        DVec3::new(axis(0), axis(1), axis(2))
    }

    /// Stores `p` in a point record, rounded to the file's steps.
    ///
    /// # Errors
    /// A coordinate that the scale and offset cannot store in 32 bits.
    pub(crate) fn encode(&self, p: DVec3, record: &mut [u8]) -> Result<(), String> {
        for (k, v) in p.to_array().into_iter().enumerate() {
            let t = self.0[k];
            let n = t.inverse(v).map_err(|_| {
                format!(
                    "{} = {v} cannot be stored with the file's scale {} and offset {} (a 32-bit integer)",
                    ["x", "y", "z"][k],
                    t.scale,
                    t.offset
                )
            })?;
            record[4 * k..4 * k + 4].copy_from_slice(&n.to_le_bytes());
        }
        Ok(())
    }
}

/// A LAS or LAZ reader over any source, with its point count.
pub(crate) struct Points {
    reader: las::Reader,
    quantum: Quantum,
    data: las::PointData,
    /// Points read so far.
    pub read: u64,
    /// Points the header declares.
    pub count: u64,
}

impl Points {
    pub(crate) fn new<R: Read + Seek + Send + Sync + 'static>(mut source: R) -> Result<Self, Fault> {
        check_chunk_table(&mut source)?;
        let reader = las::Reader::new(source).map_err(|e| Fault::file(format!("not a readable LAS file: {e}")))?;
        let header = reader.header();
        let quantum = Quantum::of(header);
        if let Some(bad) = bad_transforms(header.transforms()) {
            return Err(Fault::file(bad));
        }
        let count = header.number_of_points();
        let data = las::PointDataBuilder::new().for_header(header).build();
        Ok(Self { reader, quantum, data, read: 0, count })
    }

    pub(crate) fn header(&self) -> &las::Header {
        self.reader.header()
    }

    pub(crate) fn quantum(&self) -> Quantum {
        self.quantum
    }

    /// The bytes of one point record.
    pub(crate) fn record_len(&self) -> usize {
        self.data.record_len()
    }

    /// Reads up to `max` more points: their records, appended to `raw`, and
    /// their positions, appended to `positions`. Returns how many were read:
    /// 0 at the end.
    pub(crate) fn next(&mut self, max: u64, raw: &mut Vec<u8>, positions: &mut Vec<DVec3>) -> Result<u64, Fault> {
        // At most CHUNK_BYTES of records at a time, whatever the header claims
        // a record's length and the count to be.
        let per_chunk = (CHUNK_BYTES / self.data.record_len().max(1)).max(1) as u64;
        let want = max.min(per_chunk).min(self.count - self.read);
        if want == 0 {
            return Ok(0);
        }
        let n = self.reader.fill_points(want, &mut self.data).map_err(|e| self.fault(format!("{e}")))?;
        if n == 0 {
            return Err(self
                .fault(format!("the file ends after {} of the {} points its header declares", self.read, self.count)));
        }
        let len = self.data.record_len();
        let bytes = self.data.raw_bytes();
        for (k, rec) in bytes.chunks_exact(len).enumerate() {
            let p = self.quantum.decode(rec);
            if !p.is_finite() {
                return Err(self.fault(format!("point {} is not finite: {p}", self.read + k as u64)));
            }
            positions.push(p);
        }
        raw.extend_from_slice(bytes);
        self.read += n;
        Ok(n)
    }

    fn fault(&self, message: String) -> Fault {
        Fault { location: Location::File, message: format!("at point {}: {message}", self.read) }
    }
}

/// Refuses a LAZ file whose chunk table claims more chunks than the file has
/// bytes: the `laz` crate allocates the table by the count it reads (a
/// 492-byte file asked for 21 GB; found by fuzzing). Anything else is left
/// to the readers.
fn check_chunk_table<R: Read + Seek>(source: &mut R) -> Result<(), Fault> {
    fn read<R: Read + Seek, const N: usize>(source: &mut R, at: SeekFrom) -> Option<[u8; N]> {
        let mut b = [0u8; N];
        source.seek(at).ok()?;
        source.read_exact(&mut b).ok()?;
        Some(b)
    }
    let claimed = (|| {
        let len = source.seek(SeekFrom::End(0)).ok()?;
        // The point format's two high bits mark compression (LAS 1.0–1.4, byte 104).
        let [format] = read::<R, 1>(source, SeekFrom::Start(104))?;
        if format & 0xC0 == 0 {
            return None;
        }
        let data = u64::from(u32::from_le_bytes(read::<R, 4>(source, SeekFrom::Start(96))?));
        let mut table = i64::from_le_bytes(read::<R, 8>(source, SeekFrom::Start(data))?);
        if table == -1 {
            // Written at the end of the file when the writer could not seek back.
            table = i64::from_le_bytes(read::<R, 8>(source, SeekFrom::End(-8))?);
        }
        let table = u64::try_from(table).ok()?;
        let count = u32::from_le_bytes(read::<R, 4>(source, SeekFrom::Start(table.checked_add(4)?))?);
        (u64::from(count) > len).then_some((count, len))
    })();
    source.seek(SeekFrom::Start(0)).map_err(|e| Fault::file(format!("cannot read: {e}")))?;
    match claimed {
        Some((count, len)) => {
            Err(Fault::file(format!("the LAZ chunk table claims {count} chunks in a file of {len} bytes")))
        }
        None => Ok(()),
    }
}

/// What is wrong with the header's scales and offsets, if anything: a zero
/// or non-finite scale cannot store a coordinate.
fn bad_transforms(t: &las::Vector<las::Transform>) -> Option<String> {
    [("x", t.x), ("y", t.y), ("z", t.z)].into_iter().find_map(|(axis, t)| {
        (!(t.scale.is_finite() && t.scale != 0.0 && t.offset.is_finite()))
            .then(|| format!("the header's {axis} scale {} and offset {} cannot store coordinates", t.scale, t.offset))
    })
}

/// Reads a whole LAS or LAZ file into a point set.
pub(crate) fn read(bytes: &[u8]) -> Result<Mesh, Fault> {
    let mut points = Points::new(std::io::Cursor::new(bytes.to_vec()))?;
    let mut positions = Vec::new();
    let mut raw = Vec::new();
    while points.next(CHUNK, &mut raw, &mut positions)? > 0 {
        raw.clear();
    }
    if positions.is_empty() {
        return Err(Fault::file("no point in the file"));
    }
    Mesh::points(positions).map_err(|e| Fault::file(e.to_string()))
}
