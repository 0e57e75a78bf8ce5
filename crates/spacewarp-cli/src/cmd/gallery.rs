//! `spacewarp gallery`: every technique rendered, with an index page.

use super::{progress, Outcome};
use crate::{gallery, out, Failure};
use std::path::Path;

/// Writes the gallery into `dir`.
pub fn run(dir: &Path, size: u32, only: Option<&str>) -> Outcome {
    if !(64..=4096).contains(&size) {
        return Err(Failure::Input(format!("--size must be between 64 and 4096, got {size}")));
    }
    let n = if only.is_some() { 1 } else { gallery::entries().map_err(Failure::Internal)?.len() };
    let bar = progress(n as u64, "rendering");
    let done = gallery::write(dir, size, only, &|_| bar.inc(1)).map_err(Failure::Input)?;
    bar.finish_and_clear();
    out!("wrote {} pictures and index.html to {}", done.len(), dir.display());
    Ok(())
}
