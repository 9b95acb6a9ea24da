// Tiny static file server with HTTP Range support (for Foxglove's remote-file data source).
// usage: node serve.js PORT  ROUTE=DIR [ROUTE=DIR ...]   e.g. /=www /assets=package/assets
const http = require("http"), fs = require("fs"), path = require("path");
const port = Number(process.argv[2] || 8123);
const routes = process.argv.slice(3).map((a) => { const [r, d] = a.split("="); return [r.replace(/\/$/, ""), path.resolve(d)]; })
  .sort((a, b) => b[0].length - a[0].length);
const types = { ".html": "text/html", ".js": "application/javascript", ".wasm": "application/wasm", ".png": "image/png",
  ".ttf": "font/ttf", ".json": "application/json", ".mcap": "application/octet-stream", ".css": "text/css", ".svg": "image/svg+xml" };
http.createServer((req, res) => {
  const url = decodeURIComponent(new URL(req.url, "http://x").pathname);
  let file;
  for (const [r, d] of routes) {
    if (url === r || url.startsWith(r + "/") || r === "") { file = path.join(d, url.slice(r.length)); if (!file.startsWith(d)) file = undefined; break; }
  }
  if (file && fs.existsSync(file) && fs.statSync(file).isDirectory()) file = path.join(file, "index.html");
  if (!file || !fs.existsSync(file)) { res.writeHead(404, { "Access-Control-Allow-Origin": "*" }); res.end("not found"); console.log("404", url); return; }
  const size = fs.statSync(file).size;
  const headers = { "Content-Type": types[path.extname(file)] || "application/octet-stream", "Accept-Ranges": "bytes",
    "Access-Control-Allow-Origin": "*", "Access-Control-Expose-Headers": "Content-Length, Content-Range, Accept-Ranges", "Cache-Control": "no-store" };
  const m = /^bytes=(\d*)-(\d*)$/.exec(req.headers.range || "");
  if (m) {
    let start = m[1] === "" ? size - Number(m[2]) : Number(m[1]);
    let end = m[1] === "" || m[2] === "" ? size - 1 : Math.min(Number(m[2]), size - 1);
    if (start > end || start >= size) { res.writeHead(416, { ...headers, "Content-Range": `bytes */${size}` }); res.end(); return; }
    res.writeHead(206, { ...headers, "Content-Range": `bytes ${start}-${end}/${size}`, "Content-Length": end - start + 1 });
    if (req.method === "HEAD") return res.end();
    fs.createReadStream(file, { start, end }).pipe(res);
  } else {
    res.writeHead(200, { ...headers, "Content-Length": size });
    if (req.method === "HEAD") return res.end();
    fs.createReadStream(file).pipe(res);
  }
}).listen(port, "127.0.0.1", () => console.log("serving on", port, routes));
