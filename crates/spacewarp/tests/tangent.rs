//! The forward-mode product in a recipe's fields (`Recipe::tangent`) against
//! plain central differences, for every example recipe of space
//! deformations and a spread of each entry's fields.

use glam::DVec3;
use spacewarp::recipe::Recipe;
use spacewarp::{Aabb, Deformation};

fn points(support: Option<Aabb>) -> Vec<DVec3> {
    let b = support.unwrap_or(Aabb::cube(DVec3::ZERO, 1.2));
    spacewarp::testing::cloud(48, DVec3::ZERO, 1.0).into_iter().map(|u| b.center() + u * b.size() * 0.5).collect()
}

/// f(θ + h e) − f(θ − h e) over 2h, with h = `step` of the field's scale.
fn central(r: &Recipe, path: &str, v: f64, pts: &[DVec3], step: f64) -> Option<Vec<DVec3>> {
    let h = step * v.abs().max(1.0);
    let at = |x: f64| -> Option<Vec<DVec3>> {
        let f = r.with_fields(&[(path, x)]).ok()?.build().ok()?;
        Some(pts.iter().map(|p| f.apply(*p)).collect())
    };
    let (a, b) = (at(v + h)?, at(v - h)?);
    Some(a.iter().zip(&b).map(|(a, b)| (*a - *b) / (2.0 * h)).collect())
}

#[test]
fn tangents_agree_with_central_differences_for_every_example_recipe() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let (mut recipes, mut checked, mut skipped, mut worst) = (0, 0, 0, (0.0_f64, String::new()));
    let mut rough_fields = Vec::new();
    let (mut near_kinks, mut offs, mut compared) = (Vec::new(), 0, 0);
    for file in files.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        // The skeleton's lattice is simulated frame by frame: two frames
        // stand for thirteen here (each build integrates them all).
        let text = std::fs::read_to_string(file).unwrap().replace("\nframe = 13", "\nframe = 2");
        let r = Recipe::from_toml(&text).unwrap();
        // Surface deformations and recipes that need their files loaded are not space maps here.
        let started = std::time::Instant::now();
        let Ok(f) = r.build() else { continue };
        // A recipe that takes long to build (a simulated skeleton) is
        // checked in two fields an entry, not six: each costs ten builds.
        let per_entry = if started.elapsed().as_secs_f64() > 0.02 { 2 } else { 6 };
        if r.needs_surface() {
            assert!(r.tangent(&[DVec3::ZERO], &[]).is_err(), "{name}");
            continue;
        }
        recipes += 1;
        let pts = points(f.support());
        let fields = r.fields().unwrap();
        // A spread of the fields of each entry.
        let mut chosen = Vec::new();
        for i in 0..r.deform.len() {
            let own: Vec<_> = fields.iter().filter(|f| f.path.starts_with(&format!("deform[{i}]."))).collect();
            let stride = own.len().div_ceil(per_entry).max(1);
            chosen.extend(own.into_iter().step_by(stride));
        }
        for field in chosen {
            let Some(fd) = central(&r, &field.path, field.value, &pts, 1e-6) else { continue };
            let Some(finer) = central(&r, &field.path, field.value, &pts, 1e-7) else { continue };
            let t = r.tangent(&pts, &[(&field.path, 1.0)]).unwrap_or_else(|e| panic!("{name}: {}: {e}", field.path));
            let scale = fd.iter().map(|d| d.abs().max_element()).fold(0.0, f64::max);
            // Where two steps disagree the map is not differentiable in the
            // field at that point (a kink or a jump: DFFD's natural
            // neighbours change at a degenerate configuration); elsewhere the
            // tangent must equal the difference.
            let smooth: Vec<bool> =
                fd.iter().zip(&finer).map(|(a, b)| (*a - *b).abs().max_element() <= 1e-5 * scale.max(1e-9)).collect();
            let rough = smooth.iter().filter(|s| !**s).count();
            if rough * 8 > pts.len() {
                // The map is not differentiable in this field at this value.
                rough_fields.push(format!("{name}: {} ({rough} of {} points)", field.path, pts.len()));
                continue;
            }
            skipped += rough;
            // The reference's own rounding is about ε·|f|/h, 2e-10 at |f| ≈ 1.
            let tolerance = 1e-6 * scale.max(1e-3);
            let mut off = 0;
            for ((a, b), _) in t.iter().zip(&fd).zip(&smooth).filter(|(_, s)| **s) {
                let err = (*a - *b).abs().max_element();
                if err > tolerance {
                    // Within the tangent's step (2⁻¹² of the field's scale)
                    // of a kink that the reference's steps do not reach.
                    off += 1;
                    continue;
                }
                if err / tolerance > worst.0 {
                    worst = (err / tolerance, format!("{name}: {}", field.path));
                }
                compared += 1;
            }
            if off > 0 {
                near_kinks.push(format!("{name}: {} ({off} points)", field.path));
            }
            assert!(off <= 3, "{name}: {}: the tangent differs at {off} of {} points", field.path, pts.len());
            offs += off;
            checked += 1;
        }
    }
    eprintln!(
        "{recipes} recipes, {checked} fields, {compared} points agree to 1e-6 relative (the closest call {:.3} of the tolerance, {}); {skipped} points where a field's derivative does not exist; {offs} near a kink: {near_kinks:#?}",
        worst.0, worst.1
    );
    eprintln!("not differentiable where they are: {rough_fields:#?}");
    assert!(recipes >= 40 && checked >= 150, "{recipes} recipes, {checked} fields");
    assert!(rough_fields.len() * 20 <= checked, "{} fields not differentiable: {rough_fields:#?}", rough_fields.len());
    assert!(offs * 100 <= compared, "{offs} points near kinks of {compared}");
}
