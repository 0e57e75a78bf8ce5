// Serves web/dist on 127.0.0.1: `node web/serve.mjs [PORT]` (default 8000).
// The end-to-end test imports `serve` to do the same on a free port.

import { createServer } from "node:http";
import { readFileSync } from "node:fs";
import { dirname, extname, join, normalize, sep } from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

const types = { ".html": "text/html; charset=utf-8", ".js": "text/javascript", ".wasm": "application/wasm" };

/** Serves `dir` on 127.0.0.1:`port` (0: a free one); resolves to the server once it listens. */
export function serve(dir, port = 0) {
  const root = normalize(dir);
  const server = createServer((req, res) => {
    const path = decodeURIComponent(new URL(req.url, "http://localhost").pathname);
    const file = normalize(join(root, path === "/" ? "index.html" : path));
    if (file !== root && !file.startsWith(root + sep)) {
      res.writeHead(403).end();
      return;
    }
    try {
      const body = readFileSync(file);
      res.writeHead(200, { "Content-Type": types[extname(file)] || "application/octet-stream" }).end(body);
    } catch {
      res.writeHead(404).end();
    }
  });
  return new Promise((resolve, reject) => {
    server.on("error", reject);
    server.listen(port, "127.0.0.1", () => resolve(server));
  });
}

if (import.meta.url === pathToFileURL(process.argv[1]).href) {
  const dist = join(dirname(fileURLToPath(import.meta.url)), "dist");
  const port = Number(process.argv[2] || 8000);
  const server = await serve(dist, port);
  console.log(`spacewarp-modeler: http://127.0.0.1:${server.address().port}/ (Ctrl-C stops)`);
}
