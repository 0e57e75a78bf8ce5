//! What every recipe kind provides: its conversion into a deformation, its
//! handles, and the files it names.
//!
//! Each kind's spec implements [`KindSpec`] beside the technique, in the
//! technique's own file (`point/twist.rs` holds `Twist` and `TwistSpec`); one
//! line of the registry in [`crate::recipe`] then makes the kind known to
//! recipes, the catalogue and every front end.

use crate::handle::Handle;
use crate::{Deformation, ParamError, SurfaceDeformation};

/// A triangle mesh as recipes hold it: vertex positions and triangles.
pub type MeshData = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Reads the files a recipe names, for [`KindSpec::load_files`] (this crate
/// reads no files itself: the command line resolves paths relative to the recipe).
pub trait Files {
    /// A triangle mesh: its vertices and faces; the error names the file.
    ///
    /// # Errors
    /// The file cannot be read, with a message naming it.
    fn mesh(&mut self, path: &str) -> Result<MeshData, String>;
    /// A text file's contents; the error names the file.
    ///
    /// # Errors
    /// The file cannot be read, with a message naming it.
    fn text(&mut self, path: &str) -> Result<String, String>;
}

/// A recipe kind's parameters: everything the registry needs of a kind.
pub trait KindSpec {
    /// The validated deformation, in world coordinates (placement applied).
    ///
    /// # Errors
    /// The first invalid parameter, named by its field path.
    fn build(&self) -> Result<Box<dyn Deformation>, ParamError>;

    /// The control structure in world coordinates, for drawing and dragging.
    /// A spec whose parameters are invalid draws what it can.
    fn handles(&self) -> Vec<Handle>;

    /// Replaces what the spec names by file with the files' contents.
    ///
    /// # Errors
    /// The first file that cannot be read or parsed, naming it.
    fn load_files(&mut self, files: &mut dyn Files) -> Result<(), String> {
        let _ = files;
        Ok(())
    }

    /// Whether the kind moves a surface's vertices rather than space (SFD).
    fn is_surface(&self) -> bool {
        false
    }

    /// For a kind that moves a surface's vertices rather than space (SFD):
    /// the surface deformation. `None` for space deformations.
    fn surface(&self) -> Option<Result<Box<dyn SurfaceDeformation>, ParamError>> {
        None
    }
}

/// The error of [`KindSpec::build`] for a kind that moves a surface's
/// vertices (SFD, smoothing): it is no space deformation.
#[must_use]
pub(crate) fn not_space(kind: &str) -> ParamError {
    ParamError::invalid(
        "kind",
        format!(
            "`{kind}` moves a surface's vertices, not space: it cannot be blended or used as a space deformation (apply the recipe to a mesh)"
        ),
    )
}
