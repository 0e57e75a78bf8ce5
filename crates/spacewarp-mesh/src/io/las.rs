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
        check_claims(&mut source)?;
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
        // The laz crate can still panic on a file the checks let through
        // (an index into its chunk table, found by fuzzing): an error here.
        let (reader, data) = (&mut self.reader, &mut self.data);
        let filled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| reader.fill_points(want, data)))
            .map_err(|_| self.fault("the LAZ decoder failed on this file".into()))?;
        let n = filled.map_err(|e| self.fault(format!("{e}")))?;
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

/// Refuses a LAS or LAZ file whose claims the `las` and `laz` crates would
/// follow before checking them (each found by fuzzing, its input kept as a
/// regression in `fuzz/corpus/las/`): see [`evlr_claim`] and [`laz_claims`].
/// Anything else is left to the readers.
fn check_claims<R: Read + Seek>(source: &mut R) -> Result<(), Fault> {
    let claim = evlr_claim(source).or_else(|| laz_claims(source));
    source.seek(SeekFrom::Start(0)).map_err(|e| Fault::file(format!("cannot read: {e}")))?;
    claim.map_or(Ok(()), |c| Err(Fault::file(c)))
}

/// What the first extended VLR of a LAS 1.4 file claims that cannot hold:
/// a record longer than the bytes after its 60-byte header (the `las` crate
/// allocates the record by the 64-bit length it reads: a 381-byte file asked
/// for 155 TB). The crate reads only the first extended VLR, at the offset
/// the header gives (bytes 235–242; their count at 243–246).
fn evlr_claim<R: Read + Seek>(source: &mut R) -> Option<String> {
    let len = source.seek(SeekFrom::End(0)).ok()?;
    let mut header = [0u8; 247];
    source.seek(SeekFrom::Start(0)).ok()?;
    source.read_exact(&mut header).ok()?;
    if &header[..4] != b"LASF" || header[24] != 1 || header[25] < 4 {
        return None;
    }
    let start = u64::from_le_bytes(header[235..243].try_into().ok()?);
    let count = u32::from_le_bytes(header[243..247].try_into().ok()?);
    if count == 0 {
        return None;
    }
    let mut evlr = [0u8; 60];
    source.seek(SeekFrom::Start(start)).ok()?;
    source.read_exact(&mut evlr).ok()?;
    let claimed = u64::from_le_bytes(evlr[20..28].try_into().ok()?);
    let room = len.saturating_sub(start + 60);
    (claimed > room).then(|| {
        format!("the extended VLR at byte {start} claims {claimed} bytes where the file has {room} after its header")
    })
}

/// What a compressed LAS file claims that cannot hold, if anything, in one
/// pass over its header:
///
/// * a LASzip VLR (user `laszip encoded`, record 22204) whose item list is
///   empty (the crate panics building a decompressor with no item) or
///   longer than the VLR holds (34 bytes, then 6 per item), an item whose
///   size is not its type's, or items that do not add up to the header's
///   point record length;
/// * a chunk table past the end of the file, or an empty one for chunks of
///   variable size;
/// * a chunk table that claims more chunks than the file has bytes (the
///   crate allocates the table by the count it reads: a 492-byte file asked
///   for 21 GB);
/// * for LAS 1.4's layered compression, a chunk whose point count exceeds
///   what the header leaves, or whose layers claim more bytes than the file
///   has (after the chunk's first point, a point count and one byte count per
///   layer: 9 for the base point, 1 for RGB, 2 for RGB and NIR, 1 for wave
///   packets, one per extra byte; the crate allocates each layer by the size
///   it reads: 641-byte files cost 1.8 GB, 1 GB, and 3 GB in their second
///   chunk, before being refused). The chunks are walked one after the other
///   from the start of the points (the decoder reads them so), until the
///   header's count.
///
/// `None` also where the header cannot be read: the readers say what is
/// wrong then.
fn laz_claims<R: Read + Seek>(source: &mut R) -> Option<String> {
    fn read<R: Read + Seek, const N: usize>(source: &mut R, at: SeekFrom) -> Option<[u8; N]> {
        let mut b = [0u8; N];
        source.seek(at).ok()?;
        source.read_exact(&mut b).ok()?;
        Some(b)
    }
    let len = source.seek(SeekFrom::End(0)).ok()?;
    let mut header = [0u8; 255];
    source.seek(SeekFrom::Start(0)).ok()?;
    let got = source.read(&mut header).ok()?;
    // The point format's two high bits mark compression (LAS 1.0–1.4, byte 104).
    if got < 227 || header[104] & 0xC0 == 0 {
        return None;
    }
    let u16_at = |b: &[u8], i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    let u32_at = |b: &[u8], i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let data = u64::from(u32_at(&header, 96));
    let legacy = u64::from(u32_at(&header, 107));
    // The count the las crate reads: the legacy one, or LAS 1.4's 64-bit one where that is 0.
    let points = if legacy == 0 && header[25] >= 4 && got >= 255 {
        u64::from_le_bytes(header[247..255].try_into().ok()?)
    } else {
        legacy
    };
    // The LASzip VLR's items: (type, size, version).
    let mut at = u64::from(u16_at(&header, 94));
    let mut items = None;
    let mut variable_chunks = false;
    for _ in 0..u32_at(&header, 100) {
        let Some(vlr) = read::<R, 54>(source, SeekFrom::Start(at)) else { break };
        let data_len = usize::from(u16_at(&vlr, 20));
        let user = vlr[2..18].split(|&b| b == 0).next().unwrap_or_default();
        if user == b"laszip encoded" && u16_at(&vlr, 18) == 22204 {
            let mut body = vec![0u8; data_len];
            if source.read_exact(&mut body).is_err() {
                break;
            }
            let n = if data_len >= 34 { usize::from(u16_at(&body, 32)) } else { 0 };
            if n == 0 || 34 + 6 * n > data_len {
                return Some(format!(
                    "the LASzip VLR lists {n} compressed items in {data_len} bytes (it needs 34 + 6 per item, at least one)"
                ));
            }
            let list: Vec<(u16, u16, u16)> = (0..n)
                .map(|k| (u16_at(&body, 34 + 6 * k), u16_at(&body, 36 + 6 * k), u16_at(&body, 38 + 6 * k)))
                .collect();
            // Each item's size is its type's (but the extra bytes'), and
            // together they make the header's point record: else the crate
            // decodes records of the items' size into buffers of the header's
            // (a GPS time of 26 887 bytes decoded nothing, forever, in
            // batches of 3 points).
            let fixed = |t: u16| match t {
                6 => Some(20),
                7 => Some(8),
                8 | 11 => Some(6),
                9 | 13 => Some(29),
                10 => Some(30),
                12 => Some(8),
                _ => None,
            };
            if let Some(&(t, size, _)) = list.iter().find(|&&(t, size, _)| fixed(t).is_some_and(|f| f != size)) {
                return Some(format!(
                    "the LASzip VLR gives its item of type {t} {size} bytes (that type has {})",
                    fixed(t).unwrap_or(0)
                ));
            }
            let total: u64 = list.iter().map(|&(_, size, _)| u64::from(size)).sum();
            let record = u64::from(u16_at(&header, 105));
            if total != record {
                return Some(format!(
                    "the LASzip VLR's items make {total}-byte points where the header's point records are {record} bytes"
                ));
            }
            items = Some(list);
            variable_chunks = data_len >= 16 && matches!(u32_at(&body, 12), 0 | u32::MAX);
            break;
        }
        at = match at.checked_add(54 + data_len as u64) {
            Some(a) if a < len => a,
            _ => break,
        };
    }
    // The chunk table: its offset starts the point data (one not past that
    // offset, -1 say: written in the file's last 8 bytes instead; none there
    // either: no table).
    let mut table = i64::from_le_bytes(read::<R, 8>(source, SeekFrom::Start(data))?);
    if table <= data as i64 {
        table = i64::from_le_bytes(read::<R, 8>(source, SeekFrom::End(-8))?);
    }
    if table > data as i64 && table as u64 > len.saturating_sub(8) {
        // Where a table cannot be read, the crate goes on decoding from
        // wherever its failed read left the source, which differs between a
        // file and a buffer (found by fuzzing): refused in both.
        return Some(format!(
            "the LAZ chunk table is at byte {table}, past the end of the file's {len} bytes (a truncated file?)"
        ));
    }
    if let Some(count) = u64::try_from(table)
        .ok()
        .and_then(|t| t.checked_add(4))
        .and_then(|t| read::<R, 4>(source, SeekFrom::Start(t)))
        .map(u32::from_le_bytes)
    {
        if u64::from(count) > len {
            return Some(format!("the LAZ chunk table claims {count} chunks in a file of {len} bytes"));
        }
        if count == 0 && variable_chunks {
            // The crate indexes the table by chunk (a panic, found by
            // fuzzing); a chunk size of 0 or 2³² − 1 means variable.
            return Some("the LAZ chunks are of variable size, and the chunk table lists none".into());
        }
    }
    // Layered compression only (item version 3, types 10 to 14).
    let items = items?;
    if !items.iter().all(|&(t, _, v)| v >= 3 && (10..=14).contains(&t)) {
        return None;
    }
    let layers: u64 = items
        .iter()
        .map(|&(t, size, _)| match t {
            10 => 9,
            12 => 2,
            14 => u64::from(size),
            _ => 1,
        })
        .sum();
    // After the chunk table's offset, chunk after chunk: the first point raw
    // (its items' sizes, which a hostile header's record length need not
    // match), the point count, the layer sizes, the layers.
    let raw_point: u64 = items.iter().map(|&(_, size, _)| u64::from(size)).sum();
    let mut at = data.checked_add(8)?;
    let mut seen = 0u64;
    let mut chunk = 0u64;
    while seen < points {
        let start = at.checked_add(raw_point)?;
        let count = u64::from(u32::from_le_bytes(read::<R, 4>(source, SeekFrom::Start(start))?));
        if count > points - seen {
            return Some(format!(
                "LAZ chunk {chunk} claims {count} points where the header declares {points}, {seen} of them before it"
            ));
        }
        if count == 0 {
            return Some(format!("LAZ chunk {chunk} claims no point"));
        }
        let mut bytes = 0u64;
        for layer in 0..layers {
            let size = u64::from(u32::from_le_bytes(read::<R, 4>(source, SeekFrom::Current(0))?));
            if size > len {
                return Some(format!(
                    "LAZ chunk {chunk} claims {size} bytes for its layer {layer} in a file of {len} bytes"
                ));
            }
            bytes += size;
        }
        at = start + 4 + 4 * layers + bytes;
        if at > len {
            return Some(format!("LAZ chunk {chunk}'s layers end at byte {at}, past the file's {len} bytes"));
        }
        seen += count;
        chunk += 1;
    }
    None
}

/// What is wrong with the header's scales and offsets, if anything: a zero
/// or non-finite scale cannot store a coordinate.
fn bad_transforms(t: &las::Vector<las::Transform>) -> Option<String> {
    [("x", t.x), ("y", t.y), ("z", t.z)].into_iter().find_map(|(axis, t)| {
        (!(t.scale.is_finite() && t.scale != 0.0 && t.offset.is_finite()))
            .then(|| format!("the header's {axis} scale {} and offset {} cannot store coordinates", t.scale, t.offset))
    })
}

/// The stack that LAZ decoding runs on: the `laz` crate's GPS time decoder
/// (LASzip item 7, version 2) calls itself once per switch of time sequence,
/// and garbage decodes as a long chain of switches (a 641-byte file found by
/// fuzzing overflowed the main thread's 8 MB; on this stack it ends, with an
/// error, in 20 ms). Only the pages it touches are allocated.
const DECODER_STACK: usize = 256 << 20;

/// Runs `f` on a thread with [`DECODER_STACK`] of stack; a panic in it goes
/// on in the caller.
///
/// # Errors
/// No thread can be made.
pub(crate) fn on_a_deep_stack<T: Send>(f: impl FnOnce() -> T + Send) -> Result<T, String> {
    std::thread::scope(|s| {
        let thread = std::thread::Builder::new()
            .name("las".into())
            .stack_size(DECODER_STACK)
            .spawn_scoped(s, f)
            .map_err(|e| format!("cannot start the thread that decodes: {e}"))?;
        Ok(thread.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
    })
}

/// Reads a whole LAS or LAZ file into a point set (on a deep stack).
pub(crate) fn read(bytes: &[u8]) -> Result<Mesh, Fault> {
    on_a_deep_stack(|| read_here(bytes)).map_err(Fault::file)?
}

fn read_here(bytes: &[u8]) -> Result<Mesh, Fault> {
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
