//! The browser front end (`web/build.sh` builds it): eframe's web runner on
//! the page's canvas, files through the page, and a small hook for the page's
//! scripts.
//!
//! Files: the page's file input (`#spacewarp-open`, which the File menu's
//! Open… clicks) and files dropped on the canvas are read asynchronously
//! into an inbox that [`App`] empties every frame; saving a session or
//! exporting a mesh hands the bytes to the browser as a download.
//!
//! The hook: `sw_state()` (a JSON summary: counts, the mesh's
//! [`spacewarp_mesh::measure::fingerprint`], the history, the frame times of the last
//! drag), `sw_positions()`, `sw_faces()` and `sw_session()`, which the page
//! gathers as `window.spacewarp`. The end-to-end test (`web/test/`) compares
//! them with the native replay of the saved session.

use crate::{App, Options};
use eframe::egui;
use std::cell::RefCell;
use std::sync::Arc;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;

/// A file read by the page: its name and bytes, or why it could not be read.
type Delivery = (String, Result<Vec<u8>, String>);

/// What the hook reports: updated by [`publish`] after every frame.
#[derive(Default)]
struct Published {
    ready: bool,
    revision: Option<(u64, u64)>,
    /// Counts the publications of a changed session.
    publications: u64,
    positions: Vec<f64>,
    faces: Vec<u32>,
    hash: String,
    session: String,
    gestures: usize,
    unsaved: bool,
    error: String,
    message: String,
    /// The frame times (ms, CPU) of the drag in progress or the last one.
    drag_frames: Vec<f64>,
    dragging: bool,
    /// The viewport's rectangle in CSS pixels: x, y, width, height.
    viewport: [f32; 4],
    renderer: String,
    /// Whether the page offers to restore the work of a tab closed unsaved.
    offers_restore: bool,
}

thread_local! {
    static INBOX: RefCell<Vec<Delivery>> = const { RefCell::new(Vec::new()) };
    static COMMANDS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
    static CONTEXT: RefCell<Option<egui::Context>> = const { RefCell::new(None) };
    static STATE: RefCell<Published> = RefCell::new(Published::default());
}

/// Starts the modeler on the page's canvas `#spacewarp-canvas`. The start
/// sphere's level comes from the address's `?level=N` (1–7; default 5).
pub fn start() {
    wasm_bindgen_futures::spawn_local(async {
        let Some(document) = web_sys::window().and_then(|w| w.document()) else { return };
        let Some(canvas) = document
            .get_element_by_id("spacewarp-canvas")
            .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
        else {
            status(&document, "this page has no canvas #spacewarp-canvas");
            return;
        };
        // The recovery file is kept in the page's storage (crate::store).
        let recovery = Some(std::path::PathBuf::from("recovery.toml"));
        let options = Options { open: None, recovery, settings: None, level: level_from_address(), orbit_frames: None };
        let started = eframe::WebRunner::new()
            .start(canvas, eframe::WebOptions::default(), Box::new(|cc| Ok(Box::new(App::new(cc, options)))))
            .await;
        match started {
            Ok(()) => {
                if let Some(e) = document.get_element_by_id("spacewarp-loading") {
                    e.remove();
                }
            }
            Err(e) => status(&document, &format!("the modeler could not start: {e:?}")),
        }
    });
}

fn status(document: &web_sys::Document, text: &str) {
    if let Some(e) = document.get_element_by_id("spacewarp-loading") {
        e.set_text_content(Some(text));
    }
    web_sys::console::error_1(&text.into());
}

fn level_from_address() -> u32 {
    let search = web_sys::window().and_then(|w| w.location().search().ok()).unwrap_or_default();
    search
        .trim_start_matches('?')
        .split('&')
        .find_map(|kv| kv.strip_prefix("level="))
        .and_then(|v| v.parse::<u32>().ok())
        .filter(|l| (1..=7).contains(l))
        .unwrap_or(5)
}

/// Connects the page's file input to the inbox; `ctx` is repainted when a file arrives.
pub(crate) fn install(ctx: &egui::Context) {
    CONTEXT.with(|c| *c.borrow_mut() = Some(ctx.clone()));
    let Some(input) = file_input() else { return };
    let on_change = Closure::<dyn FnMut()>::new(move || {
        let Some(input) = file_input() else { return };
        if let Some(files) = input.files() {
            for i in 0..files.length() {
                if let Some(file) = files.get(i) {
                    read_file(file);
                }
            }
        }
        // The same file chosen again is a new change.
        input.set_value("");
    });
    input.set_onchange(Some(on_change.as_ref().unchecked_ref()));
    on_change.forget();
}

/// The page's file input, made (hidden) if the page has none.
fn file_input() -> Option<web_sys::HtmlInputElement> {
    let document = web_sys::window()?.document()?;
    if let Some(e) = document.get_element_by_id("spacewarp-open") {
        return e.dyn_into().ok();
    }
    let input: web_sys::HtmlInputElement = document.create_element("input").ok()?.dyn_into().ok()?;
    input.set_type("file");
    input.set_id("spacewarp-open");
    input.set_accept(".obj,.ply,.stl,.off,.glb,.gltf,.toml");
    input.set_hidden(true);
    document.body()?.append_child(&input).ok()?;
    Some(input)
}

fn read_file(file: web_sys::File) {
    wasm_bindgen_futures::spawn_local(async move {
        let name = file.name();
        let bytes = wasm_bindgen_futures::JsFuture::from(file.array_buffer())
            .await
            .map(|buffer| js_sys::Uint8Array::new(&buffer).to_vec())
            .map_err(|e| format!("{name}: cannot read: {e:?}"));
        deliver(name, bytes);
    });
}

/// Reads a file dropped on the canvas into the inbox.
pub(crate) fn read_dropped(file: Arc<dyn egui::DroppedFile>) {
    wasm_bindgen_futures::spawn_local(async move {
        let name = file.path().display().to_string();
        let bytes = file.bytes_async().await.map_err(|e| format!("{name}: cannot read: {e}"));
        deliver(name, bytes);
    });
}

fn deliver(name: String, bytes: Result<Vec<u8>, String>) {
    INBOX.with(|i| i.borrow_mut().push((name, bytes)));
    repaint();
}

fn repaint() {
    CONTEXT.with(|c| {
        if let Some(ctx) = c.borrow().as_ref() {
            ctx.request_repaint();
        }
    });
}

/// Queues a command for the next frame: `save` (the session, downloaded),
/// `undo`, `redo`, `frame` (frame all), `adaptive:on` or `adaptive:off` (for
/// the next new sphere), `new` or `new:LEVEL` (a new sphere),
/// `recipe:TEXT` (applies the recipe TEXT as the recipe panel does) or
/// `export:EXT` (the mesh, downloaded as `obj`, `ply`, `stl`, `off` or `glb`).
#[wasm_bindgen]
pub fn sw_command(command: &str) {
    COMMANDS.with(|c| c.borrow_mut().push(command.to_string()));
    repaint();
}

/// The commands sent since the last call.
pub(crate) fn take_commands() -> Vec<String> {
    COMMANDS.with(|c| std::mem::take(&mut *c.borrow_mut()))
}

/// The files read since the last call.
pub(crate) fn take_inbox() -> Vec<Delivery> {
    INBOX.with(|i| std::mem::take(&mut *i.borrow_mut()))
}

/// Opens the browser's file chooser (the page's file input).
pub(crate) fn pick_file() {
    if let Some(input) = file_input() {
        input.click();
    }
}

/// Hands `bytes` to the browser as the download `name`.
///
/// # Errors
/// The browser refused to make the blob or its address.
pub(crate) fn download(name: &str, bytes: &[u8], mime: &str) -> Result<(), String> {
    let fail = |e: JsValue| format!("{name}: the browser refused the download: {e:?}");
    let document = web_sys::window().and_then(|w| w.document()).ok_or("no document")?;
    let parts = js_sys::Array::of1(&js_sys::Uint8Array::from(bytes));
    let options = web_sys::BlobPropertyBag::new();
    options.set_type(mime);
    let blob = web_sys::Blob::new_with_u8_array_sequence_and_options(&parts, &options).map_err(fail)?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(fail)?;
    let anchor: web_sys::HtmlAnchorElement =
        document.create_element("a").map_err(fail)?.dyn_into().map_err(|_| "not an anchor")?;
    anchor.set_href(&url);
    anchor.set_download(name);
    let body = document.body().ok_or("no body")?;
    body.append_child(&anchor).map_err(fail)?;
    anchor.click();
    anchor.remove();
    // The download has started from the address; free it a little later.
    let revoke = Closure::once_into_js(move || {
        let _ = web_sys::Url::revoke_object_url(&url);
    });
    if let Some(w) = web_sys::window() {
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(revoke.unchecked_ref(), 10_000);
    }
    Ok(())
}

/// Updates what the hook reports; the mesh's arrays only when the session
/// changed and no drag is in progress.
pub(crate) fn publish(app: &App, frame_ms: f64) {
    STATE.with(|s| {
        let mut s = s.borrow_mut();
        s.ready = true;
        let dragging = app.doc.session.dragging();
        if dragging && !s.dragging {
            s.drag_frames.clear();
        }
        if dragging {
            s.drag_frames.push(frame_ms);
        }
        s.dragging = dragging;
        let r = app.view.rect;
        s.viewport = [r.min.x, r.min.y, r.width(), r.height()];
        s.renderer.clone_from(&app.view.renderer);
        s.error = app.status.error.clone().unwrap_or_default();
        s.message.clone_from(&app.status.message);
        s.unsaved = app.doc.session.unsaved();
        s.offers_restore = app.offers_restore();
        // A new session starts its revisions again: the generation tells them apart.
        let revision = Some((app.doc.generation, app.doc.session.revision()));
        if !dragging && s.revision != revision {
            let mesh = app.doc.session.mesh();
            s.positions = mesh.positions().iter().flat_map(|p| p.to_array()).collect();
            s.faces = mesh.faces().iter().flatten().copied().collect();
            s.hash = format!("{:016x}", spacewarp_mesh::measure::fingerprint(mesh));
            s.session = app.doc.session.to_toml(None).unwrap_or_else(|e| format!("# {e}"));
            s.gestures = app.doc.session.entries().len();
            s.revision = revision;
            s.publications += 1;
        }
    });
}

/// The hook's summary, as JSON.
#[wasm_bindgen]
#[must_use]
pub fn sw_state() -> String {
    STATE.with(|s| {
        let s = s.borrow();
        serde_json::json!({
            "ready": s.ready,
            "vertices": s.positions.len() / 3,
            "faces": s.faces.len() / 3,
            "hash": s.hash,
            "gestures": s.gestures,
            "publication": s.publications,
            "unsaved": s.unsaved,
            "error": s.error,
            "message": s.message,
            "dragging": s.dragging,
            "drag_frames_ms": s.drag_frames,
            "viewport": s.viewport,
            "renderer": s.renderer,
            "offers_restore": s.offers_restore,
        })
        .to_string()
    })
}

/// The mesh's vertex positions, x y z per vertex.
#[wasm_bindgen]
#[must_use]
pub fn sw_positions() -> Vec<f64> {
    STATE.with(|s| s.borrow().positions.clone())
}

/// The mesh's triangles, three vertex indices each.
#[wasm_bindgen]
#[must_use]
pub fn sw_faces() -> Vec<u32> {
    STATE.with(|s| s.borrow().faces.clone())
}

/// The session as its TOML text (what Save session downloads).
#[wasm_bindgen]
#[must_use]
pub fn sw_session() -> String {
    STATE.with(|s| s.borrow().session.clone())
}
