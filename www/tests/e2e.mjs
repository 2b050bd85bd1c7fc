// End-to-end test of the viewer page in headless Debian Chromium.
//
//   cd www && npm ci && node tests/e2e.mjs
//
// Needs the page built into www/pkg (wasm-bindgen output). Serves www/ on a free
// port of 127.0.0.1, runs the WebGL2 case and the WebGPU case (SwiftShader), and
// checks pixels of a screenshot of each. Environment:
//   CHROMIUM        browser binary (default: `command -v chromium`, else /usr/bin/chromium)
//   SCREENSHOT_DIR  where screenshots go (default: ../target/screenshots relative to www/)
//   E2E_CASES       comma-separated subset of cases to run (webgl2, webgpu)

import http from 'node:http';
import fs from 'node:fs';
import fsp from 'node:fs/promises';
import path from 'node:path';
import { execFileSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { PNG } from 'pngjs';

const WWW = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const SCREENSHOT_DIR = path.resolve(process.env.SCREENSHOT_DIR || path.join(WWW, '..', 'target', 'screenshots'));
const CASE_TIMEOUT_MS = 60_000;
const TOTAL_TIMEOUT_MS = 240_000;
const VIEWPORT = { width: 960, height: 640 };

// Colours the renderer uses (display-referred, written unchanged to a non-sRGB target).
const BACKGROUND = [214, 222, 232]; // web/src/render.rs BACKGROUND = [0.84, 0.87, 0.91]
const DEFAULT_ROBOT = 'quadcore_dog';

const BASE_FLAGS = [
  '--headless',
  '--no-sandbox',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--disable-quic',
];
const WEBGPU_FLAGS = [
  '--enable-unsafe-webgpu',
  '--enable-features=Vulkan',
  '--use-vulkan=swiftshader',
  '--use-angle=swiftshader',
];

const CASES = [
  { name: 'webgl2', query: 'backend=webgl', flags: BASE_FLAGS, expect: 'webgl2', needsGpu: false },
  { name: 'webgpu', query: 'backend=webgpu', flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], expect: 'webgpu', needsGpu: true },
];

const MIME = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.wasm': 'application/wasm',
  '.css': 'text/css; charset=utf-8',
  '.json': 'application/json',
  '.png': 'image/png',
  '.urdf': 'application/xml',
  '.ts': 'text/plain; charset=utf-8',
};

function chromiumPath() {
  if (process.env.CHROMIUM) return process.env.CHROMIUM;
  try {
    const p = execFileSync('sh', ['-c', 'command -v chromium'], { encoding: 'utf8' }).trim();
    if (p) return p;
  } catch { /* fall through */ }
  return '/usr/bin/chromium';
}

function startServer(root) {
  const server = http.createServer(async (req, res) => {
    try {
      const url = new URL(req.url, 'http://127.0.0.1');
      let rel = decodeURIComponent(url.pathname);
      if (rel.endsWith('/')) rel += 'index.html';
      const file = path.resolve(root, '.' + rel);
      if (file !== root && !file.startsWith(root + path.sep)) {
        res.writeHead(403).end('forbidden');
        return;
      }
      const body = await fsp.readFile(file);
      res.writeHead(200, {
        'Content-Type': MIME[path.extname(file)] || 'application/octet-stream',
        'Cache-Control': 'no-store',
      });
      res.end(body);
    } catch {
      res.writeHead(404, { 'Content-Type': 'text/plain' }).end('not found');
    }
  });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(0, '127.0.0.1', () => resolve(server));
  });
}

function withTimeout(promise, ms, what) {
  let timer;
  return Promise.race([
    promise,
    new Promise((_, reject) => {
      timer = setTimeout(() => reject(new Error(`${what}: timed out after ${ms / 1000} s`)), ms);
    }),
  ]).finally(() => clearTimeout(timer));
}

function assert(cond, message) {
  if (!cond) throw new Error(message);
}

/// Pixel statistics of a PNG screenshot (without the DOM panel).
function analyse(png) {
  const { width, height, data } = png;
  const px = (x, y) => {
    const i = 4 * (y * width + x);
    return [data[i], data[i + 1], data[i + 2]];
  };
  const colours = new Set();
  for (let i = 0; i < data.length; i += 4) {
    colours.add((data[i] << 16) | (data[i + 1] << 8) | data[i + 2]);
  }
  // The robot's orange leg colour (URDF 0.93 0.45 0.12, shaded): red clearly
  // above green, green clearly above blue.
  const isOrange = ([r, g, b]) => r > 110 && r - g > 45 && g - b > 20 && b < 110;
  let orangeCentre = 0;
  let orangeAll = 0;
  const [cx0, cx1] = [Math.floor(width * 0.2), Math.floor(width * 0.8)];
  const [cy0, cy1] = [Math.floor(height * 0.2), Math.floor(height * 0.8)];
  for (let y = 0; y < height; y++) {
    for (let x = 0; x < width; x++) {
      if (isOrange(px(x, y))) {
        orangeAll++;
        if (x >= cx0 && x < cx1 && y >= cy0 && y < cy1) orangeCentre++;
      }
    }
  }
  const isBackground = ([r, g, b]) =>
    Math.abs(r - BACKGROUND[0]) <= 6 && Math.abs(g - BACKGROUND[1]) <= 6 && Math.abs(b - BACKGROUND[2]) <= 6;
  const patch = Math.floor(Math.min(width, height) * 0.08);
  const corners = {};
  for (const [name, x0, y0] of [
    ['top-left', 0, 0],
    ['top-right', width - patch, 0],
    ['bottom-left', 0, height - patch],
    ['bottom-right', width - patch, height - patch],
  ]) {
    let n = 0;
    for (let y = y0; y < y0 + patch; y++) for (let x = x0; x < x0 + patch; x++) n += isBackground(px(x, y)) ? 1 : 0;
    corners[name] = n / (patch * patch);
  }
  return { width, height, distinctColours: colours.size, orangeCentre, orangeAll, corners, centre: px(width >> 1, height >> 1) };
}

async function runCase(browserPath, baseUrl, c, results) {
  const browser = await chromium.launch({
    executablePath: browserPath,
    headless: true,
    args: c.flags,
    timeout: CASE_TIMEOUT_MS,
  });
  const problems = [];
  try {
    const context = await browser.newContext({ viewport: VIEWPORT, deviceScaleFactor: 1 });
    const page = await context.newPage();
    page.setDefaultTimeout(CASE_TIMEOUT_MS);
    page.on('console', (msg) => {
      if (msg.type() === 'error') problems.push(`console.error: ${msg.text()}`);
    });
    page.on('pageerror', (err) => problems.push(`page error: ${err.message}`));
    page.on('crash', () => problems.push('page crashed'));

    const t0 = Date.now();
    await page.goto(`${baseUrl}/index.html?${c.query}`, { waitUntil: 'load' });
    const hasGpu = await page.evaluate(() => typeof navigator.gpu !== 'undefined' && navigator.gpu !== null);
    if (c.needsGpu && !hasGpu) {
      throw new Error(`navigator.gpu is missing in Chromium with flags ${c.flags.join(' ')}: WebGPU is not available, cannot test the WebGPU path`);
    }
    await page.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, {
      timeout: CASE_TIMEOUT_MS,
    });
    const state = await page.evaluate(() => ({
      ready: window.quadcore.ready,
      error: window.quadcore.error || null,
      backend: window.quadcore.backend || null,
      firstFrameMs: window.quadcore.firstFrameMs ?? null,
      name: window.quadcore.viewer ? window.quadcore.viewer.robot_name() : null,
      mass: window.quadcore.viewer ? window.quadcore.viewer.mass() : null,
      panelBackend: document.getElementById('backend').textContent,
      panelName: document.getElementById('robot-name').textContent,
    }));
    const readyMs = Date.now() - t0;
    assert(state.ready, `viewer did not start: ${state.error}`);
    assert(state.backend === c.expect, `backend is '${state.backend}', expected '${c.expect}'`);
    assert(state.name === DEFAULT_ROBOT, `robot name '${state.name}', expected '${DEFAULT_ROBOT}'`);
    assert(state.mass > 10 && state.mass < 200, `implausible mass ${state.mass}`);
    assert(state.panelName === DEFAULT_ROBOT, `panel shows robot '${state.panelName}'`);
    assert(/^WebG(PU|L2)$/.test(state.panelBackend), `panel shows backend '${state.panelBackend}'`);

    // Let a few animation frames run, then screenshot with and without the panel.
    const frames = () => page.evaluate(() => new Promise((r) => {
      let n = 0;
      const step = () => (++n >= 4 ? r() : requestAnimationFrame(step));
      requestAnimationFrame(step);
    }));
    await frames();
    await page.screenshot({ path: path.join(SCREENSHOT_DIR, `${c.name}-page.png`) });
    await page.evaluate(() => { for (const el of document.querySelectorAll('.panel')) el.style.visibility = 'hidden'; });
    await frames();
    const shot = await page.locator('#view').screenshot({ path: path.join(SCREENSHOT_DIR, `${c.name}-canvas.png`) });
    await page.evaluate(() => { for (const el of document.querySelectorAll('.panel')) el.style.visibility = ''; });
    const stats = analyse(PNG.sync.read(shot));
    const cornerText = Object.entries(stats.corners).map(([k, v]) => `${k} ${(100 * v).toFixed(0)}%`).join(', ');
    console.log(`  ${c.name}: ${stats.width}x${stats.height}, ${stats.distinctColours} colours, orange px ${stats.orangeCentre} centre / ${stats.orangeAll} all, background in corners: ${cornerText}`);
    console.log(`  ${c.name}: first frame ${state.firstFrameMs?.toFixed(0)} ms after module start, ready ${readyMs} ms after navigation`);
    assert(stats.distinctColours >= 64, `image nearly uniform: ${stats.distinctColours} distinct colours`);
    assert(stats.orangeCentre >= 150, `orange leg colour missing near the centre (${stats.orangeCentre} pixels)`);
    for (const [k, v] of Object.entries(stats.corners)) {
      assert(v >= 0.6, `background does not dominate the ${k} corner (${(100 * v).toFixed(0)}%)`);
    }
    assert(problems.length === 0, `errors while rendering:\n    ${problems.join('\n    ')}`);
    results.push({ name: `${c.name}: renders the standing robot`, ok: true });

    // load_urdf: malformed text and a non-quadruped both fail, the robot stays.
    const load = await page.evaluate(() => {
      const v = window.quadcore.viewer;
      const attempt = (text) => {
        try { v.load_urdf(text); return null; } catch (e) { return String((e && e.message) || e); }
      };
      const before = v.robot_name();
      const malformed = attempt('<robot name="broken"><link name="base"><visual><geometry><box size="1 1');
      const notQuadruped = attempt('<robot name="stick"><link name="base"/></robot>');
      let badJoints = null;
      try { v.set_joint_positions(new Float64Array(3)); } catch (e) { badJoints = String((e && e.message) || e); }
      v.render();
      return { before, after: v.robot_name(), malformed, notQuadruped, badJoints };
    });
    assert(load.malformed, 'load_urdf accepted malformed URDF text');
    assert(load.notQuadruped, 'load_urdf accepted a one-link robot');
    assert(load.badJoints, 'set_joint_positions accepted 3 values');
    assert(load.before === DEFAULT_ROBOT && load.after === DEFAULT_ROBOT, `robot changed: '${load.before}' -> '${load.after}'`);
    // The same through the page's file input: the panel shows the error.
    await page.setInputFiles('#urdf-file', { name: 'bad.urdf', mimeType: 'application/xml', buffer: Buffer.from('<robot name="x"><link') });
    await page.waitForFunction(() => document.getElementById('error').textContent.length > 0, null, { timeout: 10_000 });
    const panel = await page.evaluate(() => ({
      error: document.getElementById('error').textContent,
      name: document.getElementById('robot-name').textContent,
    }));
    assert(panel.name === DEFAULT_ROBOT, `panel robot changed to '${panel.name}'`);
    await frames();
    assert(problems.length === 0, `errors after load_urdf:\n    ${problems.join('\n    ')}`);
    console.log(`  ${c.name}: load_urdf error: ${load.malformed.slice(0, 120)}`);
    console.log(`  ${c.name}: panel error: ${panel.error.slice(0, 120)}`);
    results.push({ name: `${c.name}: load_urdf rejects bad URDF and keeps the robot`, ok: true });

    // A valid URDF (the default robot, renamed) replaces the robot and still renders.
    const good = await page.evaluate(() => {
      const v = window.quadcore.viewer;
      const text = window.quadcore.defaultUrdf().replace('name="quadcore_dog"', 'name="renamed_dog"');
      let error = null;
      try { v.load_urdf(text); } catch (e) { error = String((e && e.message) || e); }
      window.quadcore.showRobot();
      return { error, name: v.robot_name(), mass: v.mass(), joints: v.joint_names().length };
    });
    assert(!good.error, `load_urdf rejected a valid URDF: ${good.error}`);
    assert(good.name === 'renamed_dog', `robot name after load is '${good.name}'`);
    assert(good.joints === 12 && Math.abs(good.mass - state.mass) < 1e-9, `loaded robot: ${JSON.stringify(good)}`);
    await frames();
    const loadedShot = await page.locator('#view').screenshot({ path: path.join(SCREENSHOT_DIR, `${c.name}-loaded.png`) });
    const loadedStats = analyse(PNG.sync.read(loadedShot));
    assert(loadedStats.orangeAll >= 150, `loaded robot not visible (${loadedStats.orangeAll} orange pixels)`);
    assert(problems.length === 0, `errors after loading a valid URDF:\n    ${problems.join('\n    ')}`);
    results.push({ name: `${c.name}: load_urdf replaces the robot with a valid URDF`, ok: true });
  } finally {
    await browser.close().catch(() => {});
  }
}

async function main() {
  const wanted = (process.env.E2E_CASES || '').split(',').map((s) => s.trim()).filter(Boolean);
  const cases = wanted.length ? CASES.filter((c) => wanted.includes(c.name)) : CASES;
  if (!fs.existsSync(path.join(WWW, 'pkg', 'web.js')) || !fs.existsSync(path.join(WWW, 'pkg', 'web_bg.wasm'))) {
    console.error(`e2e: ${path.join(WWW, 'pkg')} has no web.js / web_bg.wasm: build the page first (cargo build --release --target wasm32-unknown-unknown -p web, then wasm-bindgen --target web --out-dir www/pkg ...)`);
    console.log('e2e: 0 passed, 1 failed');
    process.exit(1);
  }
  await fsp.mkdir(SCREENSHOT_DIR, { recursive: true });
  const browserPath = chromiumPath();
  const server = await startServer(WWW);
  const baseUrl = `http://127.0.0.1:${server.address().port}`;
  console.log(`e2e: serving ${WWW} at ${baseUrl}, browser ${browserPath}`);
  const results = [];
  let failed = 0;
  try {
    for (const c of cases) {
      const before = results.length;
      try {
        await withTimeout(runCase(browserPath, baseUrl, c, results), CASE_TIMEOUT_MS * 1.5, `case ${c.name}`);
      } catch (err) {
        failed++;
        results.push({ name: `${c.name}`, ok: false, error: err.message });
      }
      for (const r of results.slice(before)) {
        console.log(r.ok ? `ok   ${r.name}` : `FAIL ${r.name}: ${r.error}`);
      }
    }
  } finally {
    await new Promise((r) => server.close(r));
  }
  const passed = results.filter((r) => r.ok).length;
  console.log(`e2e: screenshots in ${SCREENSHOT_DIR}`);
  console.log(`e2e: ${passed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
}

const watchdog = setTimeout(() => {
  console.error(`e2e: whole run exceeded ${TOTAL_TIMEOUT_MS / 1000} s`);
  console.log('e2e: 0 passed, 1 failed');
  process.exit(1);
}, TOTAL_TIMEOUT_MS);
watchdog.unref();

main().catch((err) => {
  console.error(`e2e: ${err.stack || err}`);
  console.log('e2e: 0 passed, 1 failed');
  process.exit(1);
});
