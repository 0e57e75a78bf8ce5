// The browser modeler's end-to-end test: serves web/dist on 127.0.0.1, drives
// Debian's Chromium headless (software WebGL) with playwright-core, models by a
// real mouse drag on the canvas, saves the session as a download and checks
// that the page's mesh is the native replay of that session bit for bit (the
// fingerprint of `spacewarp apply SESSION -o out.ply`'s mesh). Then: undo, a bad
// dropped file (error shown, mesh kept), a good dropped mesh, the session
// reopened through the file input, a mesh export, and a screenshot that must
// show the mesh; last, every example recipe applied in the page against its
// native replay. Prints the load time and the drag's frame times as JSON.
//
// Environment: SPACEWARP_BIN (the native `spacewarp` command; required), CHROMIUM
// (default /usr/bin/chromium), SPACEWARP_WEB_SCREENSHOT (also write the
// screenshot there).

import { chromium } from "playwright-core";
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, readdirSync, writeFileSync, copyFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { serve } from "../serve.mjs";

const here = dirname(fileURLToPath(import.meta.url));
const dist = join(here, "..", "dist");
const native = process.env.SPACEWARP_BIN;
const executablePath = process.env.CHROMIUM || "/usr/bin/chromium";
const work = mkdtempSync(join(tmpdir(), "spacewarp-web-"));
let failures = 0;

function check(ok, what, detail = "") {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}${detail ? `: ${detail}` : ""}`);
  if (!ok) failures += 1;
}

function fatal(message) {
  console.error(`e2e: ${message}`);
  process.exit(1);
}

if (!native) fatal("SPACEWARP_BIN must name the native spacewarp command");

const server = await serve(dist);
const base = `http://127.0.0.1:${server.address().port}`;

// FNV-1a 64 over the positions' bits and the triangles' indices, as
// spacewarp_mesh::measure::fingerprint computes it.
function meshHash(positions, faces) {
  const prime = 0x100000001b3n;
  const mask = (1n << 64n) - 1n;
  let h = 0xcbf29ce484222325n;
  const eat = (bytes) => {
    for (const b of bytes) h = ((h ^ BigInt(b)) * prime) & mask;
  };
  eat(new Uint8Array(new Float64Array(positions).buffer));
  eat(new Uint8Array(new Uint32Array(faces).buffer));
  return h.toString(16).padStart(16, "0");
}

function quantiles(xs) {
  const s = [...xs].sort((a, b) => a - b);
  const q = (p) => (s.length ? s[Math.min(s.length - 1, Math.floor(p * s.length))] : NaN);
  return { n: s.length, p50: +q(0.5).toFixed(2), p95: +q(0.95).toFixed(2), max: +(s.at(-1) ?? NaN).toFixed(2) };
}

// The native replay: `spacewarp apply` on the session (binary PLY keeps every bit), then its fingerprint.
function replayNatively(sessionPath) {
  const ply = join(work, "replay.ply");
  execFileSync(native, ["apply", sessionPath, "-o", ply], { stdio: ["ignore", "ignore", "inherit"] });
  const info = JSON.parse(execFileSync(native, ["info", "--json", ply], { encoding: "utf8" }));
  return { hash: info.fingerprint, vertices: info.vertices, faces: info.faces };
}

const browser = await chromium.launch({
  executablePath,
  headless: true,
  args: [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-default-apps",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
  ],
});
const context = await browser.newContext({ viewport: { width: 1280, height: 800 }, deviceScaleFactor: 1, acceptDownloads: true });
// Whole stacks in the page's errors: a panic's trace shows where it came from.
await context.addInitScript(() => {
  Error.stackTraceLimit = 100;
});
const page = await context.newPage();
const pageErrors = [];
page.on("pageerror", (e) => pageErrors.push(String(e)));
page.on("console", (m) => {
  if (m.type() === "error") pageErrors.push(m.text());
});

const state = () => page.evaluate(() => window.spacewarp.state());
async function until(what, predicate, timeout = 60000) {
  const t0 = Date.now();
  for (;;) {
    const s = await page.evaluate(() => (window.spacewarp ? window.spacewarp.state() : null));
    if (s && predicate(s)) return s;
    if (Date.now() - t0 > timeout) fatal(`timed out waiting for ${what}; last state ${JSON.stringify(s)}; page errors ${pageErrors.join(" | ")}`);
    await page.waitForTimeout(50);
  }
}
const nextFrame = () => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => r())));
async function download(action) {
  const [d] = await Promise.all([page.waitForEvent("download", { timeout: 30000 }), action()]);
  const path = join(work, d.suggestedFilename());
  await d.saveAs(path);
  return { name: d.suggestedFilename(), path, text: readFileSync(path, "utf8") };
}
async function drop(name, text) {
  await page.evaluate(
    ([name, text]) => {
      const dt = new DataTransfer();
      dt.items.add(new File([text], name));
      const canvas = document.getElementById("spacewarp-canvas");
      for (const type of ["dragover", "drop"]) {
        canvas.dispatchEvent(new DragEvent(type, { dataTransfer: dt, bubbles: true, cancelable: true }));
      }
    },
    [name, text],
  );
}

// Load.
const t0 = Date.now();
await page.goto(`${base}/index.html?level=4`);
let s = await until("the modeler to start", (s) => s.ready && s.vertices > 0, 120000);
const loadMs = Date.now() - t0;
check(s.vertices === 2562, "the start sphere (icosphere level 4)", `${s.vertices} vertices`);
const startHash = s.hash;

// The page's frame interval at rest, for comparison with the drag's.
const idle = await page.evaluate(
  () =>
    new Promise((resolve) => {
      const ts = [];
      const tick = (t) => {
        ts.push(t);
        if (ts.length < 31) requestAnimationFrame(tick);
        else resolve(ts.slice(1).map((t, i) => t - ts[i]));
      };
      requestAnimationFrame(tick);
    }),
);

// A grab by a real drag on the canvas, one animation frame per mouse move.
const [vx, vy, vw, vh] = s.viewport;
const cx = vx + vw / 2;
const cy = vy + vh / 2;
await page.evaluate(() => {
  window.__raf = [];
  window.__rafOn = true;
  const tick = (t) => {
    window.__raf.push(t);
    if (window.__rafOn) requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
});
await page.mouse.move(cx - 40, cy + 10);
await nextFrame();
await page.mouse.down();
await nextFrame();
for (let i = 1; i <= 30; i++) {
  await page.mouse.move(cx - 40 + 4 * i, cy + 10 - 2 * i);
  await nextFrame();
}
await page.mouse.up();
const raf = await page.evaluate(() => {
  window.__rafOn = false;
  return window.__raf;
});
s = await until("the gesture to end", (s) => !s.dragging && s.gestures === 1);
check(s.hash !== startHash, "the drag changed the mesh", `${s.vertices} vertices`);
const dragFrames = s.drag_frames_ms;
const rafIntervals = raf.slice(1).map((t, i) => t - raf[i]);
const positions = await page.evaluate(() => Array.from(window.spacewarp.positions()));
const faces = await page.evaluate(() => Array.from(window.spacewarp.faces()));
check(meshHash(positions, faces) === s.hash, "the hook's arrays are the hashed mesh");
check(positions.every(Number.isFinite), "every coordinate is finite");

// A reload mid-session, as a tab closed or crashed unsaved: the page kept the
// session in its storage after the gesture, offers it back, and restores it exactly.
const beforeReload = s.hash;
page.once("dialog", (d) => d.accept()); // the unload warning
await page.reload();
s = await until("the page to offer the unsaved work back", (s) => s.ready && s.offers_restore, 120000);
await page.evaluate(() => window.spacewarp.command("restore"));
s = await until("the restored session", (s) => s.gestures === 1 && !s.offers_restore);
check(s.hash === beforeReload, "a reload mid-session restores the work from the page's storage, bit for bit", s.hash);

// Save (Ctrl+S downloads the session) and replay it natively.
const saved = await download(() => page.keyboard.press("Control+s"));
check(saved.name.endsWith(".toml"), "Ctrl+S downloads the session", saved.name);
check(saved.text === (await page.evaluate(() => window.spacewarp.session())), "the download is the session's text");
const replay = replayNatively(saved.path);
check(
  replay.hash === s.hash && replay.vertices === s.vertices && replay.faces === s.faces,
  "the page's mesh is the native replay of the saved session, bit for bit",
  `page ${s.hash} (${s.vertices} v), native ${replay.hash} (${replay.vertices} v)`,
);
s = await state();
check(!s.unsaved, "the session counts as saved after the download");

// Undo returns to the start, bit for bit.
await page.keyboard.press("Control+z");
s = await until("the undo", (s) => s.gestures === 0);
check(s.hash === startHash, "Ctrl+Z restores the start sphere bit for bit");

// A bad file dropped on the canvas: its error shows, the mesh stays.
await drop("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
s = await until("the bad file's error", (s) => s.error !== "");
check(s.error.includes("bad.obj"), "a bad dropped file's error names it", s.error);
check(s.hash === startHash, "the mesh stays after a bad file");

// A good mesh dropped: an octahedron.
const octahedron =
  "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n" +
  "f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n";
await drop("octahedron.obj", octahedron);
s = await until("the dropped mesh", (s) => s.vertices === 6);
check(s.faces === 8 && s.error === "", "a dropped mesh opens", `${s.vertices} vertices, ${s.faces} faces`);

// The saved session through the file input: the modeled mesh again.
await page.setInputFiles("#spacewarp-open", { name: "session.toml", mimeType: "application/toml", buffer: Buffer.from(saved.text) });
s = await until("the reopened session", (s) => s.gestures === 1);
check(s.hash === replay.hash, "the session reopened from the file input replays to the same mesh", s.hash);

// Export the mesh as OBJ.
const exported = await download(() => page.evaluate(() => window.spacewarp.command("export:obj")));
const objVertices = exported.text.split("\n").filter((l) => l.startsWith("v ")).length;
check(exported.name.endsWith(".obj") && objVertices === s.vertices, "the mesh downloads as OBJ", `${exported.name}, ${objVertices} vertices`);

// The screenshot shows the mesh: its warm colour near the viewport's centre.
await page.evaluate(() => window.spacewarp.command("frame"));
await nextFrame();
await nextFrame();
const shot = join(work, "modeler_web.png");
await page.screenshot({ path: shot });
if (process.env.SPACEWARP_WEB_SCREENSHOT) copyFileSync(shot, process.env.SPACEWARP_WEB_SCREENSHOT);
const pixels = await page.evaluate(
  async ([b64, rect]) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = new OffscreenCanvas(img.width, img.height);
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0);
    const [x, y, w, h] = rect;
    const d = g.getImageData(Math.round(x + w / 2 - 60), Math.round(y + h / 2 - 60), 120, 120).data;
    let mesh = 0;
    let lo = 255;
    let hi = 0;
    for (let i = 0; i < d.length; i += 4) {
      const [r, gg, b] = [d[i], d[i + 1], d[i + 2]];
      // The mesh's base colour (0.80, 0.62, 0.48), lit: red over green over blue.
      if (r > 60 && r > gg && gg > b && r - b > 25) mesh += 1;
      lo = Math.min(lo, r + gg + b);
      hi = Math.max(hi, r + gg + b);
    }
    return { mesh, total: d.length / 4, range: hi - lo };
  },
  [readFileSync(shot).toString("base64"), s.viewport],
);
check(pixels.mesh > 0.5 * pixels.total, "the screenshot shows the mesh at the centre", `${pixels.mesh} of ${pixels.total} pixels in the mesh's colour`);

// Every example recipe, applied in the page to a level-3 sphere, against the
// native replay of the page's session: every kind gives the same bits in
// WebAssembly as natively. (The drag above checks the adaptive surface; here
// it is off, as some example lattices cut the sphere.)
await page.evaluate(() => window.spacewarp.command("adaptive:off"));
const recipes = join(here, "..", "..", "examples", "recipes");
const sweep = { same: [], differ: [], files: [] };
const t1 = Date.now();
for (const file of readdirSync(recipes).filter((f) => f.endsWith(".toml")).sort()) {
  const text = readFileSync(join(recipes, file), "utf8");
  let before = (await state()).publication;
  await page.evaluate(() => window.spacewarp.command("new:3"));
  s = await until(`a new sphere before ${file}`, (s) => s.publication > before);
  before = s.publication;
  await page.evaluate((t) => window.spacewarp.command(`recipe:${t}`), text);
  s = await until(`${file} to apply`, (s) => s.publication > before || s.error !== "", 120000);
  if (s.error !== "") {
    // A recipe that names a mesh or .prm file: the page has no folder to read it from.
    (/^\s*(file|mesh|prm)\s*=|\b(file|mesh|prm)\s*=\s*"/m.test(text) ? sweep.files : sweep.differ).push(`${file}: ${s.error}`);
    continue;
  }
  const path = join(work, `recipe-${file}`);
  writeFileSync(path, await page.evaluate(() => window.spacewarp.session()));
  const r = replayNatively(path);
  (r.hash === s.hash && r.vertices === s.vertices ? sweep.same : sweep.differ).push(
    r.hash === s.hash ? file : `${file}: page ${s.hash} (${s.vertices} v), native ${r.hash} (${r.vertices} v)`,
  );
}
check(
  sweep.differ.length === 0 && sweep.same.length > 40,
  "every example recipe gives the native replay's bits in the page",
  `${sweep.same.length} same, ${sweep.files.length} name files the page cannot read${sweep.differ.length ? `; DIFFER: ${sweep.differ.join(" | ")}` : ""}`,
);
check(pageErrors.length === 0, "no errors on the page", pageErrors.join(" | "));

const report = {
  load_ms: loadMs,
  wasm_start_ms: Math.round(await page.evaluate(() => window.spacewarp.loadMs)),
  drag_cpu_frame_ms: quantiles(dragFrames),
  drag_frame_interval_ms: quantiles(rafIntervals),
  idle_frame_interval_ms: quantiles(idle),
  vertices_after_drag: replay.vertices,
  recipes_same_bits: sweep.same.length,
  recipes_naming_files: sweep.files.map((f) => f.split(":")[0]),
  recipe_sweep_s: Math.round((Date.now() - t1) / 100) / 10,
  renderer: s.renderer,
};
console.log(JSON.stringify(report));
await browser.close();
server.close();
if (failures > 0) fatal(`${failures} check(s) failed`);
console.log("e2e: all checks passed");
