//! Rendering tests of the viewport: they need a wgpu adapter (a GPU, or
//! Mesa's lavapipe on a machine without one), so they run with
//! `--features gpu-tests`, which `.ci/run` turns on after installing
//! Debian's `mesa-vulkan-drivers`. Without the feature this file is empty;
//! with it and no adapter, the tests fail rather than skip.
#![cfg(feature = "gpu-tests")]

use eframe::egui::{self, Vec2};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use glam::DVec2;
use spacewarp_modeler::{App, Options};

fn harness(dir: &std::path::Path) -> Harness<'static, App> {
    harness_of(dir, None, 4, Vec2::new(900.0, 600.0))
}

/// The window of `size` on wgpu, on `open` or an icosphere of `level`, its recovery file in `dir`.
fn harness_of(
    dir: &std::path::Path,
    open: Option<std::path::PathBuf>,
    level: u32,
    size: Vec2,
) -> Harness<'static, App> {
    let options =
        Options { open, recovery: Some(dir.join("recovery.toml")), settings: None, level, orbit_frames: None };
    Harness::builder().with_size(size).wgpu().build_eframe(move |cc| App::new(cc, options))
}

fn pixel(img: &image::RgbaImage, x: f32, y: f32, ppp: f32) -> [u8; 4] {
    img.get_pixel((x * ppp) as u32, (y * ppp) as u32).0
}

fn differs(a: [u8; 4], b: [u8; 4]) -> bool {
    a.iter().zip(b).any(|(x, y)| x.abs_diff(y) > 12)
}

#[test]
fn the_viewport_draws_the_shaded_sphere_where_the_camera_projects_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(dir.path());
    h.run();
    let rect = h.get_by_label("Viewport").rect();
    let img = h.render().expect("a wgpu adapter renders the window (install mesa-vulkan-drivers)");
    let ppp = img.width() as f32 / 900.0;
    let background = pixel(&img, rect.min.x + 4.0, rect.max.y - 4.0, ppp);
    let center = pixel(&img, rect.center().x, rect.center().y, ppp);
    assert!(differs(center, background), "the sphere covers the centre: {center:?} vs {background:?}");
    // The silhouette along the horizontal line through the centre spans the projected sphere.
    let app = h.state();
    let size = DVec2::new(f64::from(rect.width()), f64::from(rect.height()));
    let (right, _) = app.camera.right_up();
    let c = app.camera.project(glam::DVec3::ZERO, size).unwrap();
    // The silhouette's half-width: the sphere's tangent cone seen from the eye.
    let d = app.camera.eye().length();
    let tangent = app.camera.eye().normalize() / d + right * (1.0 - 1.0 / (d * d)).sqrt();
    let half = app.camera.project(tangent, size).unwrap().x - c.x;
    let y = rect.min.y + c.y as f32;
    let mut covered = 0.0;
    let mut x = rect.min.x + 1.0;
    while x < rect.max.x - 1.0 {
        if differs(pixel(&img, x, y, ppp), background) {
            covered += 1.0;
        }
        x += 1.0;
    }
    let expected = 2.0 * half;
    assert!((covered - expected).abs() < 0.06 * expected + 6.0, "silhouette {covered} px, expected {expected:.1}");
    // Lit from the eye's side: the centre is brighter than near the rim.
    let rim = pixel(&img, rect.min.x + (c.x - 0.93 * half) as f32, y, ppp);
    let lum = |p: [u8; 4]| u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2]);
    assert!(lum(center) > lum(rim), "centre {center:?} rim {rim:?}");
    // The wireframe overlay changes the picture.
    h.state_mut().settings.wireframe = true;
    h.run();
    let wired = h.render().unwrap();
    assert_ne!(wired.as_raw(), img.as_raw());
}

/// A gesture's frames send the GPU the slots they changed, a small part of
/// the mesh (a tool reaching 5 % of a 40 962-vertex sphere), with the
/// wireframe shown too; and the picture after it is the one that sending
/// the whole mesh gives.
#[test]
fn a_gesture_sends_what_it_changed_and_draws_what_sending_everything_draws() {
    use glam::DVec3;
    use spacewarp_modeler::display::Display;
    use spacewarp_modeler::gesture::{Brush, FrameMotion};
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness_of(dir.path(), None, 6, Vec2::new(900.0, 600.0));
    h.state_mut().settings.wireframe = true;
    h.run();
    let first = h.state().uploads().expect("a wgpu adapter (install mesa-vulkan-drivers)");
    assert_eq!(first.whole, 1, "the first frame sends the mesh");
    let d = h.state().doc.session.display();
    // Vertices, triangles and the wireframe's lines (six indices a triangle).
    let whole = std::mem::size_of_val(d.vertices()) + 3 * std::mem::size_of_val(d.triangles());
    let brush = Brush { radius: 0.2, strength: 1.25, ..Brush::default() };
    let top = DVec3::new(0.3, 0.2, 0.9).normalize();
    h.state_mut().doc.session.begin(&brush, top).unwrap();
    for frame in 0..6 {
        h.state_mut().doc.session.drag(&brush, FrameMotion::Translate(top * 0.012)).unwrap();
        // One frame: a drag keeps the window repainting.
        h.step();
        let u = h.state().uploads().unwrap();
        assert_eq!(u.whole, 1, "frame {frame} sent the whole mesh");
        assert!(u.last * 8 < whole, "frame {frame} sent {} of {whole} bytes", u.last);
    }
    h.state_mut().doc.session.end();
    h.run();
    assert_eq!(h.state().uploads().unwrap().whole, 1, "the release sends nothing whole");
    let followed = h.render().unwrap();
    let app = h.state_mut();
    *app.doc.session.display_mut() = Display::new(&app.doc.session.mesh().clone());
    h.run();
    assert_eq!(h.state().uploads().unwrap().whole, 2);
    let sent = h.render().unwrap();
    let ppp = sent.width() as f32 / 900.0;
    let rect = h.get_by_label("Viewport").rect();
    let (mut differ, mut total) = (0, 0);
    let mut y = rect.min.y + 1.0;
    while y < rect.max.y - 1.0 {
        let mut x = rect.min.x + 1.0;
        while x < rect.max.x - 1.0 {
            total += 1;
            differ += usize::from(differs(pixel(&followed, x, y, ppp), pixel(&sent, x, y, ppp)));
            x += 1.0;
        }
        y += 1.0;
    }
    assert!(differ * 500 <= total, "{differ} of {total} pixels differ");
}

#[test]
fn snapshot_of_an_orthographic_wireframe_view_of_a_gesture() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(dir.path());
    h.run();
    {
        use glam::DVec3;
        use spacewarp_modeler::gesture::{Brush, FrameMotion};
        let app = h.state_mut();
        let brush = Brush { radius: 0.3, ..Brush::default() };
        app.doc.session.begin(&brush, DVec3::new(0.0, 0.0, 1.0)).unwrap();
        for _ in 0..6 {
            app.doc.session.drag(&brush, FrameMotion::Translate(DVec3::new(0.03, 0.0, 0.06))).unwrap();
        }
        app.doc.session.end();
        app.settings.wireframe = true;
        app.camera.ortho = true;
        app.camera.yaw = 0.3;
        app.camera.pitch = 0.2;
    }
    h.run();
    h.mask(egui::Rect::from_min_max(egui::pos2(0.0, 570.0), egui::pos2(900.0, 600.0)));
    h.snapshot("modeler_ortho_wireframe");
}

/// The README's screenshot: `SPACEWARP_SCREENSHOT=docs/modeler.png
/// SPACEWARP_SESSION=fifty.toml cargo test -p spacewarp-modeler --features
/// gpu-tests --test render -- --ignored`.
#[test]
#[ignore = "writes the README's screenshot; run by hand"]
fn screenshot() {
    let dir = tempfile::tempdir().unwrap();
    let open = std::env::var_os("SPACEWARP_SESSION").map(std::path::PathBuf::from);
    let mut h = harness_of(dir.path(), open, 5, Vec2::new(1280.0, 760.0));
    h.run();
    h.state_mut().settings.brush.mirror[0] = true;
    h.state_mut().settings.recipe_panel = true;
    h.run();
    let rect = h.get_by_label("Viewport").rect();
    h.hover_at(rect.center() + Vec2::new(60.0, -70.0));
    h.run();
    let img = h.render().unwrap();
    img.save(std::env::var_os("SPACEWARP_SCREENSHOT").expect("SPACEWARP_SCREENSHOT names the PNG")).unwrap();
}

/// The README's picture of the catalogue's tools and a matcap: an
/// inflation, a Twister turn with its anchor pinned, a grab through a
/// painted mask, in wax with the curvature tint. `SPACEWARP_SCREENSHOT=docs/modeler_tools.png cargo test
/// -p spacewarp-modeler --features gpu-tests --test render -- --ignored screenshot_of_the_tools`.
#[test]
#[ignore = "writes the README's screenshot; run by hand"]
fn screenshot_of_the_tools() {
    use eframe::egui::{Event, Modifiers, PointerButton, Pos2};
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness_of(dir.path(), None, 5, Vec2::new(1280.0, 760.0));
    h.run();
    let button = |h: &mut Harness<'static, App>, at: Pos2, pressed: bool, m: Modifiers| {
        h.event_modifiers(Event::PointerButton { pos: at, button: PointerButton::Primary, pressed, modifiers: m }, m);
        h.step();
    };
    let drag = |h: &mut Harness<'static, App>, from: Pos2, by: Vec2| {
        h.event(Event::PointerMoved(from));
        h.step();
        button(h, from, true, Modifiers::NONE);
        for i in 1..=10 {
            h.event(Event::PointerMoved(from + by * (i as f32 / 10.0)));
            h.step();
        }
        button(h, from + by, false, Modifiers::NONE);
        h.step();
    };
    let rect = h.get_by_label("Viewport").rect();
    h.state_mut().settings.brush.radius = 0.3;
    h.get_by_label("Inflate (I)").click();
    h.run();
    drag(&mut h, rect.center() + Vec2::new(-90.0, -40.0), Vec2::new(0.0, -90.0));
    drag(&mut h, rect.center() + Vec2::new(80.0, 40.0), Vec2::new(0.0, -110.0));
    h.get_by_label("Twister (T)").click();
    h.run();
    let anchor = rect.center() + Vec2::new(110.0, -120.0);
    h.event(Event::PointerMoved(anchor));
    h.step();
    button(&mut h, anchor, true, Modifiers::SHIFT);
    button(&mut h, anchor, false, Modifiers::SHIFT);
    drag(&mut h, rect.center() + Vec2::new(80.0, 40.0), Vec2::new(40.0, -80.0));
    // A mask painted low on the left, then a grab through it: the masked part stays.
    h.get_by_label("Mask (M)").click();
    h.run();
    drag(&mut h, rect.center() + Vec2::new(-110.0, 30.0), Vec2::new(120.0, 20.0));
    h.get_by_label("Grab (G)").click();
    h.run();
    drag(&mut h, rect.center() + Vec2::new(-60.0, 50.0), Vec2::new(-30.0, 100.0));
    h.state_mut().settings.shading = spacewarp_modeler::viewport::Shading {
        material: spacewarp_modeler::viewport::Material::Wax,
        cavity: true,
        flat: false,
    };
    h.hover_at(rect.center() + Vec2::new(-150.0, 150.0));
    h.run();
    let img = h.render().unwrap();
    img.save(std::env::var_os("SPACEWARP_SCREENSHOT").expect("SPACEWARP_SCREENSHOT names the PNG")).unwrap();
}

/// The mask tints what it covers, per pixel as the library folds it: a dab
/// at the point the camera looks at darkens the centre of the picture, an
/// erase over it or an invert takes the tint off there, and the rest of the
/// sphere is drawn as without a mask.
#[test]
fn the_mask_darkens_what_it_covers_and_nothing_else() {
    use spacewarp::mask::{DabSpec, MaskOpSpec};
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(dir.path());
    h.run();
    let rect = h.get_by_label("Viewport").rect();
    let eye = h.state().camera.eye();
    let front = eye.normalize();
    let dab = DabSpec { center: front.to_array(), radius: 0.4, strength: 1.0, hardness: 0.5 };
    let shot = |h: &mut Harness<'static, App>, mask: &[MaskOpSpec]| {
        h.state_mut().doc.session.set_mask(mask).unwrap();
        h.run();
        let img = h.render().expect("a wgpu adapter renders the window");
        let ppp = img.width() as f32 / 900.0;
        let edge = rect.center() + Vec2::new(0.0, rect.height() * 0.18);
        (pixel(&img, rect.center().x, rect.center().y, ppp), pixel(&img, edge.x, edge.y, ppp))
    };
    let lum = |p: [u8; 4]| u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2]);
    let (plain, plain_edge) = shot(&mut h, &[]);
    let (masked, masked_edge) = shot(&mut h, &[MaskOpSpec::Paint(dab)]);
    assert!(lum(masked) + 120 < lum(plain), "the mask darkens its dab: {masked:?} against {plain:?}");
    assert_eq!(masked_edge, plain_edge, "away from the dab the picture is as without a mask");
    let (erased, _) = shot(&mut h, &[MaskOpSpec::Paint(dab), MaskOpSpec::Erase(dab)]);
    assert_eq!(erased, plain, "an erase of the same dab takes the tint off");
    let (inverted, inverted_edge) = shot(&mut h, &[MaskOpSpec::Paint(dab), MaskOpSpec::Invert]);
    assert_eq!(inverted, plain);
    assert!(lum(inverted_edge) < lum(plain_edge), "inverted, the rest is masked");
}

#[test]
fn snapshot_of_the_modeler_window() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(dir.path());
    h.run();
    // The status bar shows the last frame's time, which varies: masked.
    h.mask(egui::Rect::from_min_max(egui::pos2(0.0, 570.0), egui::pos2(900.0, 600.0)));
    h.snapshot("modeler_sphere");
}

/// The matcaps, flat shading and the curvature tint: each changes the
/// picture; the normals' matcap shows the sphere's normal towards the eye
/// at its centre as (½, ½, 1), before the sRGB encoding; the tint lightens a convex shape.
#[test]
fn the_materials_flat_shading_and_the_curvature_tint_draw_what_they_say() {
    use spacewarp_modeler::viewport::{Material, Shading};
    let dir = tempfile::tempdir().unwrap();
    let mut h = harness(dir.path());
    h.run();
    let rect = h.get_by_label("Viewport").rect();
    let shot = |h: &mut Harness<'static, App>, shading: Shading| {
        h.state_mut().settings.shading = shading;
        h.run();
        let img = h.render().expect("a wgpu adapter renders the window");
        let ppp = img.width() as f32 / 900.0;
        (pixel(&img, rect.center().x, rect.center().y, ppp), img)
    };
    let (clay, clay_img) = shot(&mut h, Shading::default());
    let mut seen = vec![clay_img.clone()];
    for material in Material::ALL.into_iter().skip(1) {
        let (center, img) = shot(&mut h, Shading { material, ..Shading::default() });
        assert!(seen.iter().all(|s| s.as_raw() != img.as_raw()), "{material:?} draws a picture of its own");
        seen.push(img);
        if material == Material::Normals {
            // The camera looks at the sphere's centre: there the normal points at the eye,
            // (0, 0, 1), drawn (½, ½, 1): red and green alike, blue full.
            let [r, g, b, _] = center;
            assert!(r.abs_diff(g) <= 4 && b >= 250 && u32::from(b) >= u32::from(r) + 40, "{center:?}");
        }
    }
    let (_, flat) = shot(&mut h, Shading { flat: true, ..Shading::default() });
    assert_ne!(flat.as_raw(), clay_img.as_raw(), "flat shading shows the facets");
    let (tinted, _) = shot(&mut h, Shading { cavity: true, ..Shading::default() });
    let lum = |p: [u8; 4]| u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2]);
    assert!(lum(tinted) > lum(clay) + 20, "a sphere is convex: the tint lightens it ({tinted:?} vs {clay:?})");
}
