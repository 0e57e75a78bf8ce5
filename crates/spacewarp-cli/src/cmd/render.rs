//! `spacewarp render`: a shaded picture of a mesh, no GPU needed.

use super::{input, Outcome};
use crate::{render, Failure};
use clap::{Args, ValueEnum};
use glam::DVec3;
use spacewarp_mesh::io::{self, Format};
use std::path::PathBuf;

/// Which axis of the file points up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Up {
    /// +x up.
    X,
    /// +y up (most OBJ files, and every glTF file by its specification).
    Y,
    /// +z up (the survey's convention, and spacewarp's primitives).
    Z,
}

/// A picture size: `N` (square) or `WxH`, each side from 16 to 8192.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let side = |t: &str| t.trim().parse::<u32>().ok().filter(|v| (16..=8192).contains(v));
    let (w, h) = match s.split_once(['x', 'X']) {
        Some((a, b)) => (side(a), side(b)),
        None => (side(s), side(s)),
    };
    w.zip(h).ok_or_else(|| format!("expected N or WxH with sides from 16 to 8192, got `{s}`"))
}

/// A view direction `AZIMUTH,ELEVATION` in degrees.
fn parse_view(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected AZIMUTH,ELEVATION in degrees, got `{s}`"))?;
    match v.as_slice() {
        [a, e] if a.is_finite() && e.is_finite() => Ok((*a, *e)),
        _ => Err(format!("expected two finite numbers AZIMUTH,ELEVATION, got `{s}`")),
    }
}

/// The arguments of `spacewarp render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The mesh.
    mesh: PathBuf,
    /// The PNG to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Picture size in pixels: N (square) or WxH.
    #[arg(long, default_value = "800", value_parser = parse_size)]
    size: (u32, u32),
    /// Viewing direction "AZIMUTH,ELEVATION" in degrees (azimuth about the up axis).
    #[arg(long, default_value = "-60,20", allow_hyphen_values = true, value_parser = parse_view)]
    view: (f64, f64),
    /// Which axis of the file points up (default z; y for GLB files, as glTF specifies).
    #[arg(long, value_enum)]
    up: Option<Up>,
    /// Draw the edges too.
    #[arg(long)]
    wireframe: bool,
}

/// The rotation that takes `up` to +z (a cyclic permutation of the axes, so handedness is kept).
fn to_z_up(up: Up, p: DVec3) -> DVec3 {
    match up {
        Up::Z => p,
        Up::Y => DVec3::new(p.z, p.x, p.y),
        Up::X => DVec3::new(p.y, p.z, p.x),
    }
}

/// The turn of [`to_z_up`] as a deformation, so that normals turn with the positions.
#[derive(Debug)]
struct ZUp(Up);

impl spacewarp::Deformation for ZUp {
    fn apply(&self, p: DVec3) -> DVec3 {
        to_z_up(self.0, p)
    }
    fn jacobian(&self, _: DVec3) -> glam::DMat3 {
        glam::DMat3::from_cols(to_z_up(self.0, DVec3::X), to_z_up(self.0, DVec3::Y), to_z_up(self.0, DVec3::Z))
    }
}

/// Runs `spacewarp render`.
pub fn run(a: &RenderArgs) -> Outcome {
    let ((w, h), (az, el)) = (a.size, a.view);
    let mut mesh = io::read(&a.mesh).map_err(input)?;
    let up = a.up.unwrap_or(if Format::from_path(&a.mesh) == Some(Format::Glb) { Up::Y } else { Up::Z });
    if up != Up::Z {
        mesh.deform(&ZUp(up));
    }
    let bbox = mesh.bounding_box().ok_or_else(|| Failure::Input(format!("{}: the mesh is empty", a.mesh.display())))?;
    let cam = render::Camera::framing(bbox, render::View { azimuth_deg: az, elevation_deg: el }, w, h);
    let img = render::render(
        &[render::Layer { mesh: &mesh, color: [0.85, 0.55, 0.35], colors: None, wireframe: a.wireframe, edges: None }],
        &[],
        &cam,
        render::Light::default(),
    );
    let png = render::png_bytes(&img).map_err(Failure::Internal)?;
    io::write_atomic(&a.output, &png).map_err(input)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn up_axes_turn_onto_z_keeping_handedness() {
        for up in [Up::X, Up::Y, Up::Z] {
            let axis = match up {
                Up::X => DVec3::X,
                Up::Y => DVec3::Y,
                Up::Z => DVec3::Z,
            };
            assert_eq!(to_z_up(up, axis), DVec3::Z);
            let (a, b) = (to_z_up(up, DVec3::X), to_z_up(up, DVec3::Y));
            assert_eq!(a.cross(b), to_z_up(up, DVec3::Z), "right-handed");
        }
    }

    #[test]
    fn sizes_and_views_parse_or_say_why() {
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        assert_eq!(parse_size("100"), Ok((100, 100)));
        assert!(parse_size("8x8").is_err() && parse_size("wide").is_err());
        assert_eq!(parse_view("-60,20"), Ok((-60.0, 20.0)));
        assert!(parse_view("1").is_err() && parse_view("nan,1").is_err());
    }
}
