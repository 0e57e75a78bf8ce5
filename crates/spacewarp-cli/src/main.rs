//! The `spacewarp` command: deform meshes and point sets with recipes, make
//! primitives, measure and render meshes, build the gallery, benchmark kernels.
// Tests compare with the platform's own libm: an independent reference.
#![cfg_attr(test, allow(clippy::disallowed_methods))]

mod cmd;
mod gallery;
mod render;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// `println!` that ends the program quietly when the reader of standard
/// output has gone (`spacewarp info m.ply | head`), as command-line tools do,
/// instead of panicking on the broken pipe.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
        }
    }};
}

/// Shape modeling by space deformation.
#[derive(Parser, Debug)]
#[command(name = "spacewarp", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Deform a mesh or point set with a recipe (a TOML file of [[deform]] tables).
    Apply(cmd::apply::ApplyArgs),
    /// Make a built-in shape.
    Primitive {
        #[command(subcommand)]
        shape: cmd::primitive::PrimitiveKind,
    },
    /// Print counts, bounding box, area, volume, edge lengths, manifoldness, self-intersections and a bit-for-bit fingerprint;
    /// for a volume mesh (.vtk .vtu .msh), its cells by type and their quality (scaled Jacobians, inverted cells).
    Info {
        /// The mesh.
        mesh: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render a mesh to a PNG picture (software renderer, no GPU needed).
    Render(cmd::render::RenderArgs),
    /// Render every technique on the survey's shapes into DIR, with an index.html.
    Gallery {
        /// The folder to write (created if missing).
        #[arg(default_value = "gallery")]
        dir: PathBuf,
        /// Pixels per panel (each picture has a before and an after panel).
        #[arg(long, default_value_t = 480)]
        size: u32,
        /// Render only this entry (a picture's name such as "twist" or "sweeper_rotate").
        #[arg(long)]
        only: Option<String>,
    },
    /// List every recipe kind with its survey section, parameters, units and defaults.
    Kinds {
        /// Show only this kind.
        kind: Option<String>,
    },
    /// Print the JSON Schema of recipes.
    Schema,
    /// Measure the points per second of each deformation kernel (or of a recipe) on this machine, beside a plain copy.
    Bench {
        /// Only this recipe kind (see `spacewarp kinds`), timed on an example recipe that uses it.
        #[arg(long)]
        kind: Option<String>,
        /// Time this recipe (its mesh tools and .prm files are read relative to it).
        #[arg(long, conflicts_with = "kind")]
        recipe: Option<PathBuf>,
        /// Time the points of this file instead of the built-in cloud in [-1, 1]³.
        #[arg(long, conflicts_with = "points")]
        input: Option<PathBuf>,
        /// Number of points of the built-in cloud.
        #[arg(long, default_value_t = 1_000_000)]
        points: usize,
        /// Number of threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Print one JSON object per recipe, with the copy baseline (`copy_seconds`; `ratio_to_copy`, the median of each run's time over the copy timed just before it) and the kernels' instruction set (`simd`).
        #[arg(long)]
        json: bool,
    },
}

/// Why the command failed: bad input (exit 2) or an internal failure (exit 1).
#[derive(Debug)]
enum Failure {
    Input(String),
    Internal(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Apply(a) => cmd::apply::run(&a),
        Command::Primitive { shape } => cmd::primitive::run(shape),
        Command::Info { mesh, json } => cmd::info::run(&mesh, json),
        Command::Render(a) => cmd::render::run(&a),
        Command::Gallery { dir, size, only } => cmd::gallery::run(&dir, size, only.as_deref()),
        Command::Kinds { kind } => cmd::kinds::run(kind.as_deref()),
        Command::Schema => cmd::kinds::schema(),
        Command::Bench { kind, recipe, input, points, threads, json } => cmd::bench::run(&cmd::bench::BenchArgs {
            kind: kind.as_deref(),
            recipe: recipe.as_deref(),
            input: input.as_deref(),
            points,
            threads,
            json,
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Internal(m)) => {
            eprintln!("internal error: {m}");
            ExitCode::from(1)
        }
    }
}

pub(crate) use out;
