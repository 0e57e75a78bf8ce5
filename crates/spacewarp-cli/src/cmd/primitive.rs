//! `spacewarp primitive`: the built-in shapes.

use super::{check_output, input, parse_list, Outcome, WriteArgs};
use crate::Failure;
use clap::{Args, Subcommand};
use spacewarp_mesh::{io, primitives};
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum PrimitiveKind {
    /// Barr's superellipsoid, the survey's test shape.
    Superellipsoid {
        /// Semi-axes "A,B,C".
        #[arg(long, default_value = "0.5,0.5,1")]
        radii: String,
        /// Exponents "E1,E2" (e1 along z, e2 around it), in (0, 4].
        #[arg(long, default_value = "0.5,0.5")]
        exponents: String,
        /// Vertices per ring.
        #[arg(long, default_value_t = 96)]
        segments: u32,
        /// Number of bands from pole to pole.
        #[arg(long, default_value_t = 96)]
        rings: u32,
        #[command(flatten)]
        out: Out,
    },
    /// A subdivided icosahedron on the sphere.
    Icosphere {
        /// Radius.
        #[arg(long, default_value_t = 1.0)]
        radius: f64,
        /// Subdivision level (0–8): 10·4^level + 2 vertices.
        #[arg(long, default_value_t = 4)]
        level: u32,
        #[command(flatten)]
        out: Out,
    },
    /// A latitude–longitude sphere.
    UvSphere {
        /// Radius.
        #[arg(long, default_value_t = 1.0)]
        radius: f64,
        /// Vertices per ring.
        #[arg(long, default_value_t = 64)]
        segments: u32,
        /// Number of bands.
        #[arg(long, default_value_t = 32)]
        rings: u32,
        #[command(flatten)]
        out: Out,
    },
    /// A square of the plane z = 0.
    Plane {
        /// Side length.
        #[arg(long, default_value_t = 2.0)]
        size: f64,
        /// Quads per side.
        #[arg(long, default_value_t = 64)]
        divisions: u32,
        #[command(flatten)]
        out: Out,
    },
    /// A box centred at the origin.
    Box {
        /// Half-extents "HX,HY,HZ".
        #[arg(long, default_value = "1,1,1")]
        half_extents: String,
        /// Squares along the longest side.
        #[arg(long, default_value_t = 16)]
        divisions: u32,
        #[command(flatten)]
        out: Out,
    },
    /// A volume mesh for CFD: a hexahedral O-grid around a NACA 00xx section, extruded along z
    /// (.vtu or .vtk).
    AirfoilGrid {
        /// Cells around the section.
        #[arg(long, default_value_t = 96)]
        around: usize,
        /// Cells from the section to the far field.
        #[arg(long, default_value_t = 24)]
        out_cells: usize,
        /// Cell layers along the span.
        #[arg(long, default_value_t = 4)]
        layers: usize,
        /// Thickness over chord (0.12 for NACA 0012).
        #[arg(long, default_value_t = 0.12)]
        thickness: f64,
        /// Far-field radius, in chords.
        #[arg(long, default_value_t = 3.0)]
        radius: f64,
        /// Span along z, in chords.
        #[arg(long, default_value_t = 0.5)]
        span: f64,
        /// Where to write it (.vtu or .vtk).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// The U-shape of the survey's figure 35 (sharp edges).
    UShape {
        /// Cells across the width (a multiple of 4).
        #[arg(long, default_value_t = 32)]
        divisions: u32,
        #[command(flatten)]
        out: Out,
    },
}

#[derive(Args, Debug)]
pub struct Out {
    /// Where to write the shape; its extension picks the format.
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    write: WriteArgs,
}

fn positive(x: f64, what: &str) -> Result<f64, Failure> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(Failure::Input(format!("{what} must be positive and finite, got {x}")))
    }
}

pub fn run(shape: PrimitiveKind) -> Outcome {
    let (mesh, out) = match shape {
        PrimitiveKind::Superellipsoid { radii, exponents, segments, rings, out } => {
            let r = parse_list::<3>(&radii, "--radii")?;
            let e = parse_list::<2>(&exponents, "--exponents")?;
            for x in r {
                positive(x, "--radii")?;
            }
            for x in e {
                if !(x > 0.0 && x <= 4.0) {
                    return Err(Failure::Input(format!("--exponents must lie in (0, 4], got {x}")));
                }
            }
            (primitives::superellipsoid(r, e, segments.clamp(3, 4096), rings.clamp(2, 4096)), out)
        }
        PrimitiveKind::Icosphere { radius, level, out } => {
            if level > 8 {
                return Err(Failure::Input(format!("--level must be at most 8, got {level}")));
            }
            (primitives::icosphere(positive(radius, "--radius")?, level), out)
        }
        PrimitiveKind::UvSphere { radius, segments, rings, out } => {
            (primitives::uv_sphere(positive(radius, "--radius")?, segments.clamp(3, 4096), rings.clamp(2, 4096)), out)
        }
        PrimitiveKind::Plane { size, divisions, out } => {
            (primitives::grid_plane(positive(size, "--size")?, divisions.clamp(1, 4096)), out)
        }
        PrimitiveKind::Box { half_extents, divisions, out } => {
            let h = parse_list::<3>(&half_extents, "--half-extents")?;
            for x in h {
                positive(x, "--half-extents")?;
            }
            (primitives::cuboid(h, divisions.clamp(1, 1024)), out)
        }
        PrimitiveKind::UShape { divisions, out } => (primitives::u_shape(divisions.clamp(4, 1024)), out),
        PrimitiveKind::AirfoilGrid { around, out_cells, layers, thickness, radius, span, output } => {
            use spacewarp_mesh::volume::{airfoil_grid, AirfoilGrid, VolumeFormat};
            if !matches!(VolumeFormat::from_path(&output), Some(VolumeFormat::Vtu | VolumeFormat::VtkLegacy)) {
                return Err(Failure::Input(format!("{}: write the grid to a .vtu or .vtk file", output.display())));
            }
            let grid = AirfoilGrid { around, out: out_cells, layers, thickness, radius, span };
            let mesh = airfoil_grid(grid).map_err(|e| Failure::Input(format!("airfoil-grid: {e}")))?;
            return mesh.write(&output).map_err(input);
        }
    };
    check_output(&out.output)?;
    io::write(&mesh, &out.output, out.write.into()).map_err(input)
}
