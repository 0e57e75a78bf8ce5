//! The subcommands, one file each, and what they share.

pub mod apply;
pub mod bench;
pub mod gallery;
pub mod info;
pub mod kinds;
pub mod primitive;
pub mod render;

use crate::Failure;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use spacewarp::recipe::Recipe;
use spacewarp_mesh::io::{Format, WriteOptions};
use std::path::Path;

/// What a subcommand returns.
pub type Outcome = Result<(), Failure>;

/// Bad input, as a failure with exit code 2.
pub fn input<E: std::fmt::Display>(e: E) -> Failure {
    Failure::Input(e.to_string())
}

#[derive(Args, Debug, Clone, Copy)]
pub struct WriteArgs {
    /// Write text instead of binary (PLY and STL).
    #[arg(long)]
    pub ascii: bool,
    /// Write big-endian binary PLY.
    #[arg(long)]
    pub big_endian: bool,
}

impl From<WriteArgs> for WriteOptions {
    fn from(w: WriteArgs) -> Self {
        Self { ascii: w.ascii, big_endian: w.big_endian }
    }
}

pub fn check_output(path: &Path) -> Outcome {
    if Format::from_path(path).is_none() && !spacewarp_mesh::volume::is_volume(path) {
        return Err(Failure::Input(format!(
            "{}: unknown extension: use one of {}, or for volume meshes {}",
            path.display(),
            Format::EXTENSIONS,
            spacewarp_mesh::volume::VolumeFormat::EXTENSIONS
        )));
    }
    Ok(())
}

/// Reads a recipe, and the mesh tools and `.prm` files it names (relative to the recipe).
pub fn read_recipe(path: &Path) -> Result<Recipe, Failure> {
    spacewarp_mesh::run::read_recipe(path).map_err(Failure::Input)
}

pub fn progress(len: u64, what: &str) -> ProgressBar {
    // Hidden automatically when stderr is not a terminal.
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

pub fn parse_list<const N: usize>(s: &str, what: &str) -> Result<[f64; N], Failure> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| Failure::Input(format!("{what}: expected {N} comma-separated numbers, got `{s}`")))?;
    let arr: [f64; N] =
        v.try_into().map_err(|_| Failure::Input(format!("{what}: expected {N} comma-separated numbers, got `{s}`")))?;
    if arr.iter().any(|x| !x.is_finite()) {
        return Err(Failure::Input(format!("{what}: numbers must be finite, got `{s}`")));
    }
    Ok(arr)
}
