//! The adaptive surface under long modeling sessions (survey §3): random
//! gestures — sweepers translating, rotating and scaling ball and ellipsoid
//! tools, swirling pulls, mirrored simultaneous tools, tools smaller and
//! larger than the shape — on a fine and on a coarse start sphere (an
//! icosphere of level 4 with L_max 0.06, and one of level 1, edges near 1.0,
//! with L_max 0.1), checking after every gesture that the surface is closed,
//! manifold, free of self-intersections and of NaN, and that every edge
//! inside a step's support is within [L_min/20, L_max]; the time of each
//! gesture is set against the surface it touched (µs per vertex moved or
//! edge split, collapsed or flipped).
//!
//! Ignored by default; `scripts/soak.sh` runs 1 000 gestures on each sphere
//! in release mode and prints every session's figures and a summary:
//! 10 sessions of 100 gestures on the fine sphere (seeds 1 to 10), 20 of 50
//! on the coarse one (seeds 1 to 20), each session from the start sphere.
//! Sessions rather than one run of 1 000: the surface grows by about
//! 2·10³ faces a gesture (pulls lengthen it, swirls keep its volume while
//! they wrinkle it), so a session's gestures take seconds at its start and
//! minutes past 3·10⁵ faces on one thread, and a session's time grows with
//! the square of its length (fine seed 1's 100 gestures took 19 minutes, so
//! 1 000 would take more than a day). And the coarse start matters most in a
//! session's first gestures, which refine its edges from 1.0 down to L_max.
//!
//! Environment: `SOAK_GESTURES` and `SOAK_SESSIONS` (what `scripts/soak.sh
//! GESTURES [SESSIONS]` sets), `SOAK_SEED` (the first session's seed),
//! `SOAK_VERBOSE=1` (every gesture's statistics), `SOAK_KEEP_GOING=1`
//! (count the gestures that leave an edge out of bounds, a valid surface
//! still, and fail at the end). A failure names the session, the gesture,
//! its recipe, and the step of the gesture after which the check first fails.
//!
//! Tools for a failure: `SOAK_DUMP=DIR` writes the surface before the failing
//! gesture (a PLY file of doubles, with normals), its recipe and the
//! parameters; `SOAK_REPLAY=DIR cargo test --release -p spacewarp-mesh --test
//! soak -- --ignored --nocapture soak_replay` replays that gesture alone, in
//! seconds to a minute, with the same diagnosis (the failure reproduces to
//! the last digit); `SOAK_PAIRS=1` lists the pairs of faces that a step's
//! move makes cross, with their shapes before it and how far they moved.
//!
//! What the sessions found, and what the adaptive surface does since (see
//! its module doc): faces made to cross by refinement (splits, collapses and
//! flips are now tested exactly against the faces nearby, shared vertices
//! and edges included); tiny edges whose collapse the link condition
//! refuses (they are flipped, retried, or lengthened along the surface);
//! large faces bent by a move they cannot follow (long edges over which a
//! step is far from affine are split before it); moves whose flat image
//! crosses a nearby sheet where the smooth map does not fold (the move is
//! undone, the faces split, the move made again); and sheets that a
//! compressing step brings closer than faces at the refinement's floor can
//! follow (coarse seed 3's gesture 86 in its session of 100: the vertices
//! there are held back short of their move); tiny edges whose ends share a
//! third neighbour, which the link condition keeps (an edge from an end to
//! that neighbour is flipped first, where the flip is valid: fine seed 8,
//! gesture 77); and tiny edges that no collapse or flip can take away, in
//! a cluster of vertices that a swirl crushed nearly onto a line (fine seed
//! 8, gesture 95: an end of the edge is removed and its ring filled with a
//! fan of faces; the dumped gesture's replay passes every check since).
//!
//! Figures (2-core AMD EPYC, one thread per session, two sessions, and at
//! times CI or a fuzz run, beside each other, so the times are inflated):
//! * Coarse sphere, seeds 1 to 20, 50 gestures each: all 1 000 gestures
//!   passed every check (13 662 to 121 334 faces at the sessions' ends;
//!   1 gesture held 131 vertices back, 29 moves were redone, none relaxed;
//!   worst gesture 107 s, worst 122 µs per vertex moved or edge split,
//!   collapsed or flipped).
//! * Fine sphere, seeds 1 to 10, 100 gestures each: all 1 000 gestures
//!   passed every check (135 368 to 551 900 faces at the sessions' ends;
//!   1 gesture, of seed 4, held 576 vertices back; worst gesture 250 s, of
//!   seed 5 past 5·10⁵ faces; worst 106 µs per unit of work, of seed 7).
//!   Before the vertex removal, seed 8 left an edge of 5.4·10⁻⁴ (below
//!   L_min/20) after its gesture 95; the removal changes a session's course
//!   from its first use on (seed 8's from gesture 25), so every seed was
//!   run again with it.
//! * Longer sessions, with earlier code: coarse seed 3 passed 118 gestures
//!   (377 256 faces; its gesture 86 held 1 098 vertices back), fine seed 3
//!   passed 118 (427 414 faces); by then a gesture takes minutes.

use glam::DVec3;
use spacewarp::math::closest_on_triangle;
use spacewarp::recipe::Recipe;
use spacewarp::Deformation;
use spacewarp_mesh::adaptive::{AdaptiveMesh, AdaptiveParams};
use spacewarp_mesh::{measure, primitives};
use std::time::Instant;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn unit(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            if let Some(u) = v.try_normalize() {
                return u;
            }
        }
    }
}

fn v3(p: DVec3) -> String {
    format!("[{}, {}, {}]", p.x, p.y, p.z)
}

/// One random gesture at a point of the surface, as a recipe.
fn gesture(rng: &mut Rng, at: DVec3, normal: DVec3, size: f64) -> (String, &'static str) {
    let r = size * rng.range(0.08, 1.2);
    let tool = if rng.next() < 0.7 {
        format!("{{ shape = \"ball\", center = {}, radius = {r} }}", v3(at))
    } else {
        let radii = DVec3::new(r, r * rng.range(0.4, 1.0), r * rng.range(0.3, 1.0));
        format!("{{ shape = \"ellipsoid\", center = {}, radii = {} }}", v3(at), v3(radii))
    };
    let lambda = r * rng.range(0.5, 2.0);
    let pick = rng.next();
    let motion = |rng: &mut Rng| -> String {
        let k = rng.next();
        if k < 0.5 {
            format!("{{ translate = {} }}", v3((normal * rng.range(-0.6, 0.8) + rng.unit() * 0.3) * r))
        } else if k < 0.8 {
            format!(
                "{{ rotate = {{ center = {}, axis = {}, angle_deg = {} }} }}",
                v3(at),
                v3(rng.unit()),
                rng.range(-90.0, 90.0)
            )
        } else {
            format!("{{ scale = {{ center = {}, factor = {} }} }}", v3(at), rng.range(0.6, 1.6))
        }
    };
    if pick < 0.45 {
        (
            format!("[[deform]]\nkind = \"sweeper\"\ntool = {tool}\nlambda = {lambda}\nmotion = {}\n", motion(rng)),
            "sweeper",
        )
    } else if pick < 0.7 {
        let t = normal * r * rng.range(0.2, 1.0);
        (
            format!("[[deform]]\nkind = \"swirling_sweeper\"\nfrom = {}\ntranslate = {}\nradius = {r}\nswirls = 8\nmethod = \"split\"\n", v3(at), v3(t)),
            "pull",
        )
    } else {
        let plane = ["[1.0, 0.0, 0.0]", "[0.0, 1.0, 0.0]", "[0.0, 0.0, 1.0]"][(rng.next() * 3.0) as usize % 3];
        (
            format!(
                "[[deform]]\nkind = \"sweepers\"\nmirror = {{ point = [0.0, 0.0, 0.0], normal = {plane} }}\ntools = [{{ tool = {tool}, lambda = {lambda}, motion = {} }}]\n",
                motion(rng)
            ),
            "mirrored",
        )
    }
}

/// What one session measured, for the summary of several.
struct Session {
    gestures: usize,
    faces: usize,
    worst: f64,
    worst_per_work: f64,
    holding: usize,
    total: spacewarp_mesh::adaptive::AdaptiveStats,
}

fn soak(level: u32, edge_max: f64, gestures: usize, seed: u64) -> Session {
    let start = primitives::icosphere(1.0, level);
    let params = AdaptiveParams::new(edge_max);
    let mut surface = AdaptiveMesh::new(&start, params).unwrap();
    let mut rng = Rng(seed);
    let (mut worst, mut worst_per_vertex, mut refused, mut edge_failures) = (0.0_f64, 0.0_f64, 0, 0);
    // The time per unit of the surface a gesture touched: vertices moved
    // (summed over its steps), edges split, collapsed and flipped.
    let mut worst_per_work = 0.0_f64;
    let (mut total, mut holding) = (spacewarp_mesh::adaptive::AdaptiveStats::default(), 0);
    for g in 0..gestures {
        let mesh = surface.to_mesh();
        let i = (rng.next() * mesh.vertex_count() as f64) as usize % mesh.vertex_count();
        let (at, normal) = (mesh.positions()[i], mesh.normals().map_or(DVec3::Z, |n| n[i]));
        // Tools are sized by the start sphere (diameter 2), not by the shape
        // so far: pulls lengthen the shape, and tools that grew with it would
        // grow the gestures, and the faces, without end.
        let size = 2.0;
        let (text, what) = gesture(&mut rng, at, normal, size);
        let recipe = Recipe::from_toml(&text).unwrap();
        let Ok(f) = recipe.build() else {
            // A gesture the library refuses (too many steps, say) is no failure of the surface.
            refused += 1;
            continue;
        };
        let before = surface.clone();
        let t = Instant::now();
        let stats = surface.deform(&f);
        let dt = t.elapsed().as_secs_f64();
        total += stats;
        holding += usize::from(stats.held > 0);
        worst = worst.max(dt);
        worst_per_vertex = worst_per_vertex.max(dt / (stats.moved.max(1) as f64));
        let work = stats.moved + stats.splits + stats.collapses + stats.flips;
        worst_per_work = worst_per_work.max(dt / (work.max(1) as f64));
        if std::env::var("SOAK_VERBOSE").is_ok() {
            eprintln!("gesture {g} ({what}): {stats:?}, {} faces, {dt:.3} s", surface.face_count());
        }
        let ctx = || {
            format!(
                "level {level}, gesture {g} ({what}){}:\n{text}",
                first_failing_step(&before, &f, edge_max, params.edge_min)
            )
        };
        if let Some(problem) = failed_check(&surface, &step_supports(&f), edge_max, params.edge_min) {
            // Edge lengths outside the bounds leave a valid surface:
            // SOAK_KEEP_GOING=1 counts them and goes on (failing at the end).
            if problem.starts_with("edge") && std::env::var("SOAK_KEEP_GOING").is_ok() {
                eprintln!("{problem} after level {level}, gesture {g} ({what})");
                edge_failures += 1;
            } else {
                dump(&before, &text);
                panic!("{problem} after {}", ctx());
            }
        }
        if g % 100 == 99 {
            eprintln!(
                "level {level}, seed {seed}: {} gestures, {} faces, worst gesture {worst:.3} s",
                g + 1,
                surface.face_count()
            );
        }
    }
    let end = surface.to_mesh();
    println!(
        "level {level} (L_max {edge_max}), seed {seed}: {gestures} gestures ({refused} refused by the library), {} faces at the end, \
         worst gesture {worst:.3} s, worst {:.2} µs per moved vertex, worst {:.2} µs per vertex moved or edge \
         split, collapsed or flipped, volume {:.4} of the start; closed, manifold, \
         finite and free of crossings after every gesture; {edge_failures} gestures left an edge outside [L_min/20, L_max]; \
         {holding} gestures held vertices back; in all {total:?}",
        end.faces().len(),
        worst_per_vertex * 1e6,
        worst_per_work * 1e6,
        measure::volume(&end) / measure::volume(&start)
    );
    assert_eq!(edge_failures, 0, "gestures that left an edge outside [L_min/20, L_max] in a step's support");
    Session { gestures: gestures - refused, faces: end.faces().len(), worst, worst_per_work, holding, total }
}

/// The supports of the steps of `f` (one box for an unstepped map; none
/// where a step has no support).
fn step_supports(f: &dyn Deformation) -> Vec<spacewarp::Aabb> {
    match f.as_stepped() {
        Some(s) => (0..s.step_count()).filter_map(|k| s.step(k)).flat_map(step_supports).collect(),
        None => f.support().into_iter().collect(),
    }
}

/// The first of the checks that `surface` fails, if any: the edge lengths are
/// checked in each of the `supports` (the steps' supports: where the surface
/// adapts).
fn failed_check(surface: &AdaptiveMesh, supports: &[spacewarp::Aabb], edge_max: f64, edge_min: f64) -> Option<String> {
    if let Err(e) = surface.check_indices() {
        return Some(e);
    }
    let out = surface.to_mesh();
    let topo = out.topology();
    if !(topo.is_closed() && topo.is_manifold(&out)) {
        return Some("not closed and manifold".into());
    }
    if !out.positions().iter().all(|p| p.is_finite()) {
        return Some("NaN".into());
    }
    let crossings = measure::self_intersections(&out);
    if crossings > 0 {
        return Some(format!("{crossings} pairs of faces intersecting"));
    }
    supports.iter().flat_map(|b| surface.edge_lengths(Some(b))).find_map(|l| {
        (l > edge_max * 1.000_001)
            .then(|| format!("edge {l} > L_max"))
            .or_else(|| (l < edge_min / 20.0).then(|| format!("edge {l} < L_min/20")))
    })
}

/// The gesture again from `before`, step by step: where the first check fails.
fn first_failing_step(before: &AdaptiveMesh, f: &dyn Deformation, edge_max: f64, edge_min: f64) -> String {
    fn steps<'a>(d: &'a dyn Deformation, out: &mut Vec<&'a dyn Deformation>) {
        match d.as_stepped() {
            Some(s) => (0..s.step_count()).filter_map(|k| s.step(k)).for_each(|x| steps(x, out)),
            None => out.push(d),
        }
    }
    let mut all = Vec::new();
    steps(f, &mut all);
    let mut s = before.clone();
    let mut edge_first = None;
    for (k, step) in all.iter().enumerate() {
        // The smallest det J of the step over the surface's vertices before it
        // (≤ 0 where the smooth map itself folds).
        let mesh = s.to_mesh();
        let det = mesh.positions().iter().map(|p| step.jacobian(*p).determinant()).fold(f64::INFINITY, f64::min);
        // The vertices moved by the step with no splits or collapses: whether
        // the move alone makes faces cross.
        let by_move =
            spacewarp_mesh::Mesh::new(mesh.positions().iter().map(|p| step.apply(*p)).collect(), mesh.faces().to_vec())
                .map_or(0, |m| measure::self_intersections(&m));
        if by_move > 0 && std::env::var("SOAK_PAIRS").is_ok() {
            describe_pairs(&mesh, *step);
        }
        s.step(*step);
        if let Some(what) = failed_check(&s, &step.support().into_iter().collect::<Vec<_>>(), edge_max, edge_min) {
            let found = format!(
                "its step {k} of {} ({what}; smallest det J of the step at the vertices {det:.3}; \
                 the move alone makes {by_move} pairs cross)",
                all.len()
            );
            // An edge out of bounds leaves the surface valid: the replay goes
            // on to the step that breaks it, if one does.
            if !what.starts_with("edge") {
                let edge = edge_first.map(|e| format!("; an edge out of bounds before, at {e}")).unwrap_or_default();
                return format!(", first at {found}{edge}");
            }
            edge_first.get_or_insert(found);
        }
    }
    let last: Vec<spacewarp::Aabb> = all.iter().filter_map(|s| s.support()).collect();
    let edge = edge_first.map(|e| format!("; an edge out of bounds first at {e}")).unwrap_or_default();
    format!(", in no step alone (after them all: {:?}){edge}", failed_check(&s, &last, edge_max, edge_min))
}

/// With `SOAK_DUMP=DIR`: the surface before a failing gesture (a PLY file
/// with normals) and the gesture's recipe, which `SOAK_REPLAY=DIR` replays
/// alone (`soak_replay`), in seconds instead of the session's minutes.
fn dump(before: &AdaptiveMesh, recipe: &str) {
    let Ok(dir) = std::env::var("SOAK_DUMP") else { return };
    let dir = std::path::Path::new(&dir);
    std::fs::create_dir_all(dir).unwrap();
    spacewarp_mesh::io::write(&before.to_mesh(), &dir.join("before.ply"), spacewarp_mesh::io::WriteOptions::default())
        .unwrap();
    std::fs::write(dir.join("gesture.toml"), recipe).unwrap();
    std::fs::write(dir.join("params.txt"), format!("{:?}", before.params())).unwrap();
    eprintln!("the surface before the gesture and its recipe are in {}", dir.display());
}

/// Replays a gesture dumped by a failing session (see [`dump`]) with the
/// diagnostics of [`first_failing_step`]; `SOAK_EDGE_MAX` gives the
/// session's L_max (0.1 for the coarse session, 0.06 for the fine one).
#[test]
#[ignore = "replays a dumped gesture: SOAK_REPLAY=DIR"]
fn soak_replay() {
    let dir = std::env::var("SOAK_REPLAY").expect("SOAK_REPLAY=DIR names a gesture dumped by SOAK_DUMP");
    let dir = std::path::Path::new(&dir);
    let edge_max = env("SOAK_EDGE_MAX", 0.1);
    let mesh = spacewarp_mesh::io::read(&dir.join("before.ply")).unwrap();
    let params = AdaptiveParams::new(edge_max);
    let before = AdaptiveMesh::new(&mesh, params).unwrap();
    let text = std::fs::read_to_string(dir.join("gesture.toml")).unwrap();
    let f = Recipe::from_toml(&text).unwrap().build().unwrap();
    eprintln!("{} faces before{}", before.face_count(), first_failing_step(&before, &f, edge_max, params.edge_min));
}

/// The environment variable `name` parsed, or `default`.
fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// `SOAK_SESSIONS` sessions of `SOAK_GESTURES` gestures each (by default
/// `sessions` of `gestures`), each from the start sphere, with the seeds from
/// `SOAK_SEED` (or `seed`) on, one after another; then a summary of them all.
fn sessions(level: u32, edge_max: f64, seed: u64, sessions: u64, gestures: usize) {
    let (sessions, gestures, seed) =
        (env("SOAK_SESSIONS", sessions), env("SOAK_GESTURES", gestures), env("SOAK_SEED", seed));
    let all: Vec<Session> = (seed..seed + sessions).map(|s| soak(level, edge_max, gestures, s)).collect();
    let faces = |pick: fn(usize, usize) -> usize| all.iter().map(|s| s.faces).reduce(pick).unwrap_or(0);
    let mut total = spacewarp_mesh::adaptive::AdaptiveStats::default();
    all.iter().for_each(|s| total += s.total);
    println!(
        "level {level}, seeds {seed} to {}: {} gestures checked in {sessions} sessions, all checks passed after each; \
         {} to {} faces at the sessions' ends, worst gesture {:.3} s, worst {:.2} µs per vertex moved or edge split, \
         collapsed or flipped, {} gestures held vertices back; in all {total:?}",
        seed + sessions - 1,
        all.iter().map(|s| s.gestures).sum::<usize>(),
        faces(usize::min),
        faces(usize::max),
        all.iter().map(|s| s.worst).fold(0.0, f64::max),
        all.iter().map(|s| s.worst_per_work).fold(0.0, f64::max) * 1e6,
        all.iter().map(|s| s.holding).sum::<usize>(),
    );
}

#[test]
#[ignore = "an hour or more: run by scripts/soak.sh"]
fn soak_on_a_fine_sphere() {
    sessions(4, 0.06, 1, 10, 100);
}

#[test]
#[ignore = "an hour or more: run by scripts/soak.sh"]
fn soak_on_a_coarse_sphere() {
    sessions(1, 0.1, 1, 20, 50);
}

/// Prints the pairs of faces that the move of `step` alone makes cross: how
/// many vertices they share, and their shapes before the move.
fn describe_pairs(mesh: &spacewarp_mesh::Mesh, step: &dyn Deformation) {
    use rstar::{primitives::GeomWithData, primitives::Rectangle, RTree, AABB};
    let moved: Vec<DVec3> = mesh.positions().iter().map(|p| step.apply(*p)).collect();
    let tri = |ps: &[DVec3], f: usize| mesh.faces()[f].map(|v| ps[v as usize]);
    let envelope =
        |t: [DVec3; 3]| AABB::from_corners(t[0].min(t[1]).min(t[2]).to_array(), t[0].max(t[1]).max(t[2]).to_array());
    let shape = |t: [DVec3; 3]| {
        let e = [(t[1] - t[0]).length(), (t[2] - t[1]).length(), (t[0] - t[2]).length()];
        let area = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
        let longest = e.iter().copied().fold(0.0, f64::max);
        format!("edges {:.4}/{:.4}/{:.4} height {:.5}", e[0], e[1], e[2], 2.0 * area / longest)
    };
    let tree = RTree::bulk_load(
        (0..mesh.faces().len())
            .map(|f| {
                let b = envelope(tri(&moved, f));
                GeomWithData::new(Rectangle::from_corners(b.lower(), b.upper()), f)
            })
            .collect(),
    );
    let mut shown = 0;
    for f in 0..mesh.faces().len() {
        if shown >= 12 || mesh.faces()[f].iter().all(|&v| moved[v as usize] == mesh.positions()[v as usize]) {
            continue;
        }
        for g in tree.locate_in_envelope_intersecting(&envelope(tri(&moved, f))) {
            let g = g.data;
            if g == f || !measure::faces_meet(mesh.faces()[f], tri(&moved, f), mesh.faces()[g], tri(&moved, g)) {
                continue;
            }
            let shared = mesh.faces()[f].iter().filter(|v| mesh.faces()[g].contains(v)).count();
            let (tf, tg) = (tri(mesh.positions(), f), tri(mesh.positions(), g));
            // An upper bound of their distance before the move: the nearest
            // corner of one to the other (≥ the true distance).
            let gap = tf
                .iter()
                .map(|&p| (closest_on_triangle(p, tg).0 - p).length())
                .chain(tg.iter().map(|&p| (closest_on_triangle(p, tf).0 - p).length()))
                .fold(f64::INFINITY, f64::min);
            eprintln!(
                "  pair {f} {g}: {shared} shared; apart by at most {gap:.2e} before; before: {} | {}; moved by {:.4}",
                shape(tf),
                shape(tg),
                mesh.faces()[f]
                    .iter()
                    .map(|&v| (moved[v as usize] - mesh.positions()[v as usize]).length())
                    .fold(0.0, f64::max)
            );
            shown += 1;
        }
    }
}
