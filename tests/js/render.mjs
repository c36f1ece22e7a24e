// Drive headless Chromium (Debian's /usr/bin/chromium via playwright-core) to
// render assets with render.html and save canvas screenshots as PNG.
//
//   node render.mjs JOBS.json
//
// JOBS.json: { chromium: "/usr/bin/chromium", baseUrl: "http://127.0.0.1:PORT",
//              timeoutMs: 30000,
//              jobs: [ { out: "/abs/out.png", config: {...render.html config} } ] }
// Prints one JSON line: { ok, results: [ {ok, out, ..., console: [...]} ],
// chromiumVersion }. Exit 0 if every job succeeded, 1 otherwise.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

export const CHROMIUM_ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--enable-unsafe-swiftshader',
  '--disable-quic',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--force-color-profile=srgb',
];

const spec = JSON.parse(fs.readFileSync(process.argv[2], 'utf8'));
const timeout = spec.timeoutMs || 30000;
const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'woodbake-chromium-'));
let context;
const out = { ok: false, results: [] };
try {
  // A persistent context is how playwright takes an explicit, fresh
  // --user-data-dir (it refuses the flag in args).
  context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: spec.chromium || '/usr/bin/chromium',
    headless: true,
    args: CHROMIUM_ARGS,
    viewport: { width: 256, height: 256 },
    deviceScaleFactor: 1,
    timeout,
  });
  out.chromiumVersion = context.browser() ? context.browser().version() : undefined;
  for (const job of spec.jobs) {
    const cfg = job.config;
    const page = await context.newPage();
    await page.setViewportSize({ width: cfg.width, height: cfg.height });
    const log = [];
    page.on('console', (m) => log.push(`${m.type()}: ${m.text()}`));
    page.on('pageerror', (e) => log.push(`pageerror: ${e}`));
    if (process.env.WOODBAKE_RENDER_DEBUG) page.on('requestfinished', (r) => log.push(`requestfinished: ${r.url()}`));
    page.on('requestfailed', (r) => log.push(`requestfailed: ${r.url()} ${r.failure()?.errorText}`));
    const res = { out: job.out, console: log };
    try {
      const url = `${spec.baseUrl}/render.html#${encodeURIComponent(JSON.stringify(cfg))}`;
      await page.goto(url, { waitUntil: 'load', timeout });
      await page.waitForFunction(() => window.__result !== undefined, null, { timeout });
      Object.assign(res, await page.evaluate(() => window.__result));
      if (res.ok) {
        await page.locator('canvas').screenshot({ path: job.out, animations: 'disabled', timeout });
      }
    } catch (err) {
      res.ok = false;
      res.error = String(err && err.stack || err);
    }
    out.results.push(res);
    await page.close();
  }
  out.ok = out.results.every((r) => r.ok);
} catch (err) {
  out.error = String(err && err.stack || err);
} finally {
  if (context) await context.close().catch(() => {});
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
process.stdout.write(JSON.stringify(out) + '\n');
process.exit(out.ok ? 0 : 1);
