//! What the adaptive surface's tests share.

use super::*;
use crate::measure;
use spacewarp::blend::{Sweeper, SwirlMethod, SwirlingSweeper};
use spacewarp::math::screw::AffineLog;
use spacewarp::tool::{Field, Tool};

pub(super) fn tetrahedron(offset: f64, first: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let p = vec![
        DVec3::new(offset, 0.0, 0.0),
        DVec3::new(offset + 1.0, 0.0, 0.0),
        DVec3::new(offset, 1.0, 0.0),
        DVec3::new(offset, 0.0, 1.0),
    ];
    let f = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]].map(|t: [u32; 3]| t.map(|v| v + first));
    (p, f.to_vec())
}

/// The identity with a support: a step that moves nothing and adapts
/// the surface inside the box.
#[derive(Debug)]
pub(super) struct Still(pub(super) Aabb);

impl Deformation for Still {
    fn apply(&self, p: DVec3) -> DVec3 {
        p
    }
    fn support(&self) -> Option<Aabb> {
        Some(self.0)
    }
}

pub(super) fn invariants(am: &AdaptiveMesh, support: Option<&Aabb>) -> Result<(), String> {
    let m = am.to_mesh();
    let t = m.topology();
    if !t.is_closed() || !t.is_manifold(&m) {
        return Err(format!("closed {} manifold {}", t.is_closed(), t.is_manifold(&m)));
    }
    let euler = m.vertex_count() as i64 - t.edge_count() as i64 + m.faces().len() as i64;
    if euler != 2 {
        return Err(format!("Euler characteristic {euler}"));
    }
    if measure::volume(&m) <= 0.0 {
        return Err("orientation flipped".into());
    }
    // Twins are consistent.
    for (f, tri) in am.faces.iter().enumerate() {
        if !am.face_alive[f] {
            continue;
        }
        for k in 0..3 {
            let c = am.twin[3 * f + k];
            let (a, b) = am.edge(c);
            if (a, b) != (tri[(k + 1) % 3], tri[k]) || !am.face_alive[(c / 3) as usize] {
                return Err(format!("bad twin at face {f} slot {k}"));
            }
        }
    }
    let p = am.params;
    let all = am.edge_lengths(None);
    let shortest = all.iter().copied().fold(f64::INFINITY, f64::min);
    if shortest < p.edge_min / 20.0 * (1.0 - 1e-9) {
        return Err(format!("an edge of {shortest} is below L_min/20 = {}", p.edge_min / 20.0));
    }
    if let Some(b) = support {
        let longest = am.edge_lengths(Some(b)).iter().copied().fold(0.0, f64::max);
        if longest > p.edge_max * (1.0 + 1e-9) {
            return Err(format!("an edge of {longest} in the support exceeds L_max = {}", p.edge_max));
        }
    }
    let x = measure::self_intersections(&m);
    if x != 0 {
        return Err(format!("{x} self-intersections"));
    }
    Ok(())
}

pub(super) fn gesture(kind: u8, h: DVec3, d: DVec3, r: f64) -> Box<dyn Deformation> {
    match kind % 3 {
        0 => Box::new(SwirlingSweeper::new(h, d, r, 8, SwirlMethod::Split, None).unwrap()),
        1 => {
            let field = Field::new(Tool::ball(h, r * 0.5).unwrap(), r).unwrap();
            Box::new(Sweeper::new(field, AffineLog::translation(d), None, false).unwrap())
        }
        _ => {
            let field = Field::new(Tool::ball(h, r * 0.5).unwrap(), r).unwrap();
            let axis = d.normalize_or(DVec3::Z);
            Box::new(Sweeper::new(field, AffineLog::rotation(h * 0.5, axis, d.length() * 2.0), None, false).unwrap())
        }
    }
}

pub(super) fn sphere_edge_max(m: &Mesh) -> f64 {
    measure::edge_lengths(m).map_or(0.0, |e| e.2)
}

pub(super) fn twist(angle_deg: f64) -> spacewarp::combine::Compose {
    let recipe = format!("[[deform]]\nkind = \"twist\"\naxis = \"y\"\nrange = [-1.0, 1.0]\nangle_deg = {angle_deg}\n");
    spacewarp::recipe::Recipe::from_toml(&recipe).unwrap().build().unwrap()
}
