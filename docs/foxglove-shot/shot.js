// node shot.js MCAP LAYOUT OUT.png SEEK WAIT_MS WORK (see shot.sh): serves the app, the session and
// the layout on 127.0.0.1, opens them in headless Chromium at SEEK of the session, screenshots.
const { chromium } = require("playwright-core");
const fs = require("fs"), path = require("path"), { spawn } = require("child_process");
const [mcapPath, layoutPath, outPng] = process.argv.slice(2, 5);
const seekFrac = Number(process.argv[5] ?? 0.6), waitMs = Number(process.argv[6] ?? 15000);
const work = process.argv[7], here = __dirname, port = 8123;
const modules = path.join(work, "node_modules");

// read start/end time from the MCAP Statistics record in the summary section
function mcapTimes(file) {
  const d = fs.readFileSync(file);
  const footer = d.length - 8 - 29;
  let p = Number(d.readBigUInt64LE(footer + 9));
  while (p > 0 && p < footer) {
    const op = d[p], len = Number(d.readBigUInt64LE(p + 1));
    if (op === 0x0b) { const b = p + 9; return { start: d.readBigUInt64LE(b + 26), end: d.readBigUInt64LE(b + 34) }; }
    p += 9 + len;
  }
  throw new Error("no Statistics record in " + file);
}
function rfc3339(ns) {
  const sec = ns / 1000000000n, nsec = ns % 1000000000n;
  return new Date(Number(sec) * 1000).toISOString().replace(/\.\d+Z$/, "." + nsec.toString().padStart(9, "0") + "Z");
}

(async () => {
  const data = fs.mkdtempSync(path.join(work, "data-"));
  fs.copyFileSync(mcapPath, path.join(data, "session.mcap"));
  fs.copyFileSync(layoutPath, path.join(data, "layout.json"));
  const { start, end } = mcapTimes(path.join(data, "session.mcap"));
  const seek = start + BigInt(Math.round(Number(end - start) * seekFrac));
  const srv = spawn("node", [path.join(here, "serve.js"), String(port), `=${here}/www`, `/assets=${modules}/@foxglove/studio-base/assets`,
    `/vendor=${modules}`, `/data=${data}`], { stdio: ["ignore", "pipe", "inherit"] });
  srv.stdout.on("data", (b) => process.stdout.write("[srv] " + b));
  await new Promise((r) => setTimeout(r, 700));
  const base = `http://127.0.0.1:${port}`;
  const q = new URLSearchParams({ ds: "remote-file", "ds.url": `${base}/data/session.mcap`, layoutId: "session-layout",
    layoutUrl: "/data/layout.json", time: rfc3339(seek) });
  const url = `${base}/?${q}`;
  console.log("session", rfc3339(start), "->", rfc3339(end), "seek", rfc3339(seek), "\nurl", url);
  const userDir = fs.mkdtempSync(path.join(work, "chrome-profile-"));
  const browser = await chromium.launchPersistentContext(userDir, {
    executablePath: "/usr/bin/chromium", headless: true,
    viewport: { width: 1600, height: 1000 },
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
      "--disable-component-update", "--disable-sync", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
  });
  const page = browser.pages()[0] ?? (await browser.newPage());
  page.on("console", (m) => { const t = m.text(); if (!/DevTools|\[HMR\]/.test(t)) console.log(`[console.${m.type()}]`, t.slice(0, 400)); });
  page.on("pageerror", (e) => console.log("[pageerror]", String(e).slice(0, 400)));
  await page.goto(url, { waitUntil: "load" });
  console.log("version", browser.browser()?.version?.());
  await page.waitForTimeout(waitMs);
  // dismiss any dialog that might be open
  await page.keyboard.press("Escape").catch(() => {});
  await page.waitForTimeout(1500);
  // close the left "Data source" sidebar (clicking the selected rail icon toggles it) so the panels get the width
  if (process.env.KEEP_SIDEBAR !== "1") {
    const btn = page.locator('[data-testid="sidebar-left"] button, [data-sidebar-key="connection"]').first();
    if (await btn.count()) await btn.click(); else await page.mouse.click(25, 25);
    await page.mouse.move(800, 990);
    await page.waitForTimeout(3000);
  }
  await page.screenshot({ path: outPng });
  console.log("wrote", outPng);
  await browser.close();
  srv.kill();
  fs.rmSync(data, { recursive: true, force: true });
  fs.rmSync(userDir, { recursive: true, force: true });
})().catch((e) => { console.error(e); process.exit(1); });
