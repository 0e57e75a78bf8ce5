//! The modeler driven headless through egui_kittest: controls are found by
//! their AccessKit labels, drags are pointer events on the viewport.

use eframe::egui::{self, Event, Modifiers, PointerButton, Pos2, Vec2};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use glam::DVec3;
use spacewarp::recipe::Recipe;
use spacewarp::Deformation;
use spacewarp_mesh::adaptive::AdaptiveParams;
use spacewarp_mesh::{measure, run, Mesh};
use spacewarp_modeler::{App, Options};
use std::path::Path;

fn harness(options: Options) -> Harness<'static, App> {
    Harness::builder().with_size(Vec2::new(1100.0, 720.0)).build_eframe(move |_cc| App::headless(options))
}

fn sphere_options(level: u32, dir: &Path) -> Options {
    Options { open: None, recovery: Some(dir.join("recovery.toml")), settings: None, level, orbit_frames: None }
}

fn viewport_rect(h: &Harness<'_, App>) -> egui::Rect {
    h.get_by_label("Viewport").rect()
}

/// A left-button drag in `steps` frames from `from` by `by` (points), with `modifiers`.
fn drag(h: &mut Harness<'_, App>, from: Pos2, by: Vec2, steps: usize, modifiers: Modifiers) {
    h.event(Event::PointerMoved(from));
    h.step();
    h.event_modifiers(
        Event::PointerButton { pos: from, button: PointerButton::Primary, pressed: true, modifiers },
        modifiers,
    );
    h.step();
    for i in 1..=steps {
        let p = from + by * (i as f32 / steps as f32);
        h.event_modifiers(Event::PointerMoved(p), modifiers);
        h.step();
    }
    let end = from + by;
    h.event_modifiers(
        Event::PointerButton { pos: end, button: PointerButton::Primary, pressed: false, modifiers },
        modifiers,
    );
    h.step();
    h.step();
}

fn centroid(m: &Mesh) -> DVec3 {
    let (mut sum, mut area) = (DVec3::ZERO, 0.0);
    for f in 0..m.faces().len() {
        let [a, b, c] = m.triangle(f);
        let w = (b - a).cross(c - a).length();
        sum += (a + b + c) / 3.0 * w;
        area += w;
    }
    sum / area
}

fn same(a: &Mesh, b: &Mesh) -> bool {
    a.positions() == b.positions() && a.faces() == b.faces() && a.normals() == b.normals()
}

fn bits(p: DVec3) -> [u64; 3] {
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
}

/// The mesh the command line makes of a session file: `spacewarp apply`'s own functions.
fn cli_replay(path: &Path) -> Mesh {
    let recipe = run::read_recipe(path).unwrap();
    let start = run::start_mesh(recipe.start.as_ref().unwrap(), path.parent().unwrap()).unwrap();
    let params = run::adaptive_params(&recipe, &start, false, None).unwrap();
    run::apply(&start, &recipe, params, || {}).unwrap()
}

#[test]
fn a_grab_moves_the_vertices_near_the_pick_and_leaves_far_ones_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    let before = h.state().doc.session.mesh().clone();
    let rect = viewport_rect(&h);
    let reach = h.state().settings.brush.radius * (1.0 + h.state().settings.brush.strength);
    drag(&mut h, rect.center(), Vec2::new(0.0, -60.0), 8, Modifiers::NONE);
    let app = h.state();
    assert_eq!(app.doc.session.entries().len(), 1, "one gesture, one entry");
    let after = app.doc.session.mesh().clone();
    // The pick point is where the viewport's centre ray meets the sphere: the eye side.
    let eye = app.camera.eye();
    let pick = eye.normalize();
    // The surface near the pick moved up the screen (the camera's up vector): the area-weighted
    // centroid moves along the drag, not across it.
    let (right, up) = app.camera.right_up();
    let shift = centroid(&after) - centroid(&before);
    assert!(shift.dot(up) > 1e-3 && shift.dot(up) > 3.0 * shift.dot(right).abs(), "centroid moved by {shift}");
    let after_set: std::collections::HashSet<[u64; 3]> = after.positions().iter().map(|p| bits(*p)).collect();
    let mut far = 0;
    for p in before.positions() {
        if (*p - pick).length() > reach + 0.6 {
            far += 1;
            assert!(after_set.contains(&bits(*p)), "far vertex {p} moved");
        }
    }
    assert!(far > 100, "{far}");
}

#[test]
fn undo_restores_the_mesh_bit_for_bit_and_redo_reapplies_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    let start = h.state().doc.session.mesh().clone();
    let rect = viewport_rect(&h);
    drag(&mut h, rect.center(), Vec2::new(40.0, -50.0), 6, Modifiers::NONE);
    let one = h.state().doc.session.mesh().clone();
    drag(&mut h, rect.center() + Vec2::new(-30.0, 20.0), Vec2::new(-30.0, 30.0), 6, Modifiers::NONE);
    let two = h.state().doc.session.mesh().clone();
    assert!(!same(&start, &one) && !same(&one, &two));
    h.get_by_label("Undo").click();
    h.run();
    assert!(same(h.state().doc.session.mesh(), &one), "undo restores the first gesture's mesh");
    h.key_press_modifiers(Modifiers::COMMAND, egui::Key::Z);
    h.run();
    assert!(same(h.state().doc.session.mesh(), &start), "Ctrl-Z restores the sphere");
    assert_eq!(h.state().doc.session.entries().len(), 0);
    h.get_by_label("Redo").click();
    h.run();
    assert!(same(h.state().doc.session.mesh(), &one));
    h.key_press_modifiers(Modifiers::COMMAND | Modifiers::SHIFT, egui::Key::Z);
    h.run();
    assert!(same(h.state().doc.session.mesh(), &two), "redo re-applies the second gesture");
    assert_eq!(h.state().doc.session.entries().len(), 2);
}

/// The largest distance from a vertex's mirror image (x → −x) to the nearest vertex.
fn asymmetry(m: &Mesh) -> f64 {
    let mut worst: f64 = 0.0;
    for p in m.positions() {
        let q = DVec3::new(-p.x, p.y, p.z);
        let d = m.positions().iter().map(|r| (*r - q).length()).fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
    }
    worst
}

/// Mirror X: the tool's image moves with it (eq. 59–62). On the plain
/// surface the mesh stays symmetric to 1e-12. The adaptive surface splits
/// and collapses edges in the order of their indices, which the mirror does
/// not preserve, so there the shape is symmetric only up to its sampling
/// (L_max); the map itself is symmetric either way.
#[test]
fn mirror_x_gives_a_symmetric_mesh() {
    for adaptive in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let mut h = harness(sphere_options(3, dir.path()));
        h.run();
        if !adaptive {
            h.get_by_label("Adaptive surface").click();
            h.run();
        }
        assert_eq!(h.state().doc.session.adaptive().is_some(), adaptive);
        h.get_by_label("Mirror X").click();
        h.run();
        assert!(h.state().settings.brush.mirror[0]);
        let rect = viewport_rect(&h);
        drag(&mut h, rect.center() + Vec2::new(50.0, -20.0), Vec2::new(30.0, -40.0), 6, Modifiers::NONE);
        drag(&mut h, rect.center() + Vec2::new(-40.0, 30.0), Vec2::new(0.0, 40.0), 6, Modifiers::NONE);
        let m = h.state().doc.session.mesh().clone();
        assert_eq!(h.state().doc.session.entries().len(), 2);
        let sphere = spacewarp_mesh::primitives::icosphere(1.0, 3);
        assert!((measure::volume(&m) - measure::volume(&sphere)).abs() > 1e-3, "the gestures changed the shape");
        let worst = asymmetry(&m);
        match h.state().doc.session.adaptive() {
            None => assert!(worst <= 1e-12, "the mirror image of some vertex is {worst} from the nearest vertex"),
            Some(a) => assert!(worst <= a.edge_max, "asymmetry {worst} beyond the sampling {}", a.edge_max),
        }
    }
}

#[test]
fn a_saved_session_replays_identically_through_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    let rect = viewport_rect(&h);
    for (i, tool) in
        ["Grab (G)", "Rotate (R)", "Scale (S)", "Pull (P)", "Inflate (I)", "Twister (T)"].into_iter().enumerate()
    {
        h.get_by_label(tool).click();
        h.run();
        let off = Vec2::new(25.0 * i as f32 - 40.0, 15.0 - 10.0 * i as f32);
        drag(&mut h, rect.center() + off, Vec2::new(35.0, -25.0), 5, Modifiers::NONE);
    }
    // Grab along the normal, with Ctrl.
    h.get_by_label("Grab (G)").click();
    h.run();
    drag(&mut h, rect.center(), Vec2::new(0.0, -30.0), 4, Modifiers::CTRL);
    assert_eq!(h.state().doc.session.entries().len(), 7);
    // Save through the menu and the in-app file browser.
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Save session as…").click();
    h.run();
    let path = dir.path().join("session.toml");
    h.get_by_label("File name").focus();
    h.run();
    h.key_press_modifiers(Modifiers::COMMAND, egui::Key::A);
    h.get_by_label("File name").type_text(path.to_str().unwrap());
    h.run();
    h.get_by_label("Save").click();
    h.run();
    assert!(path.exists(), "saved: {:?}", h.state().status.error);
    assert!(!h.state().doc.session.unsaved());
    let replayed = cli_replay(&path);
    let shown = h.state().doc.session.mesh();
    assert_eq!(replayed.positions(), shown.positions(), "vertex arrays");
    assert_eq!(replayed.faces(), shown.faces(), "face arrays");
    // Opening the session replays it too.
    let reopened = spacewarp_modeler::Session::open_session(&path).unwrap();
    assert_eq!(reopened.mesh().positions(), shown.positions());
}

#[test]
fn a_bad_file_shows_its_error_and_keeps_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nv 0 1 nope\nf 1 2 3\n").unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    let rect = viewport_rect(&h);
    drag(&mut h, rect.center(), Vec2::new(0.0, -40.0), 5, Modifiers::NONE);
    let before = h.state().doc.session.mesh().clone();
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Open…").click();
    h.run();
    h.get_by_label("File name").focus();
    h.run();
    h.get_by_label("File name").type_text(bad.to_str().unwrap());
    h.run();
    h.get_by_label("Open").click();
    h.run();
    let error = h.state().status.error.clone().expect("an error is shown");
    assert!(error.contains("bad.obj") && error.contains('3'), "names the file and the line: {error}");
    assert!(h.query_all_by_label_contains("bad.obj").next().is_some(), "the error is in the window");
    assert!(same(h.state().doc.session.mesh(), &before), "the current mesh is kept");
    assert_eq!(h.state().doc.session.entries().len(), 1, "and its gesture");
    // The error is a toast over the viewport: the viewport keeps its size, the
    // whole text goes to the log, and Dismiss takes the toast away.
    h.run();
    assert_eq!(viewport_rect(&h), rect, "the error did not resize the viewport");
    assert!(h.state().status.log.iter().any(|l| l.contains("bad.obj")), "logged: {:?}", h.state().status.log);
    h.get_by_label("Dismiss").click();
    h.run();
    assert!(h.state().status.error.is_none());
    assert_eq!(viewport_rect(&h), rect);
    h.get_by_label_contains("Messages (").click();
    h.run();
    assert!(h.state().status.log_open);
    // Dismissed, the error is nowhere but in the Messages window.
    assert!(h.query_all_by_label_contains("bad.obj").next().is_some(), "the Messages window shows the error");
}

#[test]
fn an_invalid_recipe_in_the_panel_shows_its_field_path_and_a_valid_one_applies() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    h.get_by_label("Recipe panel").click();
    h.run();
    h.state_mut().recipe.text = "[[deform]]\nkind = \"sweeper\"\ntool = { shape = \"ball\", center = [0.0, 0.0, 1.0], radius = -0.2 }\nmotion = { translate = [0.0, 0.0, 0.5] }\n".into();
    h.run();
    assert!(
        h.query_by_label_contains("deform[0].tool.radius").is_some(),
        "field path shown: {:?}",
        h.state().recipe_problem()
    );
    // Broken syntax: a line and column, no crash; typing into it keeps the app alive.
    h.get_by_label("Recipe TOML").focus();
    h.get_by_label("Recipe TOML").type_text("[[[ nonsense");
    h.run();
    assert!(h.state().recipe_problem().is_some_and(|p| p.contains("line")));
    h.state_mut().recipe.text = spacewarp_modeler::app::EXAMPLE_RECIPE.into();
    h.run();
    let before = h.state().doc.session.mesh().clone();
    h.get_by_label("Apply recipe").click();
    h.run();
    assert_eq!(h.state().doc.session.entries().len(), 1);
    assert!(!same(&before, h.state().doc.session.mesh()));
}

#[test]
fn a_session_killed_mid_way_is_restored_from_its_recovery_file() {
    let dir = tempfile::tempdir().unwrap();
    // A long scripted session, replayed by the real program, which autosaves after every gesture; killed mid-way.
    let session = dir.path().join("long.toml");
    spacewarp_modeler::replay::scripted(4, 40, 12, false, 7).unwrap().save(&session).unwrap();
    let recovery = dir.path().join("recovery.toml");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_spacewarp-modeler"))
        .arg("--replay")
        .arg(&session)
        .arg("--recovery")
        .arg(&recovery)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let full = Recipe::from_toml(&std::fs::read_to_string(&session).unwrap()).unwrap();
    loop {
        let n = std::fs::read_to_string(&recovery)
            .ok()
            .and_then(|t| Recipe::from_toml(&t).ok())
            .map_or(0, |r| r.deform.len());
        if n >= 3 || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    let saved = Recipe::from_toml(&std::fs::read_to_string(&recovery).unwrap()).unwrap();
    let k = saved.deform.len();
    assert!(k >= 3, "{k}");
    assert!(k < full.deform.len() || status.success(), "killed mid-way: {k} of {}", full.deform.len());
    assert_eq!(saved.deform[..], full.deform[..k], "every gesture before the kill, as it was");
    // The next start offers to restore it; restoring gives the mesh of those gestures.
    let mut h =
        harness(Options { open: None, recovery: Some(recovery.clone()), settings: None, level: 3, orbit_frames: None });
    h.run();
    assert!(h.state().offers_restore());
    h.get_by_label("Restore").click();
    h.run();
    assert_eq!(h.state().doc.session.entries().len(), k);
    let expected = cli_replay(&recovery);
    assert_eq!(h.state().doc.session.mesh().positions(), expected.positions());
    // The work is in no file of the user's yet, and its gestures can be undone, one by one.
    assert!(h.state().doc.session.unsaved());
    assert_eq!(h.state().doc.session.history(), (k, 0));
    h.get_by_label("Undo").click();
    h.run();
    let shorter = Recipe { deform: saved.deform[..k - 1].to_vec(), ..saved.clone() };
    let path = dir.path().join("shorter.toml");
    std::fs::write(&path, shorter.to_toml().unwrap()).unwrap();
    assert_eq!(
        h.state().doc.session.mesh().positions(),
        cli_replay(&path).positions(),
        "undo: the mesh of k − 1 gestures"
    );
}

/// Saves the session as `name` in `dir`; the command line replays it to the
/// mesh shown, bit for bit, and the mesh has no self-intersection.
fn replays_exactly_and_cleanly(h: &mut Harness<'_, App>, dir: &Path, name: &str) {
    let path = dir.join(name);
    h.state_mut().save_session(&path);
    let shown = h.state().doc.session.mesh().clone();
    let replayed = cli_replay(&path);
    assert_eq!(replayed.positions(), shown.positions(), "{name}: vertex arrays");
    assert_eq!(replayed.faces(), shown.faces(), "{name}: face arrays");
    assert_eq!(measure::self_intersections(&shown), 0, "{name}: no self-intersection");
}

/// Undo gives `before` back bit for bit, redo the mesh again.
fn undo_and_redo_hold(h: &mut Harness<'_, App>, before: &Mesh) {
    let after = h.state().doc.session.mesh().clone();
    h.get_by_label("Undo").click();
    h.run();
    assert!(same(h.state().doc.session.mesh(), before), "undo restores the mesh before the gesture");
    h.get_by_label("Redo").click();
    h.run();
    assert!(same(h.state().doc.session.mesh(), &after), "redo gives the gesture's mesh again");
}

/// The window on an icosphere of level 3, the tool `label` chosen with a
/// radius of `radius` world units.
fn with_tool(dir: &Path, label: &str, radius: f64) -> Harness<'static, App> {
    let mut h = harness(sphere_options(3, dir));
    h.run();
    h.get_by_label(label).click();
    h.run();
    h.state_mut().settings.screen_radius = None;
    h.state_mut().settings.brush.radius = radius;
    h
}

/// A click at `at` with `modifiers`.
fn click(h: &mut Harness<'_, App>, at: Pos2, modifiers: Modifiers) {
    h.event(Event::PointerMoved(at));
    h.step();
    for pressed in [true, false] {
        h.event_modifiers(
            Event::PointerButton { pos: at, button: PointerButton::Primary, pressed, modifiers },
            modifiers,
        );
        h.step();
    }
    h.step();
}

/// The children of the session's last gesture.
fn last_gesture(app: &App) -> Vec<spacewarp::recipe::Spec> {
    match app.doc.session.entries().last() {
        Some(spacewarp::recipe::Spec::Compose(c)) => c.children.clone(),
        e => panic!("the last entry is no gesture: {e:?}"),
    }
}

/// Inflation (eq. 4) preserves volume everywhere but at its centre, which
/// lies inside the shape: the shape gains the frames' tools' volumes. A drag
/// down deflates; undo restores the mesh bit for bit; with the mirror each
/// frame inflates the tool and its image; the command line replays it all.
#[test]
fn an_inflation_adds_its_tools_volume_mirrors_undoes_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    h.get_by_label("Inflate (I)").click();
    h.run();
    let rect = viewport_rect(&h);
    let v0 = measure::volume(h.state().doc.session.mesh());
    drag(&mut h, rect.center(), Vec2::new(0.0, -50.0), 6, Modifiers::NONE);
    let children = last_gesture(h.state());
    assert!(children.len() >= 5, "one inflation a frame: {}", children.len());
    let gained: f64 = children
        .iter()
        .map(|s| match s {
            spacewarp::recipe::Spec::Inflate(i) => {
                assert!(!i.inverse);
                match i.tool {
                    spacewarp::point::InflateTool::Sphere { radius } => {
                        4.0 / 3.0 * std::f64::consts::PI * spacewarp::math::real::powi(radius, 3)
                    }
                    t => panic!("{t:?}"),
                }
            }
            s => panic!("{s:?}"),
        })
        .sum();
    let one = h.state().doc.session.mesh().clone();
    let dv = measure::volume(&one) - v0;
    assert!(gained > 0.01 && (dv - gained).abs() <= 0.03 * gained, "volume gained {dv}, tools' volumes {gained}");
    // Deflating (a drag down) takes volume off.
    drag(&mut h, rect.center() + Vec2::new(60.0, 20.0), Vec2::new(0.0, 30.0), 4, Modifiers::NONE);
    assert!(measure::volume(h.state().doc.session.mesh()) < measure::volume(&one));
    h.get_by_label("Undo").click();
    h.run();
    assert!(same(h.state().doc.session.mesh(), &one), "undo restores the inflated mesh");
    h.get_by_label("Mirror X").click();
    h.run();
    drag(&mut h, rect.center() + Vec2::new(50.0, -20.0), Vec2::new(0.0, -40.0), 5, Modifiers::NONE);
    assert_eq!(last_gesture(h.state()).len() % 2, 0, "each frame inflates the tool and its image");
    replays_exactly_and_cleanly(&mut h, dir.path(), "inflate.toml");
}

/// The Twister: a Shift-click pins an anchor, a drag turns the frame at the
/// tool; every entry mixes the tool's and the anchor's twists by the
/// two-point constraint, so the anchor stays exactly where it is.
#[test]
fn the_twister_keeps_its_shift_clicked_anchor_still_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = with_tool(dir.path(), "Twister (T)", 0.3);
    let rect = viewport_rect(&h);
    click(&mut h, rect.center() + Vec2::new(70.0, 0.0), Modifiers::SHIFT);
    let anchor = h.state().settings.brush.anchor.expect("Shift-click pinned the anchor");
    let before = h.state().doc.session.mesh().clone();
    drag(&mut h, rect.center() - Vec2::new(20.0, 0.0), Vec2::new(60.0, 10.0), 6, Modifiers::NONE);
    let children = last_gesture(h.state());
    assert!(!children.is_empty());
    let mut p = anchor;
    for s in &children {
        let spacewarp::recipe::Spec::Twister(t) = s else { panic!("{s:?}") };
        assert!(t.constrained && t.twists.len() == 2, "the tool's twist and the anchor's, constrained");
        p = s.build().unwrap().apply(p);
    }
    assert!((p - anchor).length() < 1e-12, "the anchor went from {anchor} to {p}");
    let after = h.state().doc.session.mesh().clone();
    assert!(!same(&before, &after), "the drag turned the surface");
    // Shift-click on the anchor unpins it.
    click(&mut h, rect.center() + Vec2::new(70.0, 0.0), Modifiers::SHIFT);
    assert_eq!(h.state().settings.brush.anchor, None);
    undo_and_redo_hold(&mut h, &before);
    replays_exactly_and_cleanly(&mut h, dir.path(), "twister.toml");
}

/// The session of the README: 50 gestures made by scripted drags through the
/// harness, each tool in turn, saved, replayed by the command line, free of
/// self-intersections; and 50 pulls, which keep the volume.
#[test]
fn fifty_scripted_gestures_replay_exactly_and_pulls_keep_the_volume() {
    for pull_only in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let mut h = harness(sphere_options(4, dir.path()));
        h.run();
        h.state_mut().settings.brush.radius = 0.18;
        let rect = viewport_rect(&h);
        let tools = ["Grab (G)", "Rotate (R)", "Scale (S)", "Pull (P)"];
        let mut rng = spacewarp_modeler::replay::Rng::new(11);
        let r = rect.height() * 0.25;
        for g in 0..50 {
            let tool = if pull_only { "Pull (P)" } else { tools[g % 4] };
            h.get_by_label(tool).click();
            h.run();
            let a = std::f32::consts::TAU * rng.uniform() as f32;
            let from = rect.center() + Vec2::new(a.cos(), a.sin()) * r * rng.uniform() as f32;
            let by = Vec2::new(a.cos(), a.sin()) * 24.0;
            drag(&mut h, from, by, 4, Modifiers::NONE);
            // Turn the shape now and then, so that the gestures go all around it.
            if g % 5 == 4 {
                h.state_mut().camera.yaw += 1.3;
                h.state_mut().camera.pitch = 0.8 * (rng.uniform() - 0.5);
                h.run();
            }
        }
        assert_eq!(h.state().doc.session.entries().len(), 50, "every drag made a gesture");
        let path = dir.path().join("fifty.toml");
        h.state_mut().save_session(&path);
        let shown = h.state().doc.session.mesh().clone();
        let replayed = cli_replay(&path);
        assert_eq!(replayed.positions(), shown.positions());
        assert_eq!(replayed.faces(), shown.faces());
        assert_eq!(measure::self_intersections(&shown), 0, "no self-intersection (pull only: {pull_only})");
        if pull_only {
            let v = h.state().doc.session.relative_volume();
            assert!((v - 1.0).abs() <= 1e-3, "volume {v}");
        }
        if std::env::var_os("SPACEWARP_KEEP_SESSION").is_some() {
            let keep =
                Path::new(env!("CARGO_TARGET_TMPDIR")).join(if pull_only { "fifty_pulls.toml" } else { "fifty.toml" });
            std::fs::copy(&path, keep).unwrap();
        }
        let _ = AdaptiveParams::new(1.0);
    }
}

#[test]
fn the_wheel_zooms_a_right_drag_orbits_and_a_trackpad_orbits() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(2, dir.path()));
    h.run();
    let c = viewport_rect(&h).center();
    h.event(Event::PointerMoved(c));
    let d0 = h.state().camera.distance;
    let wheel = |source| Event::MouseWheel {
        unit: egui::MouseWheelUnit::Line,
        delta: Vec2::new(0.0, 3.0),
        phase: egui::TouchPhase::Move,
        source,
        modifiers: Modifiers::NONE,
    };
    h.event(wheel(egui::MouseWheelSource::Wheel));
    h.run();
    assert!(h.state().camera.distance < d0, "wheel up zooms in");
    let yaw = h.state().camera.yaw;
    h.event(Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: Vec2::new(30.0, 0.0),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Trackpad,
        modifiers: Modifiers::NONE,
    });
    h.run();
    assert!(h.state().camera.yaw != yaw, "two fingers orbit");
    let yaw = h.state().camera.yaw;
    h.event(Event::PointerButton {
        pos: c,
        button: PointerButton::Secondary,
        pressed: true,
        modifiers: Modifiers::NONE,
    });
    h.step();
    for i in 1..=5 {
        h.event(Event::PointerMoved(c + Vec2::new(12.0 * i as f32, 0.0)));
        h.step();
    }
    h.event(Event::PointerButton {
        pos: c + Vec2::new(60.0, 0.0),
        button: PointerButton::Secondary,
        pressed: false,
        modifiers: Modifiers::NONE,
    });
    h.run();
    assert!(h.state().camera.yaw != yaw, "a right-drag orbits");
    assert_eq!(h.state().doc.session.entries().len(), 0, "and does not model");
    // F frames all: the sphere's box again.
    h.state_mut().camera.distance = 50.0;
    h.key_press(egui::Key::F);
    h.run();
    assert!((h.state().camera.distance - d0).abs() < 1e-9, "framed again: {} vs {d0}", h.state().camera.distance);
}

#[test]
fn quitting_with_unsaved_work_asks_first() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(2, dir.path()));
    h.run();
    let rect = viewport_rect(&h);
    drag(&mut h, rect.center(), Vec2::new(0.0, -30.0), 4, Modifiers::NONE);
    assert!(h.state().doc.session.unsaved());
    assert!(dir.path().join("recovery.toml").exists(), "autosaved after the gesture");
    h.input_mut().viewports.entry(egui::ViewportId::ROOT).or_default().events.push(egui::ViewportEvent::Close);
    h.run();
    assert!(h.state().asking_to_quit());
    h.get_by_label("Cancel").click();
    h.run();
    assert!(!h.state().asking_to_quit(), "cancel keeps the window");
    h.input_mut().viewports.entry(egui::ViewportId::ROOT).or_default().events.push(egui::ViewportEvent::Close);
    h.run();
    h.get_by_label("Quit without saving").click();
    h.run();
    assert!(!dir.path().join("recovery.toml").exists(), "work knowingly dropped leaves no recovery file");
}

#[test]
fn a_radius_in_screen_pixels_becomes_world_units_where_the_cursor_meets_the_surface() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    h.get_by_label("Radius in screen pixels").click();
    h.run();
    let rect = viewport_rect(&h);
    h.hover_at(rect.center());
    h.run();
    let px = h.state().settings.screen_radius.expect("screen radius on");
    let app = h.state();
    let hit_depth = app.camera.eye().length() - 1.0;
    let per_px = app.camera.world_per_pixel(app.camera.eye().normalize(), f64::from(rect.height()));
    assert!(hit_depth > 0.0);
    assert!(
        (app.settings.brush.radius - px * per_px).abs() < 0.02 * app.settings.brush.radius,
        "{} vs {}",
        app.settings.brush.radius,
        px * per_px
    );
    // Zooming in makes the same pixels fewer world units.
    let r0 = app.settings.brush.radius;
    h.state_mut().camera.distance *= 0.5;
    h.hover_at(rect.center() + Vec2::new(1.0, 0.0));
    h.run();
    assert!(h.state().settings.brush.radius < 0.8 * r0);
}

#[test]
fn a_recipe_file_opens_in_the_recipe_panel_with_its_files_and_applies() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    let recipe = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/recipes/sweeper_mesh.toml");
    h.state_mut().open(&recipe);
    h.run();
    assert!(h.state().settings.recipe_panel, "shown in the recipe panel");
    assert_eq!(h.state().recipe_problem(), None, "its mesh tool is read relative to the recipe");
    assert!(h.query_by_label("valid recipe").is_some());
    let before = h.state().doc.session.mesh().clone();
    h.get_by_label("Apply recipe").click();
    h.run();
    assert_eq!(h.state().doc.session.entries().len(), 1);
    assert!(!same(&before, h.state().doc.session.mesh()));
    // The session stays replayable: the mesh tool is inline in the saved session.
    let path = dir.path().join("s.toml");
    h.state_mut().save_session(&path);
    assert_eq!(cli_replay(&path).positions(), h.state().doc.session.mesh().positions());
}

#[derive(Debug)]
struct Dropped(std::path::PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

#[test]
fn a_dropped_mesh_opens_and_a_dropped_bad_file_keeps_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let cube = dir.path().join("cube.off");
    std::fs::write(
        &cube,
        "OFF\n8 12 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n\
         3 0 2 1\n3 0 3 2\n3 4 5 6\n3 4 6 7\n3 0 1 5\n3 0 5 4\n3 1 2 6\n3 1 6 5\n3 2 3 7\n3 2 7 6\n3 3 0 4\n3 3 4 7\n",
    )
    .unwrap();
    let mut h = harness(sphere_options(2, dir.path()));
    h.run();
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(cube.clone())));
    h.run();
    assert_eq!(h.state().doc.session.mesh().vertex_count(), 8, "{:?}", h.state().status.error);
    let bad = dir.path().join("bad.stl");
    std::fs::write(&bad, "solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0 zero\n").unwrap();
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(bad)));
    h.run();
    assert!(h.state().status.error.as_deref().is_some_and(|e| e.contains("bad.stl")), "{:?}", h.state().status.error);
    assert_eq!(h.state().doc.session.mesh().vertex_count(), 8, "the cube stays");
    // As the browser gives them: a name and bytes, no path.
    h.state_mut().new_sphere();
    let bytes = std::fs::read(&cube).unwrap();
    h.state_mut().open_bytes("cube.off", &bytes);
    assert_eq!(h.state().doc.session.mesh().vertex_count(), 8, "{:?}", h.state().status.error);
    h.state_mut().open_bytes("cube.off", b"OFF\n8 12 0\n0 0 0\n");
    assert!(h.state().status.error.as_deref().is_some_and(|e| e.contains("cube.off")), "{:?}", h.state().status.error);
    assert_eq!(h.state().doc.session.mesh().vertex_count(), 8);
}

#[test]
fn a_session_and_a_recipe_given_as_bytes_open_as_from_their_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    let rect = viewport_rect(&h);
    drag(&mut h, rect.center(), Vec2::new(30.0, -20.0), 4, Modifiers::NONE);
    let path = dir.path().join("s.toml");
    h.state_mut().save_session(&path);
    let modeled = h.state().doc.session.mesh().clone();
    // A session's bytes (the browser's file input gives no path) replay to the same mesh.
    h.state_mut().new_sphere();
    h.state_mut().open_bytes("s.toml", &std::fs::read(&path).unwrap());
    assert_eq!(h.state().doc.session.mesh().positions(), modeled.positions(), "{:?}", h.state().status.error);
    assert_eq!(h.state().doc.session.entries().len(), 1);
    assert!(!h.state().doc.session.unsaved(), "a session just opened is saved");
    // A recipe without [start] goes to the recipe panel; the mesh stays.
    h.state_mut().open_bytes("twist.toml", spacewarp_modeler::app::EXAMPLE_RECIPE.replace("60.0", "45.0").as_bytes());
    assert!(h.state().recipe.text.contains("45.0") && h.state().settings.recipe_panel);
    assert_eq!(h.state().doc.session.mesh().positions(), modeled.positions());
    // A bad session names itself and its line; the mesh stays.
    h.state_mut().open_bytes("broken.toml", b"deform = []\n[start.icosphere]\nlevel = 3\nradius = -1.0\n");
    let e = h.state().status.error.clone().unwrap_or_default();
    assert!(e.contains("broken.toml") && e.contains("radius"), "{e}");
    assert_eq!(h.state().doc.session.mesh().positions(), modeled.positions());
    h.state_mut().open_bytes("latin1.toml", b"# caf\xe9\n");
    assert!(h.state().status.error.as_deref().is_some_and(|e| e.contains("latin1.toml") && e.contains("UTF-8")));
}

/// More than 100 steps of history, each restored bit for bit.
#[test]
fn a_hundred_and_five_undos_return_to_the_sphere_bit_for_bit() {
    use spacewarp_modeler::gesture::{Brush, FrameMotion};
    let mut s = spacewarp_modeler::Session::sphere(2, true).unwrap();
    let mut meshes = vec![s.mesh().clone()];
    let brush = Brush { radius: 0.3, ..Brush::default() };
    let mut rng = spacewarp_modeler::replay::Rng::new(5);
    for _ in 0..105 {
        let d = rng.direction();
        s.begin(&brush, d).unwrap();
        s.drag(&brush, FrameMotion::Translate(d.any_orthonormal_vector() * 0.03 + d * 0.02)).unwrap();
        s.end();
        meshes.push(s.mesh().clone());
    }
    assert_eq!(s.history().0, 105);
    for m in meshes.iter().rev().skip(1) {
        assert!(s.undo());
        assert!(same(s.mesh(), m));
    }
    assert!(!s.undo());
    for m in meshes.iter().skip(1) {
        assert!(s.redo());
        assert!(same(s.mesh(), m));
    }
}

/// Saved, then undone and modeled again to as many gestures: that is unsaved work.
#[test]
fn work_after_an_undo_past_the_save_counts_as_unsaved() {
    use spacewarp_modeler::gesture::{Brush, FrameMotion};
    let dir = tempfile::tempdir().unwrap();
    let mut s = spacewarp_modeler::Session::sphere(2, true).unwrap();
    let brush = Brush::default();
    let gesture = |s: &mut spacewarp_modeler::Session, d: DVec3| {
        s.begin(&brush, d).unwrap();
        s.drag(&brush, FrameMotion::Translate(d * 0.1)).unwrap();
        s.end();
    };
    assert!(!s.unsaved(), "a new sphere has nothing to lose");
    gesture(&mut s, DVec3::Z);
    assert!(s.unsaved());
    s.save(&dir.path().join("s.toml")).unwrap();
    assert!(!s.unsaved());
    assert!(s.undo());
    gesture(&mut s, DVec3::X);
    assert_eq!(s.entries().len(), 1);
    assert!(s.unsaved(), "another gesture than the saved one");
}

/// Every file of the fuzzing corpora (the hostile inputs kept as regressions
/// among them), opened as a user opens a file: one the library refuses shows
/// the library's own message, which names the file, and keeps the mesh; one
/// it reads becomes the mesh, or is refused by name (a point set).
#[test]
fn every_fuzzed_file_is_refused_with_the_librarys_message_or_opened() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    let dir = tempfile::tempdir().unwrap();
    let mut app = App::headless(sphere_options(2, dir.path()));
    let mut refused = 0;
    for format in ["obj", "ply", "stl", "off", "glb", "xyz", "las"] {
        let mut files: Vec<_> = std::fs::read_dir(corpus.join(format)).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        for src in files {
            let stem = src.file_stem().unwrap().to_str().unwrap();
            let path = dir.path().join(format!("{stem}.{format}"));
            std::fs::copy(&src, &path).unwrap();
            app.new_sphere();
            app.status.error = None;
            let before = app.doc.session.mesh().clone();
            app.open(&path);
            let name = path.file_name().unwrap().to_str().unwrap();
            match spacewarp_mesh::io::read(&path) {
                Err(e) => {
                    refused += 1;
                    assert_eq!(app.status.error.as_deref(), Some(e.to_string().as_str()), "{name}");
                    assert!(e.to_string().contains(name), "the message names the file: {e}");
                    assert!(same(app.doc.session.mesh(), &before), "{name}: the mesh is kept");
                }
                Ok(mesh) if mesh.faces().is_empty() => {
                    assert!(
                        app.status.error.as_deref().is_some_and(|e| e.contains(name)),
                        "{name}: {:?}",
                        app.status.error
                    );
                    assert!(same(app.doc.session.mesh(), &before), "{name}: the mesh is kept");
                }
                Ok(mesh) => match &app.status.error {
                    None => assert_eq!(app.doc.session.mesh().positions(), mesh.positions(), "{name}"),
                    Some(e) => {
                        assert!(e.contains(name), "{name}: {e}");
                        assert!(same(app.doc.session.mesh(), &before), "{name}: the mesh is kept");
                    }
                },
            }
        }
    }
    assert!(refused >= 20, "the corpora hold the hostile inputs: {refused} refused");
}

/// A frame that the adaptive surface cannot follow (a taper of 10⁵ after a
/// gentle one: edges stretched past 1024 L_max) drops the drag with the
/// library's message, and keeps the mesh of before the drag and the
/// history.
#[test]
fn a_frame_the_adaptive_surface_cannot_follow_drops_the_drag_and_keeps_the_mesh() {
    let mut s = spacewarp_modeler::Session::sphere(2, true).unwrap();
    let before = s.mesh().clone();
    let history = s.history();
    let taper = |k: f64| {
        Recipe::from_toml(&format!("[[deform]]\nkind = \"taper\"\nscale = [{k}, {k}]\n")).unwrap().deform[0].clone()
    };
    s.begin_labelled("gesture").unwrap();
    assert!(s.frame(vec![taper(1.1)]).unwrap(), "the first frame moves the surface");
    assert!(!same(&s.current_mesh(), &before));
    assert!(same(s.mesh(), &before), "during a drag, the mesh is the one it started from");
    let e = s.frame(vec![taper(1e5)]).unwrap_err().to_string();
    assert!(e.starts_with("the deformation stretched an edge at vertex "), "{e}");
    assert!(!s.dragging(), "the drag is dropped");
    assert!(same(s.mesh(), &before), "the mesh of before the drag is kept");
    assert_eq!(s.history(), history);
}

/// A frame that sends a point to infinity (a taper scaling the plane z = 1 by
/// 10^300, on a mesh with a vertex 10^10 from the axis there) is refused
/// with the library's message, the one the command line, Python and Blender
/// give: the point's index and coordinates. The mesh of before the drag and
/// the history are kept.
#[test]
fn a_frame_that_sends_a_point_to_infinity_is_refused_naming_it() {
    let positions = vec![DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.0, 0.0, 1.0), DVec3::new(1e10, 0.0, 1.0)];
    let mesh = spacewarp_mesh::Mesh::new(positions, vec![[0, 1, 2]]).unwrap();
    let mut s = spacewarp_modeler::Session::from_mesh(mesh, "far.obj", false).unwrap();
    let before = s.mesh().clone();
    let history = s.history();
    let taper =
        Recipe::from_toml("[[deform]]\nkind = \"taper\"\naxis = \"z\"\nrange = [-1.0, 1.0]\nscale = [1.0, 1e300]\n")
            .unwrap()
            .deform[0]
            .clone();
    s.begin_labelled("gesture").unwrap();
    let e = s.frame(vec![taper]).unwrap_err().to_string();
    assert_eq!(
        e,
        "the deformation sent point 2 (counted from 0), at [10000000000, 0, 1], to [inf, 0, 1], which is not finite"
    );
    assert!(!s.dragging(), "the drag is dropped");
    assert!(same(s.mesh(), &before), "the mesh of before the drag is kept");
    assert_eq!(s.history(), history);
}

/// A saved session reopens from its checkpoint: the mesh the replay gives,
/// bit for bit, normals included, and the next gesture gives the same
/// result on both. A checkpoint is what is read (one with the right key and
/// another mesh gives that mesh); one that stands for other gestures, or a
/// damaged one, is passed over and the session replayed.
#[test]
fn a_saved_session_reopens_from_its_checkpoint_and_replays_without_one() {
    use spacewarp_modeler::checkpoint;
    use spacewarp_modeler::gesture::{Brush, FrameMotion};
    use spacewarp_modeler::Session;
    let dir = tempfile::tempdir().unwrap();
    let mut s = spacewarp_modeler::replay::scripted(3, 3, 4, false, 5).unwrap();
    let path = dir.path().join("s.toml");
    s.save(&path).unwrap();
    let ck = checkpoint::path_for(&path);
    assert_eq!(ck, dir.path().join("s.toml.checkpoint"));
    let mut reopened = Session::open_session(&path).unwrap();
    assert!(reopened.opened_from_checkpoint());
    assert!(same(reopened.mesh(), s.mesh()));
    let cli = cli_replay(&path);
    assert_eq!((reopened.mesh().positions(), reopened.mesh().faces()), (cli.positions(), cli.faces()));
    assert_eq!(reopened.to_toml(Some(dir.path())).unwrap(), s.to_toml(Some(dir.path())).unwrap());
    // The display's volume is a sum kept up to date face by face: equal up to rounding.
    assert!((reopened.relative_volume() - s.relative_volume()).abs() < 1e-12);
    assert!(!reopened.unsaved());
    // The next gesture, on the checkpoint's session and on the live one.
    let brush = Brush { radius: 0.3, ..Brush::default() };
    for t in [&mut reopened, &mut s] {
        t.begin(&brush, DVec3::new(0.0, 0.6, 0.8)).unwrap();
        t.drag(&brush, FrameMotion::Translate(DVec3::new(0.0, 0.03, 0.04))).unwrap();
        t.end();
    }
    assert!(same(reopened.mesh(), s.mesh()), "the next gesture agrees");
    // A checkpoint with the right key is read as it is.
    let recipe = run::read_recipe(&path).unwrap();
    let key = checkpoint::key(&recipe, dir.path()).unwrap();
    let other = spacewarp_mesh::primitives::icosphere(1.0, 1);
    checkpoint::write(&ck, key, 1.0, &other).unwrap();
    let read = Session::open_session(&path).unwrap();
    assert!(read.opened_from_checkpoint() && read.mesh().positions() == other.positions());
    // Damaged: replayed.
    std::fs::write(&ck, b"not a checkpoint").unwrap();
    let replayed = Session::open_session(&path).unwrap();
    assert!(!replayed.opened_from_checkpoint());
    assert_eq!(replayed.mesh().positions(), cli_replay(&path).positions());
    // Other gestures (one undone, the file rewritten without its checkpoint): replayed.
    s.save(&path).unwrap();
    s.undo();
    std::fs::write(&path, s.to_toml(Some(dir.path())).unwrap()).unwrap();
    let edited = Session::open_session(&path).unwrap();
    assert!(!edited.opened_from_checkpoint());
    assert!(same(edited.mesh(), s.mesh()));
}

/// What the user set is written at exit and found again at the next start
/// (the tool, the view's switches, the new sphere's level); a settings file
/// that does not parse is named in the status bar and the defaults used.
#[test]
fn settings_set_in_one_run_are_found_in_the_next_and_a_bad_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("config/settings.toml");
    let options =
        |level| Options { open: None, recovery: None, settings: Some(file.clone()), level, orbit_frames: None };
    let mut first = App::headless(options(0));
    assert_eq!(first.doc.session.mesh().vertex_count(), 10 * 4usize.pow(5) + 2, "level 5 by default");
    first.settings.wireframe = true;
    first.settings.level = 3;
    first.settings.brush.kind = spacewarp_modeler::gesture::ToolKind::Rotate;
    first.settings.brush.mirror = [true, false, false];
    first.settings.screen_radius = Some(55.0);
    first.save_settings();
    assert!(first.status.error.is_none(), "{:?}", first.status.error);

    let second = App::headless(options(0));
    assert!(second.status.error.is_none(), "{:?}", second.status.error);
    // (The world radius is fitted to each mesh opened.)
    let mut expected = first.settings.clone();
    expected.brush.radius = second.settings.brush.radius;
    assert_eq!(second.settings, expected);
    assert_eq!(second.doc.session.mesh().vertex_count(), 10 * 4usize.pow(3) + 2, "the level set last time");
    let third = App::headless(options(2));
    assert_eq!(third.doc.session.mesh().vertex_count(), 10 * 4usize.pow(2) + 2, "a level given at start wins");

    std::fs::write(&file, "wireframe = 3\n").unwrap();
    let fourth = App::headless(options(0));
    let e = fourth.status.error.clone().unwrap_or_default();
    assert!(e.contains("settings.toml") && e.contains("line 1"), "{e}");
    let mut defaults = spacewarp_modeler::app::Settings::default();
    defaults.brush.radius = fourth.settings.brush.radius;
    assert_eq!(fourth.settings, defaults);
}

/// A gesture may have its own L_max: its entry records it, the adaptive
/// surface refines to it (a finer gesture makes more vertices than the same
/// one at the table's), the command line replays it bit for bit, and an
/// L_max out of range is refused naming the field.
#[test]
fn a_gesture_with_its_own_detail_refines_to_it_and_replays() {
    use spacewarp::recipe::Spec;
    use spacewarp_modeler::gesture::{Brush, FrameMotion};
    let run = |finer: bool| {
        let mut s = spacewarp_modeler::Session::sphere(3, true).unwrap();
        let table = s.adaptive().unwrap().edge_max;
        let brush = Brush { radius: 0.3, ..Brush::default() };
        for (g, at) in [DVec3::Z, -DVec3::Z].into_iter().enumerate() {
            if g == 1 && finer {
                s.set_gesture_edge_max(Some(table / 3.0));
            }
            s.begin(&brush, at).unwrap();
            for _ in 0..6 {
                s.drag(&brush, FrameMotion::Translate(at * 0.05 + DVec3::X * 0.02)).unwrap();
            }
            s.end();
        }
        (s, table)
    };
    let (coarse, _) = run(false);
    let (mut fine, table) = run(true);
    let edge_max = |s: &spacewarp_modeler::Session, i: usize| match &s.entries()[i] {
        Spec::Compose(c) => c.edge_max,
        e => panic!("{e:?}"),
    };
    assert_eq!((edge_max(&fine, 0), edge_max(&fine, 1)), (None, Some(table / 3.0)));
    assert_eq!(edge_max(&coarse, 1), None);
    assert!(
        fine.mesh().vertex_count() > coarse.mesh().vertex_count() + 50,
        "the finer gesture refined further: {} vs {} vertices",
        fine.mesh().vertex_count(),
        coarse.mesh().vertex_count()
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("detail.toml");
    fine.save(&path).unwrap();
    let replayed = cli_replay(&path);
    assert_eq!(replayed.positions(), fine.mesh().positions());
    assert_eq!(replayed.faces(), fine.mesh().faces());
    let text =
        std::fs::read_to_string(&path).unwrap().replace(&format!("edge_max = {}", table / 3.0), "edge_max = -1.0");
    let e = spacewarp_modeler::Session::open_session_text(&text, "detail.toml", dir.path()).unwrap_err().to_string();
    assert!(e.contains("deform[1]") && e.contains("edge_max"), "{e}");
}

/// A pen's pressure scales the tool as the settings ask: a grab at half
/// pressure, with pressure on the radius, makes tools of half the radius;
/// the falloff chosen goes into every frame's entry.
#[test]
fn pen_pressure_scales_the_tool_and_the_falloff_goes_into_the_entries() {
    use spacewarp::recipe::Spec;
    use spacewarp::tool::ToolSpec;
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(sphere_options(3, dir.path()));
    h.run();
    h.state_mut().settings.pressure = spacewarp_modeler::app::Pressure::Radius;
    h.state_mut().settings.brush.falloff = spacewarp::tool::Profile::Cos2;
    let radius = h.state().settings.brush.radius;
    let rect = viewport_rect(&h);
    let touch = |h: &mut Harness<'_, App>, phase: egui::TouchPhase, pos: Pos2| {
        h.event(Event::Touch { device_id: egui::TouchDeviceId(1), id: egui::TouchId(1), phase, pos, force: Some(0.5) });
    };
    let from = rect.center();
    touch(&mut h, egui::TouchPhase::Start, from);
    h.event(Event::PointerMoved(from));
    h.step();
    h.event(Event::PointerButton {
        pos: from,
        button: PointerButton::Primary,
        pressed: true,
        modifiers: Modifiers::NONE,
    });
    h.step();
    for i in 1..=5 {
        let p = from + Vec2::new(0.0, -8.0 * i as f32);
        touch(&mut h, egui::TouchPhase::Move, p);
        h.event(Event::PointerMoved(p));
        h.step();
    }
    let end = from + Vec2::new(0.0, -40.0);
    h.event(Event::PointerButton {
        pos: end,
        button: PointerButton::Primary,
        pressed: false,
        modifiers: Modifiers::NONE,
    });
    touch(&mut h, egui::TouchPhase::End, end);
    h.step();
    h.step();
    let children = last_gesture(h.state());
    assert!(!children.is_empty());
    for c in &children {
        let Spec::Sweeper(s) = c else { panic!("{c:?}") };
        let ToolSpec::Ball { radius: r, .. } = s.tool else { panic!("{:?}", s.tool) };
        assert!((r - 0.5 * radius).abs() < 1e-12, "half the radius at half pressure: {r} vs {radius}");
        assert_eq!(s.falloff, spacewarp::tool::Profile::Cos2);
    }
    assert_eq!(h.state().settings.brush.radius, radius, "the setting itself is kept");
}

/// The pins tool (scodef, eq. 39–42): a click pins a point, a drag pins
/// another and moves it; every entry keeps the first pin exactly where it
/// is and takes the dragged one exactly where the drag left it. Clear
/// removes them; undo and the command line's replay hold.
#[test]
fn a_pin_stays_and_the_dragged_pin_goes_where_it_is_dragged() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = with_tool(dir.path(), "Pins (C)", 0.6);
    let rect = viewport_rect(&h);
    click(&mut h, rect.center() + Vec2::new(45.0, 0.0), Modifiers::NONE);
    let pins: Vec<(DVec3, f64)> = h.state().settings.brush.pins.iter().collect();
    assert_eq!(pins.len(), 1, "a click pins a point");
    let a = pins[0].0;
    let before = h.state().doc.session.mesh().clone();
    drag(&mut h, rect.center() - Vec2::new(25.0, 0.0), Vec2::new(0.0, -40.0), 5, Modifiers::NONE);
    let pins: Vec<(DVec3, f64)> = h.state().settings.brush.pins.iter().collect();
    assert_eq!(pins.len(), 2, "the drag pinned a second point");
    let children = last_gesture(h.state());
    let spacewarp::recipe::Spec::Scodef(first) = &children[0] else { panic!("{:?}", children[0]) };
    let b = DVec3::new(first.constraints[1][0], first.constraints[1][1], first.constraints[1][2]);
    let (mut pa, mut pb) = (a, b);
    for c in &children {
        assert!(matches!(c, spacewarp::recipe::Spec::Scodef(_)), "{c:?}");
        let f = c.build().unwrap();
        (pa, pb) = (f.apply(pa), f.apply(pb));
    }
    assert!((pa - a).length() < 1e-9, "the pinned point stayed: {a} → {pa}");
    assert!((pb - pins[1].0).length() < 1e-9, "the dragged pin went where the drag left it: {pb} vs {}", pins[1].0);
    assert!((pb - b).length() > 0.05, "and it moved");
    let after = h.state().doc.session.mesh().clone();
    assert!(!same(&before, &after));
    h.get_by_label("Clear pins").click();
    h.run();
    assert!(h.state().settings.brush.pins.is_empty());
    undo_and_redo_hold(&mut h, &before);
    replays_exactly_and_cleanly(&mut h, dir.path(), "pins.toml");
}

/// The wires tool: a Shift-drag draws a wire on the surface, a drag pulls
/// it; each entry takes the wire as it was (R) to the wire pulled (W), the
/// surface's points on R go onto W, and the tool's wire is the last W.
#[test]
fn a_drawn_wire_pulled_takes_the_surface_along() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = with_tool(dir.path(), "Wires (V)", 0.25);
    let rect = viewport_rect(&h);
    drag(&mut h, rect.center() - Vec2::new(70.0, 0.0), Vec2::new(140.0, 0.0), 14, Modifiers::SHIFT);
    assert!(h.state().doc.session.entries().is_empty(), "drawing makes no gesture");
    let drawn: Vec<DVec3> = h.state().settings.brush.wire.points().to_vec();
    assert!(drawn.len() >= 4, "the wire has {} points", drawn.len());
    let before = h.state().doc.session.mesh().clone();
    drag(&mut h, rect.center(), Vec2::new(0.0, -40.0), 5, Modifiers::NONE);
    let children = last_gesture(h.state());
    let mut wire = drawn.clone();
    for c in &children {
        let spacewarp::recipe::Spec::Wires(w) = c else { panic!("{c:?}") };
        let f = c.build().unwrap();
        let reference: Vec<DVec3> = w.wires[0].reference.iter().map(|p| DVec3::from_array(*p)).collect();
        assert_eq!(reference, wire, "each entry starts from the wire as the last left it");
        wire = w.wires[0].wire.iter().map(|p| DVec3::from_array(*p)).collect();
        for (r, to) in reference.iter().zip(&wire) {
            assert!((f.apply(*r) - *to).length() < 1e-9, "a point of R goes onto W");
        }
    }
    assert_eq!(h.state().settings.brush.wire.points(), &wire[..], "the tool's wire is the last W");
    assert!(wire.iter().zip(&drawn).any(|(a, b)| (*a - *b).length() > 0.05), "the wire was pulled");
    let after = h.state().doc.session.mesh().clone();
    assert!(!same(&before, &after));
    undo_and_redo_hold(&mut h, &before);
    replays_exactly_and_cleanly(&mut h, dir.path(), "wires.toml");
}

/// The smoothing brush: a stroke over a pulled bump lowers it, with a small
/// drift of the volume, and moves no vertex outside its dabs; it is one
/// `smooth` entry that the command line replays bit for bit; undo and redo
/// hold; with Mirror X every dab has its mirror image.
#[test]
fn a_smoothing_stroke_lowers_a_bump_moves_nothing_else_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = with_tool(dir.path(), "Grab (G)", 0.25);
    let rect = viewport_rect(&h);
    let peak = |m: &Mesh| m.positions().iter().map(|p| p.length()).fold(0.0, f64::max);
    let r0 = peak(h.state().doc.session.mesh());
    drag(&mut h, rect.center(), Vec2::new(0.0, -40.0), 6, Modifiers::CTRL);
    let before = h.state().doc.session.mesh().clone();
    assert!(peak(&before) > r0 + 0.05, "the grab pulls a bump out: {} → {}", r0, peak(&before));
    h.get_by_label("Smooth (B)").click();
    h.run();
    h.state_mut().settings.brush.radius = 0.4;
    drag(&mut h, rect.center() + Vec2::new(0.0, 20.0), Vec2::new(0.0, -70.0), 10, Modifiers::NONE);
    let after = h.state().doc.session.mesh().clone();
    let Some(spacewarp::recipe::Spec::Smooth(stroke)) = h.state().doc.session.entries().last().cloned() else {
        panic!("the stroke is no smooth entry: {:?}", h.state().doc.session.entries().last());
    };
    assert!(stroke.dabs.len() >= 2, "{} dabs", stroke.dabs.len());
    let centres: Vec<DVec3> = stroke.dabs.iter().map(|d| DVec3::from_array(d.center)).collect();
    assert_eq!(before.faces(), after.faces(), "smoothing keeps the faces");
    let mut moved = 0;
    for (p, q) in before.positions().iter().zip(after.positions()) {
        if centres.iter().all(|c| (*p - *c).length() >= 0.4) {
            assert_eq!(bits(*p), bits(*q), "a vertex outside every dab moved");
        } else {
            moved += usize::from(p != q);
        }
    }
    assert!(moved > 5, "{moved} moved");
    let (p0, p1) = (peak(&before) - r0, peak(&after) - r0);
    assert!(p1 < 0.9 * p0, "the bump's height {p0} → {p1}");
    let drift = measure::volume(&after) / measure::volume(&before) - 1.0;
    assert!(drift.abs() < 0.01, "volume drift {drift}");
    assert_eq!(measure::self_intersections(&after), 0);
    undo_and_redo_hold(&mut h, &before);
    h.get_by_label("Mirror X").click();
    h.run();
    drag(&mut h, rect.center() + Vec2::new(40.0, -20.0), Vec2::new(0.0, 40.0), 5, Modifiers::NONE);
    let Some(spacewarp::recipe::Spec::Smooth(mirrored)) = h.state().doc.session.entries().last().cloned() else {
        panic!("no smooth entry");
    };
    for pair in mirrored.dabs.chunks(2) {
        let [a, b] = pair else { panic!("a dab without its image") };
        assert_eq!([-a.center[0], a.center[1], a.center[2]], b.center);
    }
    replays_exactly_and_cleanly(&mut h, dir.path(), "smooth.toml");
}

/// The mask brush: a stroke paints a mask (one step of the history, no
/// entry); a grab through it leaves every vertex where the mask is 1 where
/// it was, bit for bit, and moves the others; its entry carries the mask
/// and replays bit for bit; invert, grow and clear change the mask as the
/// library says and undo restores it; a saved session reopens with it.
#[test]
fn a_masked_grab_leaves_the_masked_vertices_bit_for_bit_and_replays() {
    for adaptive in [false, true] {
        masked_grab(adaptive);
    }
}

fn masked_grab(adaptive: bool) {
    let dir = tempfile::tempdir().unwrap();
    let mut h = with_tool(dir.path(), "Mask (M)", 0.6);
    h.state_mut().settings.adaptive = adaptive;
    h.state_mut().new_sphere();
    h.run();
    let rect = viewport_rect(&h);
    drag(&mut h, rect.center(), Vec2::new(0.0, -30.0), 4, Modifiers::NONE);
    let mask = h.state().doc.session.mask().to_vec();
    assert!(!mask.is_empty());
    assert!(h.state().doc.session.entries().is_empty(), "a mask stroke is no entry");
    assert_eq!(h.state().doc.session.history(), (1, 0));
    let field = spacewarp::mask::mask_of(&mask).unwrap();
    let before = h.state().doc.session.mesh().clone();
    let held: Vec<DVec3> = before.positions().iter().copied().filter(|p| field.value(*p) == 1.0).collect();
    assert!(held.len() >= 3, "{} vertices under the full mask", held.len());
    h.get_by_label("Grab (G)").click();
    h.run();
    h.state_mut().settings.brush.radius = 0.5;
    drag(&mut h, rect.center(), Vec2::new(60.0, 20.0), 6, Modifiers::NONE);
    let after = h.state().doc.session.mesh().clone();
    let Some(spacewarp::recipe::Spec::Compose(gesture)) = h.state().doc.session.entries().last().cloned() else {
        panic!("no gesture");
    };
    assert_eq!(gesture.mask, mask, "the gesture carries the mask it was made under");
    let now: std::collections::HashSet<[u64; 3]> = after.positions().iter().map(|p| bits(*p)).collect();
    for p in &held {
        assert!(now.contains(&bits(*p)), "adaptive {adaptive}: the masked vertex {p} moved");
    }
    let gone = before.positions().iter().filter(|p| !now.contains(&bits(**p))).count();
    assert!(gone > 10, "the grab moved {gone} vertices");
    replays_exactly_and_cleanly(&mut h, dir.path(), "masked.toml");
    let reopened = spacewarp_modeler::session::Session::open_session(&dir.path().join("masked.toml")).unwrap();
    assert_eq!(reopened.mask(), &mask[..], "a saved session keeps its mask");
    // Invert, grow, clear: each one step, each undone.
    let p = held[0];
    h.get_by_label("Invert").click();
    h.run();
    let inverted = spacewarp::mask::mask_of(h.state().doc.session.mask()).unwrap();
    assert_eq!(inverted.value(p), 0.0);
    h.get_by_label("Undo").click();
    h.run();
    assert_eq!(h.state().doc.session.mask(), &mask[..]);
    assert!(same(h.state().doc.session.mesh(), &after), "undoing a mask edit leaves the mesh");
    h.get_by_label("Grow").click();
    h.run();
    let grown = spacewarp::mask::mask_of(h.state().doc.session.mask()).unwrap();
    let edge = before.positions().iter().copied().find(|q| field.value(*q) > 0.0 && field.value(*q) < 0.5);
    if let Some(q) = edge {
        assert!(grown.value(q) > field.value(q), "growing raises the mask at its edge");
    }
    h.get_by_label("Clear mask").click();
    h.run();
    assert!(h.state().doc.session.mask().is_empty());
    h.get_by_label("Undo").click();
    h.run();
    assert_eq!(spacewarp::mask::mask_of(h.state().doc.session.mask()).unwrap(), grown);
}
