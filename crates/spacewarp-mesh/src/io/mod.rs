//! Mesh and point-set files: OBJ, PLY (ascii, binary little and big endian),
//! STL (ascii and binary), OFF, glTF binary (GLB), XYZ/CSV point lists and
//! LAS/LAZ point clouds (read here; written by [`crate::stream`], which keeps a
//! LAS input's attributes).
//!
//! The format follows the file extension. Readers reject NaN and infinite
//! coordinates and out-of-range indices, and every error names the file and the
//! line (text formats) or byte offset (binary formats). Writers print
//! coordinates with Rust's shortest round-trip representation (text) or as
//! doubles (binary PLY), so a written mesh reads back bit for bit; STL and GLB
//! store single precision, as their specifications require. Writes are atomic:
//! a temporary file in the same folder, renamed over the target when complete.

mod glb;
#[cfg(feature = "las")]
pub(crate) mod las;
mod obj;
mod off;
pub(crate) mod ply;
mod stl;
pub(crate) mod xyz;

use crate::{Mesh, MeshError};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Wavefront OBJ.
    Obj,
    /// Stanford PLY.
    Ply,
    /// STL.
    Stl,
    /// Object File Format.
    Off,
    /// glTF 2.0 binary.
    Glb,
    /// One point per line: 3 numbers, or 6 with a normal.
    Xyz,
    /// ASPRS LAS point cloud (`.las`), or LAZ compressed (`.laz`).
    Las,
}

impl Format {
    /// The format of a path's extension (case-insensitive).
    #[must_use]
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "obj" => Self::Obj,
            "ply" => Self::Ply,
            "stl" => Self::Stl,
            "off" => Self::Off,
            "glb" => Self::Glb,
            "xyz" | "csv" | "txt" | "pts" => Self::Xyz,
            "las" | "laz" => Self::Las,
            _ => return None,
        })
    }

    /// The format's usual extension, without the dot.
    #[must_use]
    pub fn extension(self) -> &'static str {
        match self {
            Self::Obj => "obj",
            Self::Ply => "ply",
            Self::Stl => "stl",
            Self::Off => "off",
            Self::Glb => "glb",
            Self::Xyz => "xyz",
            Self::Las => "las",
        }
    }

    /// The extensions, for messages.
    pub const EXTENSIONS: &'static str = ".obj, .ply, .stl, .off, .glb, .xyz, .csv, .txt, .pts, .las, .laz";
}

/// Where in a file an error lies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// The whole file.
    File,
    /// A line, from 1.
    Line(usize),
    /// A byte offset, from 0.
    Byte(usize),
}

/// A file that could not be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// Where in it.
    pub location: Location,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match self.location {
            Location::File => write!(f, "{p}: {}", self.message),
            Location::Line(l) => write!(f, "{p}:{l}: {}", self.message),
            Location::Byte(b) => write!(f, "{p}: at byte {b}: {}", self.message),
        }
    }
}

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct WriteError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

/// Options of the writers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Text instead of binary where the format has both (PLY, STL).
    pub ascii: bool,
    /// Big-endian binary PLY instead of little-endian.
    pub big_endian: bool,
}

/// An error inside a reader, before the file name is attached.
#[derive(Clone, Debug)]
pub(crate) struct Fault {
    pub location: Location,
    pub message: String,
}

impl Fault {
    pub(crate) fn line(line: usize, message: impl Into<String>) -> Self {
        Self { location: Location::Line(line), message: message.into() }
    }
    pub(crate) fn byte(offset: usize, message: impl Into<String>) -> Self {
        Self { location: Location::Byte(offset), message: message.into() }
    }
    pub(crate) fn file(message: impl Into<String>) -> Self {
        Self { location: Location::File, message: message.into() }
    }
}

/// Maps a mesh-building error to a fault; `lines[i]` is the line of vertex i (or
/// face i) when known.
pub(crate) fn mesh_fault(e: MeshError, vertex_lines: &[usize], face_lines: &[usize]) -> Fault {
    match &e {
        MeshError::NotFinite { vertex, .. } => match vertex_lines.get(*vertex) {
            Some(&l) => Fault::line(l, e.to_string()),
            None => Fault::file(e.to_string()),
        },
        MeshError::IndexOutOfRange { face, .. } => match face_lines.get(*face) {
            Some(&l) => Fault::line(l, e.to_string()),
            None => Fault::file(e.to_string()),
        },
        _ => Fault::file(e.to_string()),
    }
}

/// Parses a finite f64 token.
pub(crate) fn number(tok: &str, line: usize, what: &str) -> Result<f64, Fault> {
    let v: f64 = tok.parse().map_err(|_| Fault::line(line, format!("expected a number for {what}, found `{tok}`")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Fault::line(line, format!("{what} is not finite: `{tok}`")))
    }
}

/// Reads the mesh or point set in `path`, in the format of its extension.
///
/// # Errors
/// A [`ReadError`] naming the file and the line or byte where reading failed.
pub fn read(path: &Path) -> Result<Mesh, ReadError> {
    let fail = |f: Fault| ReadError { path: path.to_path_buf(), location: f.location, message: f.message };
    let format = Format::from_path(path)
        .ok_or_else(|| fail(Fault::file(format!("unknown extension: use one of {}", Format::EXTENSIONS))))?;
    let bytes = std::fs::read(path).map_err(|e| fail(Fault::file(format!("cannot read: {e}"))))?;
    if bytes.is_empty() {
        return Err(fail(Fault::file("the file is empty")));
    }
    read_bytes(&bytes, format).map_err(fail)
}

/// Reads a mesh from bytes in `format`.
pub(crate) fn read_bytes(bytes: &[u8], format: Format) -> Result<Mesh, Fault> {
    let text = || std::str::from_utf8(bytes).map_err(|e| Fault::byte(e.valid_up_to(), "not valid UTF-8 text"));
    match format {
        Format::Obj => obj::read(text()?),
        Format::Off => off::read(text()?),
        Format::Xyz => xyz::read(text()?),
        Format::Ply => ply::read(bytes),
        Format::Stl => stl::read(bytes),
        Format::Glb => glb::read(bytes),
        #[cfg(feature = "las")]
        Format::Las => las::read(bytes),
        #[cfg(not(feature = "las"))]
        Format::Las => Err(Fault::file("this build reads no LAS files")),
    }
}

/// Writes `mesh` to `path` in the format of its extension, atomically.
///
/// # Errors
/// An unknown extension, a format that cannot hold the mesh (faces in an XYZ
/// file are dropped, not an error; a point set in STL is), or an I/O failure.
/// On error the target is left as it was.
pub fn write(mesh: &Mesh, path: &Path, options: WriteOptions) -> Result<(), WriteError> {
    let fail = |m: String| WriteError { path: path.display().to_string(), message: m };
    let format =
        Format::from_path(path).ok_or_else(|| fail(format!("unknown extension: use one of {}", Format::EXTENSIONS)))?;
    let bytes = to_bytes(mesh, format, options).map_err(fail)?;
    write_atomic(path, &bytes)
}

/// Writes `bytes` to `path` atomically: into a temporary file of the same folder,
/// synced, then renamed over `path`. On error `path` is left as it was.
///
/// # Errors
/// An I/O failure, naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let fail = |m: String| WriteError { path: path.display().to_string(), message: m };
    let mut tmp = temp_beside(path)?;
    tmp.write_all(bytes).map_err(|e| fail(format!("cannot write: {e}")))?;
    persist(tmp, path)
}

/// A new temporary file in `path`'s folder, to be [persisted](persist) over it.
pub(crate) fn temp_beside(path: &Path) -> Result<tempfile::NamedTempFile, WriteError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    tempfile::NamedTempFile::new_in(&dir).map_err(|e| WriteError {
        path: path.display().to_string(),
        message: format!("cannot create a file in {}: {e}", dir.display()),
    })
}

/// Syncs a complete temporary file and renames it over `path`.
pub(crate) fn persist(tmp: tempfile::NamedTempFile, path: &Path) -> Result<(), WriteError> {
    let fail = |m: String| WriteError { path: path.display().to_string(), message: m };
    tmp.as_file().sync_all().map_err(|e| fail(format!("cannot write: {e}")))?;
    // Temporary files are private; the result gets the permissions of the file
    // it replaces, or those of an ordinary new file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let permissions =
            std::fs::metadata(path).map_or_else(|_| std::fs::Permissions::from_mode(0o644), |m| m.permissions());
        tmp.as_file().set_permissions(permissions).map_err(|e| fail(format!("cannot set permissions: {e}")))?;
    }
    tmp.persist(path).map_err(|e| fail(format!("cannot replace the file: {}", e.error)))?;
    Ok(())
}

/// Encodes `mesh` in `format`.
///
/// # Errors
/// A format that cannot hold the mesh.
pub fn to_bytes(mesh: &Mesh, format: Format, options: WriteOptions) -> Result<Vec<u8>, String> {
    Ok(match format {
        Format::Obj => obj::write(mesh).into_bytes(),
        Format::Off => off::write(mesh).into_bytes(),
        Format::Xyz => xyz::write(mesh).into_bytes(),
        Format::Ply => ply::write(mesh, options),
        Format::Stl => {
            if mesh.is_point_set() {
                return Err("STL holds triangles only: this is a point set (write .ply or .xyz)".into());
            }
            stl::write(mesh, options.ascii)
        }
        Format::Glb => glb::write(mesh)?,
        Format::Las => {
            return Err("LAS files are written from LAS inputs only, whose scale, offset and attributes they keep \
                        (`spacewarp apply` on a .las or .laz file); write .ply or .xyz"
                .into())
        }
    })
}

/// Decodes `bytes` in `format`; `name` is used in error messages.
///
/// # Errors
/// As [`read`].
pub fn from_bytes(bytes: &[u8], format: Format, name: &str) -> Result<Mesh, ReadError> {
    read_bytes(bytes, format).map_err(|f| ReadError {
        path: PathBuf::from(name),
        location: f.location,
        message: f.message,
    })
}

#[cfg(test)]
mod tests;
