//! `spacewarp info`: counts, measures, manifoldness, self-intersections and
//! the bit-for-bit fingerprint of a mesh.

use super::{input, Outcome};
use crate::out;
use spacewarp_mesh::{io, measure};
use std::path::Path;

pub fn run(path: &Path, json: bool) -> Outcome {
    if spacewarp_mesh::volume::is_volume(path) {
        return volume(path, json);
    }
    let mesh = io::read(path).map_err(input)?;
    let topo = mesh.topology();
    let bbox = mesh.bounding_box();
    let edges = measure::edge_lengths(&mesh);
    let closed = !mesh.is_point_set() && topo.is_closed();
    let manifold = !mesh.is_point_set() && topo.is_manifold(&mesh);
    let report = serde_json::json!({
        "file": path.display().to_string(),
        "vertices": mesh.vertex_count(),
        "faces": mesh.faces().len(),
        "edges": topo.edge_count(),
        "normals": mesh.normals().is_some(),
        "bbox_min": bbox.map(|b| b.min().to_array()),
        "bbox_max": bbox.map(|b| b.max().to_array()),
        "area": measure::area(&mesh),
        "volume": measure::volume(&mesh),
        "edge_length_min": edges.map(|e| e.0),
        "edge_length_mean": edges.map(|e| e.1),
        "edge_length_max": edges.map(|e| e.2),
        "closed": closed,
        "manifold": manifold,
        "euler_characteristic": mesh.vertex_count() as i64 - topo.edge_count() as i64 + mesh.faces().len() as i64,
        "self_intersections": measure::self_intersections(&mesh),
        "edge_length_histogram": histogram(&measure::edge_length_list(&mesh), 10),
        "fingerprint": format!("{:016x}", measure::fingerprint(&mesh)),
    });
    if json {
        out!("{report}");
        return Ok(());
    }
    let fmt3 = |v: &serde_json::Value| match v.as_array() {
        Some(a) => a.iter().map(|x| format!("{:.6}", x.as_f64().unwrap_or(f64::NAN))).collect::<Vec<_>>().join(", "),
        None => "-".into(),
    };
    out!("file                {}", path.display());
    out!("vertices            {}", mesh.vertex_count());
    out!("faces               {}", mesh.faces().len());
    out!("edges               {}", topo.edge_count());
    out!("normals             {}", if mesh.normals().is_some() { "yes" } else { "no" });
    out!("bounding box        [{}] .. [{}]", fmt3(&report["bbox_min"]), fmt3(&report["bbox_max"]));
    out!("area                {:.9}", measure::area(&mesh));
    out!("volume              {:.9}", measure::volume(&mesh));
    if let Some((a, b, c)) = edges {
        out!("edge length         min {a:.6}  mean {b:.6}  max {c:.6}");
    }
    out!("closed              {closed}");
    out!("manifold            {manifold}");
    out!("euler               {}", report["euler_characteristic"]);
    out!("self-intersections  {}", report["self_intersections"]);
    out!("fingerprint         {:016x}", measure::fingerprint(&mesh));
    Ok(())
}

/// Counts of `values` in `bins` equal bins over [min, max].
fn histogram(values: &[f64], bins: usize) -> serde_json::Value {
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if values.is_empty() || hi <= lo {
        return serde_json::json!({ "min": lo.is_finite().then_some(lo), "max": hi.is_finite().then_some(hi), "counts": [values.len()] });
    }
    let mut counts = vec![0usize; bins];
    for v in values {
        let k = (((v - lo) / (hi - lo)) * bins as f64) as usize;
        counts[k.min(bins - 1)] += 1;
    }
    serde_json::json!({ "min": lo, "max": hi, "counts": counts })
}

/// `info` of a volume mesh: points, cells by type, bounding box, the certificate.
fn volume(path: &Path, json: bool) -> Outcome {
    let mesh = spacewarp_mesh::volume::VolumeMesh::read(path).map_err(input)?;
    let counts = mesh.cell_counts();
    let c = mesh.certificate();
    let (lo, hi) = mesh
        .points()
        .iter()
        .fold((glam::DVec3::INFINITY, glam::DVec3::NEG_INFINITY), |(a, b), p| (a.min(*p), b.max(*p)));
    let bbox = (!mesh.points().is_empty()).then_some((lo.to_array(), hi.to_array()));
    if json {
        let report = serde_json::json!({
            "file": path.display().to_string(),
            "points": mesh.points().len(),
            "cells": mesh.cell_count(),
            "cells_by_type": counts,
            "bbox_min": bbox.map(|b| b.0),
            "bbox_max": bbox.map(|b| b.1),
            "cells_measured": c.summary.measured,
            "scaled_jacobian_min": c.summary.min,
            "inverted_cells": c.summary.inverted,
            "first_inverted_cell": c.summary.first_inverted,
        });
        out!("{report}");
        return Ok(());
    }
    out!("file                {}", path.display());
    out!("points              {}", mesh.points().len());
    out!("cells               {}", mesh.cell_count());
    for (name, n) in &counts {
        out!("  {name:<18}{n}");
    }
    if let Some((a, b)) = bbox {
        out!("bounding box        [{:.6}, {:.6}, {:.6}] .. [{:.6}, {:.6}, {:.6}]", a[0], a[1], a[2], b[0], b[1], b[2]);
    }
    match c.summary.min {
        Some(m) => out!("scaled Jacobian     min {m:.6} over {} cells", c.summary.measured),
        None => out!("scaled Jacobian     no volume cells"),
    }
    out!("inverted or flat    {}", c.summary.inverted);
    Ok(())
}
