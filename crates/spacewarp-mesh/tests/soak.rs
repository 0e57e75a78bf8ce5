//! The adaptive surface under a long modeling session (survey §3): random
//! gestures — sweepers translating, rotating and scaling ball and ellipsoid
//! tools, swirling pulls, mirrored simultaneous tools, tools smaller and
//! larger than the shape — on a fine and on a coarse start sphere, checking
//! after every gesture that the surface is closed, manifold, free of
//! self-intersections and of NaN, and that every edge inside a step's
//! support is within [L_min/20, L_max].
//!
//! Ignored by default (minutes); `scripts/soak.sh [GESTURES]` runs it in
//! release mode and prints the figures. `SOAK_SEED` picks another random
//! session, `SOAK_VERBOSE=1` prints every gesture's splits, collapses and
//! flips. A failure names the gesture, its recipe, and the step of the
//! gesture after which the check first fails.
//!
//! `SOAK_KEEP_GOING=1` counts the gestures that leave an edge outside the
//! bounds (the surface is still valid) and goes on, failing at the end.
//!
//! Where it stands: neither session reaches 1 000 gestures yet. The coarse
//! one made faces cross after 13 to 24 gestures (seeds 3–6) until degenerate
//! faces were collapsed and slivers flipped, and after 41 to 58 since (seed
//! 2: 42). Since splits stay off nearby sheets it goes to 147 gestures with
//! seed 2, but only to 44 with seed 3 (was 41). The fine one made faces cross
//! after 38 gestures, and no longer does in 100 (447 184 faces at the end).
//! Most crossings were made by refinement. The two left come under the
//! rotation of a ball larger than a third of the shape. Splits, collapses and
//! flips are all tested against nearby faces, so those crossings most
//! probably come from a step's move. Edges below L_min/20 are left in a few
//! gestures of each session (6 of 147 coarse, 7 of 100 fine), where every
//! collapse is refused by its checks.
//!
//! Since faces that share a vertex or an edge are checked too (they must not
//! meet beyond it, nor lie folded on each other), by this test and by the
//! adaptive surface's splits and collapses, the coarse session's first
//! crossing comes at gesture 52 with seed 3 (44 before, with the laxer
//! check) and at gesture 122 with seed 2 (147 before): again a ball of
//! radius 1.38 rotating, at its first step. With seed 2, 21 of the first
//! 121 gestures left an edge below L_min/20. The fine session (seed 1) is
//! free of crossings after each of its 100 gestures (131 338 faces at the
//! end, worst gesture 14.4 s, 1 gesture with an edge below L_min/20); its
//! first 22 gestures are the same as without the new checks, which refuse a
//! few splits and collapses from gesture 23 on, and the sessions diverge.
//!
//! Then a step splits first the long edges that it bends (so that large faces
//! are not bent by a move they cannot follow: seed 3's gesture 52 was a
//! swirling pull whose move alone made 9 pairs cross), tiny edges whose
//! collapse was refused are tried again after the flips, and tiny edges
//! outside a step's support are collapsed where the step's work reaches
//! them (a split's new vertex can lie outside the support). Seed 3 now first
//! makes faces cross at gesture 85 (73 with the splits before the move
//! alone, 85 too without the collapses outside the support), with a tiny
//! edge left in 1 of its 84 gestures before (4 of 72 before the retries); seed 2 at gesture 122 again, with none left in its
//! 121 gestures before (21 of 121 before these changes). With the retries
//! but not the collapses outside the support, seed 2 went past gesture 164
//! with no crossing (10 of them left a tiny edge): the sessions diverge
//! (a gesture is placed at a vertex picked by its index, so one more
//! collapse moves every later gesture), and one session's gesture count
//! says little about one change. Both
//! crossings are made by the move alone, under the rotation of a ball
//! (radius 1.38 and 1.69), where det J is 1.000 at the vertices: a face
//! whose edges are near L_max, moved by twice L_max in one step, passes
//! through a nearby sheet (seed 3, step 7 of 10), or a thin face (height
//! 0.004) through the faces around it (seed 2, step 3 of 13). The smooth map does not fold there;
//! the flat faces do, where another sheet lies closer than the faces'
//! distance from the curved image. The fine session (seed 1) is free of
//! crossings after each of its 100 gestures (310 358 faces at the end, 131 338
//! before, but in another session from gesture 10 on; 1 gesture left an edge below L_min/20; worst gesture 159 s, 32 steps
//! with 260 k splits and 245 k collapses, 67 µs per moved vertex, run beside
//! CI and another session on the 2 cores).
//!
//! Then a step whose move makes faces meet is undone, the faces split and
//! the move made again (up to ten rounds), a split before a move falls back
//! to the edge's middle where its curve point would cross a sheet, and tiny
//! edges that the link condition keeps are lengthened by moving an end along
//! the surface. The gestures that broke seeds 3 (85) and 2 (122) now pass
//! with nothing out of bounds, replayed alone from their dumps, and so do
//! the two gestures that left tiny edges in them. In new sessions (one
//! thread each, beside each other and CI), seed 2 passed 146 gestures (0 to
//! 145), past its old crossing, with no edge out of bounds after any of them
//! (300 838 faces, worst gesture 122 s, worst 259 µs per moved vertex; 41
//! moves redone in 13 gestures, 5 vertices relaxed; stopped there, its
//! gestures taking minutes); seed 3 passed 86 (0 to 85) with no edge out of
//! bounds (194 026 faces, worst gesture 56 s) and made faces cross at
//! gesture 86 (see below); seed 4 passed 103 (0 to 102) with nothing out of
//! bounds (237 626 faces, worst gesture 25 s, 124 µs per moved vertex;
//! stopped there). The fine session (seed 1) passes all its checks
//! after each of its 100 gestures with no edge out of bounds in any (243 694
//! faces at the end, worst gesture 164 s, worst 178 µs per moved vertex; 17
//! moves redone in 4 gestures; 19 minutes), and so does seed 2's (177 528
//! faces, worst gesture 29 s, 121 µs per moved vertex; 7 minutes); fine
//! seed 3 passed 118 (0 to 117) with no edge out of bounds (238 602 faces
//! at gesture 100, 427 414 at 117; worst gesture 327 s, 18 steps moving
//! 3.4·10⁶ vertices, worst 120 µs per moved vertex; 7 moves redone in 5
//! gestures, 1 vertex relaxed; stopped there, beside CI). Coarse seed 3's
//! gesture 86: a ball translating
//! in one step compresses the space (det J down to 0.39 over the tool; the
//! smooth map folds nothing) where two sheets lie within 1.2·10⁻³
//! (L_min/40) of each other before it; the ten rounds refine the faces there
//! down to the refinement's floor (L_min/20) and a face of 0.01 still meets a
//! fan of faces of 0.003 to 0.005, all moved by 0.14 within 0.004 of each
//! other. Where sheets come that close (repeated compressions narrow a gap
//! by their det J each time), faces at the floor cannot follow the map: the
//! surface would need collision handling, which the survey's surface does
//! not have and this one does not add. 1 000 gestures are out of reach of a
//! session: the coarse sessions' surfaces grow to 2·10⁵ faces by gesture
//! 100, where a gesture takes 1 to 120 s on one thread.
//!
//! Then the adaptive surface handles collisions: a move that still makes
//! faces meet after its ten rounds is held back part of the way where the
//! faces meet (see the adaptive surface's doc), edges at held vertices are
//! split and collapsed at their middles, and a step that takes a vertex
//! beyond the grid's reach or stretches an edge past 1024 L_max stops the
//! refinement with an error. Coarse seed 3's gesture 86 then holds 1 098
//! vertices back, and the session passed 118 gestures (0 to 117) with
//! nothing out of bounds after any (377 256 faces at gesture 117; vertices
//! held in gestures 86 and 115; worst gesture 662 s, gesture 115, whose
//! hold-back then tested every face its step moved at each try: it now tests
//! only the faces at held vertices, 3.6 times faster on gesture 86; stopped
//! there). Fine sessions of 100 gestures each, seeds 1 to 6, all passed
//! (177 528 to 565 474 faces at the end, worst gesture 22 to 238 s, no
//! vertex held, no edge out of bounds), and seed 7 passed 81 before it was
//! stopped: 681 fine gestures in all, one thread each, two sessions beside
//! each other. 1 000 gestures in one session are still out of reach: the
//! surfaces grow by about 2·10³ faces a gesture, and gestures on 3–6·10⁵
//! faces take minutes.
//!
//! Tools for a failure: `SOAK_DUMP=DIR` writes the surface before the failing
//! gesture (a PLY file of doubles, with normals), its recipe and the
//! parameters; `SOAK_REPLAY=DIR cargo test --release -p spacewarp-mesh --test
//! soak -- --ignored --nocapture soak_replay` replays that gesture alone, in
//! seconds to a minute, with the same diagnosis (the failure reproduces to
//! the last digit); `SOAK_PAIRS=1` lists the pairs of faces that a step's
//! move makes cross, with their shapes before it and how far they moved.

use glam::DVec3;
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
                .map(|&p| point_triangle_distance(p, tg))
                .chain(tg.iter().map(|&p| point_triangle_distance(p, tf)))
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

/// The distance from `p` to the closed triangle `t` (its nearest point by
/// the regions of the triangle's vertices, edges and face).
fn point_triangle_distance(p: DVec3, t: [DVec3; 3]) -> f64 {
    let [a, b, c] = t;
    let n = (b - a).cross(c - a);
    let segment = |u: DVec3, v: DVec3| {
        let d = v - u;
        let s = if d.length_squared() > 0.0 { ((p - u).dot(d) / d.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        (p - (u + d * s)).length()
    };
    let edges = segment(a, b).min(segment(b, c)).min(segment(c, a));
    if n.length_squared() == 0.0 {
        return edges;
    }
    // Inside the prism over the face: the distance to its plane.
    let q = p - n * ((p - a).dot(n) / n.length_squared());
    let inside = [(a, b), (b, c), (c, a)].iter().all(|&(u, v)| (v - u).cross(q - u).dot(n) >= 0.0);
    if inside {
        (p - q).length()
    } else {
        edges
    }
}
