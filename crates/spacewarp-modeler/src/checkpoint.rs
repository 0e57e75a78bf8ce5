//! Checkpoints: the mesh after a session's last gesture, written beside the
//! session file when it is saved (`SESSION.toml` → `SESSION.toml.checkpoint`),
//! so that reopening the session reads one file instead of replaying every
//! gesture. Replaying stays the proof: `spacewarp apply` never reads a
//! checkpoint, and the modeler replays when the checkpoint is missing, is not
//! a checkpoint, or stands for other gestures.
//!
//! A checkpoint stands for a key: a hash of the session's recipe as parsed
//! and written again (its `[start]`, `[adaptive]` and every entry), of the
//! start mesh file's bytes when the start is a file, and of this program's
//! version (a later version may replay the gestures differently). Any change
//! to these gives another key, and the checkpoint is passed over.
//!
//! The file, little-endian: the 8 bytes `SPWCKPT1`; the key (u64); the
//! number of vertices and of faces (u64 each); the start mesh's volume
//! (f64); then the positions and the normals (three f64 a vertex each) and
//! the faces (three u32 each). It is written atomically. The format is ours
//! (nothing standard keeps f64 normals beside the positions and a key, and it
//! reads at the disk's speed).

use spacewarp::recipe::{Recipe, StartSpec};
use spacewarp_mesh::measure::Fnv1a;
use spacewarp_mesh::Mesh;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"SPWCKPT1";
const HEADER: usize = 8 + 8 + 8 + 8 + 8;

/// Where the checkpoint of the session file `session` lies.
#[must_use]
pub fn path_for(session: &Path) -> PathBuf {
    let mut name = session.file_name().unwrap_or_default().to_os_string();
    name.push(".checkpoint");
    session.with_file_name(name)
}

/// The key of a session's recipe, whose files are read relative to `dir`.
///
/// # Errors
/// The recipe cannot be written as text (a bug), or its start file cannot be read (named).
pub fn key(recipe: &Recipe, dir: &Path) -> Result<u64, String> {
    let mut h = Fnv1a::default();
    h.eat(env!("CARGO_PKG_VERSION").as_bytes());
    h.eat(&[0]);
    h.eat(recipe.to_toml().map_err(|e| e.to_string())?.as_bytes());
    if let Some(StartSpec::File(f)) = &recipe.start {
        let path = dir.join(f);
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        h.eat(&[0]);
        h.eat(&bytes);
    }
    Ok(h.finish())
}

/// The checkpoint's bytes.
#[must_use]
pub fn to_bytes(key: u64, start_volume: f64, mesh: &Mesh) -> Vec<u8> {
    let (n, f) = (mesh.vertex_count(), mesh.faces().len());
    let mut out = Vec::with_capacity(HEADER + 48 * n + 12 * f);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&key.to_le_bytes());
    out.extend_from_slice(&(n as u64).to_le_bytes());
    out.extend_from_slice(&(f as u64).to_le_bytes());
    out.extend_from_slice(&start_volume.to_le_bytes());
    for p in mesh.positions() {
        for c in p.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    let normals = mesh.normals();
    for i in 0..n {
        let v = normals.and_then(|v| v.get(i)).copied().unwrap_or(glam::DVec3::ZERO);
        for c in v.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in mesh.faces() {
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}

/// Writes a checkpoint, atomically.
///
/// # Errors
/// The file cannot be written (named).
pub fn write(path: &Path, key: u64, start_volume: f64, mesh: &Mesh) -> Result<(), String> {
    spacewarp_mesh::io::write_atomic(path, &to_bytes(key, start_volume, mesh)).map_err(|e| e.to_string())
}

/// A checkpoint read: the mesh after the last gesture and the start mesh's volume.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// The mesh, with its normals.
    pub mesh: Mesh,
    /// The start mesh's volume.
    pub start_volume: f64,
}

/// Reads the checkpoint in `bytes` (`name` names it in errors) if it
/// stands for `key`: `Ok(None)` when it stands for another.
///
/// # Errors
/// Not a checkpoint, or a malformed one (named, with what is wrong).
pub fn from_bytes(bytes: &[u8], name: &str, key: u64) -> Result<Option<Checkpoint>, String> {
    let bad = |what: &str| format!("{name}: not a spacewarp checkpoint: {what}");
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err(bad("it does not begin with SPWCKPT1"));
    }
    let word = |i: usize| {
        let mut w = [0u8; 8];
        w.copy_from_slice(&bytes[i..i + 8]);
        w
    };
    if u64::from_le_bytes(word(8)) != key {
        return Ok(None);
    }
    let (n, f) = (u64::from_le_bytes(word(16)), u64::from_le_bytes(word(24)));
    let start_volume = f64::from_le_bytes(word(32));
    let expected = u128::from(n) * 48 + u128::from(f) * 12 + HEADER as u128;
    if expected != bytes.len() as u128 {
        return Err(bad(&format!("{n} vertices and {f} faces take {expected} bytes, the file has {}", bytes.len())));
    }
    let (n, f) = (n as usize, f as usize);
    let real = |i: usize| f64::from_le_bytes(word(i));
    let vec3 = |at: usize| glam::DVec3::new(real(at), real(at + 8), real(at + 16));
    let positions: Vec<glam::DVec3> = (0..n).map(|i| vec3(HEADER + 24 * i)).collect();
    let normals: Vec<glam::DVec3> = (0..n).map(|i| vec3(HEADER + 24 * n + 24 * i)).collect();
    let at = HEADER + 48 * n;
    let index = |i: usize| {
        let mut w = [0u8; 4];
        w.copy_from_slice(&bytes[i..i + 4]);
        u32::from_le_bytes(w)
    };
    let faces: Vec<[u32; 3]> = (0..f).map(|i| [0, 1, 2].map(|k| index(at + 12 * i + 4 * k))).collect();
    let mesh = Mesh::new(positions, faces).and_then(|m| m.with_normals(normals)).map_err(|e| bad(&e.to_string()))?;
    Ok(Some(Checkpoint { mesh, start_volume }))
}

/// Reads the checkpoint at `path` if there is one and it stands for `key`.
///
/// # Errors
/// The file exists but cannot be read, or is malformed (named).
pub fn read(path: &Path, key: u64) -> Result<Option<Checkpoint>, String> {
    match std::fs::read(path) {
        Ok(bytes) => from_bytes(&bytes, &path.display().to_string(), key),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_checkpoint_reads_back_bit_for_bit_and_only_for_its_key() {
        let mut mesh = spacewarp_mesh::primitives::icosphere(1.0, 2);
        mesh.recompute_normals();
        let bytes = to_bytes(7, 4.1, &mesh);
        let back = from_bytes(&bytes, "c", 7).unwrap().unwrap();
        assert_eq!(back.mesh.positions(), mesh.positions());
        assert_eq!(back.mesh.normals(), mesh.normals());
        assert_eq!(back.mesh.faces(), mesh.faces());
        assert_eq!(back.start_volume.to_bits(), 4.1f64.to_bits());
        assert!(from_bytes(&bytes, "c", 8).unwrap().is_none(), "another key");
    }

    #[test]
    fn malformed_checkpoints_are_named_and_refused() {
        let mesh = spacewarp_mesh::primitives::icosphere(1.0, 1);
        let bytes = to_bytes(1, 1.0, &mesh);
        let e = from_bytes(&bytes[..bytes.len() - 1], "s.toml.checkpoint", 1).unwrap_err();
        assert!(e.starts_with("s.toml.checkpoint: not a spacewarp checkpoint: "), "{e}");
        assert!(from_bytes(b"PLY\n", "x", 1).unwrap_err().contains("SPWCKPT1"));
        // A face naming a vertex past the end.
        let mut bad = bytes.clone();
        let n = bad.len();
        bad[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(from_bytes(&bad, "x", 1).is_err());
        // A count that would overflow the size check.
        let mut huge = bytes;
        huge[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(from_bytes(&huge, "x", 1).is_err());
    }
}
