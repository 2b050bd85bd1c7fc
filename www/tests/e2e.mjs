// End-to-end test of the viewer page in headless Debian Chromium.
//
//   cd www && npm ci && node tests/e2e.mjs
//
// Needs the page built into www/pkg (wasm-pack output, `make wasm`). Serves www/ on a free
// port of 127.0.0.1, runs the WebGL2 case and the WebGPU case (SwiftShader), and
// checks pixels of a screenshot of each. Environment:
//   CHROMIUM        browser binary (default: `command -v chromium`, else /usr/bin/chromium)
//   SCREENSHOT_DIR  where screenshots go (default: ../target/screenshots relative to www/)
//   E2E_CASES       comma-separated subset of cases to run (webgl2, webgpu)
//   E2E_ONLY        regular expression: run only the designer checks whose name matches
// Besides rendering, each case drives the live gait designer: the simulation
// running in the tab, presets, timeline drags, keyboard, pushes, gait files,
// share links and bad input (the webgpu case runs a shorter set).

import fs from 'node:fs';
import { spawnSync } from 'node:child_process';
import fsp from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { PNG } from 'pngjs';
import { BASE_FLAGS, WEBGPU_FLAGS, chromiumPath, startServer, withTimeout } from './harness.mjs';

const WWW = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
// The native command line, built by `make test-e2e` (cargo build --release -p quadctl).
const QUADCTL = path.join(WWW, '..', 'target', 'release', 'quadctl');
const SCREENSHOT_DIR = path.resolve(process.env.SCREENSHOT_DIR || path.join(WWW, '..', 'target', 'screenshots'));
const CASE_TIMEOUT_MS = 60_000;
const TOTAL_TIMEOUT_MS = 900_000;
const VIEWPORT = { width: 960, height: 640 };

// Colours the renderer uses (display-referred, written unchanged to a non-sRGB target).
const BACKGROUND = [214, 222, 232]; // web/src/render.rs BACKGROUND = [0.84, 0.87, 0.91]
const DEFAULT_ROBOT = 'quadcore_dog';

const CASES = [
  { name: 'webgl2', query: 'backend=webgl', flags: BASE_FLAGS, expect: 'webgl2', needsGpu: false, full: true, budgetMs: 600_000 },
  { name: 'webgpu', query: 'backend=webgpu', flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], expect: 'webgpu', needsGpu: true, full: false, budgetMs: 180_000 },
];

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
  // Orange pixels per quarter of the image (top-left, top-right, bottom-left, bottom-right).
  const orangeQuarters = [0, 0, 0, 0];
  const [cx0, cx1] = [Math.floor(width * 0.2), Math.floor(width * 0.8)];
  const [cy0, cy1] = [Math.floor(height * 0.2), Math.floor(height * 0.8)];
  for (let y = 0; y < height; y++) {
    for (let x = 0; x < width; x++) {
      if (isOrange(px(x, y))) {
        orangeAll++;
        orangeQuarters[(y < height / 2 ? 0 : 2) + (x < width / 2 ? 0 : 1)]++;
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
  return { width, height, distinctColours: colours.size, orangeCentre, orangeAll, orangeQuarters, corners, centre: px(width >> 1, height >> 1) };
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

    // The robot's poses reach the GPU in blocks of 256 visuals. The same robot with 300 small
    // boxes hidden inside its base, ahead of every other visual, puts all its legs in the second
    // block: paused where a load starts, it must look like the robot without them.
    await check(results, `${c.name}: a robot of more than 256 visuals is drawn as the same robot with fewer`, async () => {
      const shot = async (extra) => {
        const r = await page.evaluate((extra) => {
          const v = window.quadcore.viewer;
          const box = '<visual><geometry><box size="0.01 0.01 0.01"/></geometry></visual>';
          // Next to the base's own visuals (the parser wants a link's visuals together).
          const urdf = window.quadcore.defaultUrdf();
          const at = urdf.indexOf('<visual', urdf.indexOf('<link name="base">'));
          const text = urdf.slice(0, at) + box.repeat(extra) + urdf.slice(at);
          let error = null;
          try { v.load_urdf(text); } catch (e) { error = String((e && e.message) || e); }
          v.pause();
          return { error, triangles: v.triangle_count() };
        }, extra);
        assert(!r.error, `load_urdf with ${extra} extra visuals: ${r.error}`);
        await frames();
        const png = PNG.sync.read(await page.locator('#view').screenshot({ path: path.join(SCREENSHOT_DIR, `${c.name}-visuals-${extra}.png`) }));
        return { ...r, stats: analyse(png) };
      };
      const few = await shot(0);
      const many = await shot(300);
      await page.evaluate(() => window.quadcore.viewer.resume());
      console.log(`  ${c.name}: ${few.triangles} / ${many.triangles} triangles; orange px per quarter ${few.stats.orangeQuarters} / ${many.stats.orangeQuarters}`);
      assert(many.triangles === few.triangles + 300 * 12, `triangles ${few.triangles} -> ${many.triangles}`);
      assert(few.stats.orangeAll >= 150, `robot not visible (${few.stats.orangeAll} orange px)`);
      few.stats.orangeQuarters.forEach((n, i) => {
        const m = many.stats.orangeQuarters[i];
        assert(Math.abs(n - m) <= 0.15 * Math.max(n, m) + 30, `quarter ${i}: ${n} orange px without the extra visuals, ${m} with them`);
      });
    });

    await designerChecks(page, baseUrl, c, results, problems, context);
  } finally {
    await browser.close().catch(() => {});
  }
}

// ---------------------------------------------------------------- the live designer

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const simState = (page) => page.evaluate(() => window.quadcore.state());

/// Waits (bounded) until the simulation in the page has advanced `dt` simulated seconds.
async function waitSim(page, dt, timeoutMs = 60_000) {
  const t0 = await page.evaluate(() => window.quadcore.state().time);
  await page.waitForFunction((t) => window.quadcore.state().time >= t, t0 + dt, { timeout: timeoutMs, polling: 100 });
  return simState(page);
}

/// Polls the state every 100 ms of wall time until `dt` simulated seconds passed; returns the lowest base height.
async function watchHeight(page, dt, timeoutMs = 60_000) {
  const t0 = (await simState(page)).time;
  const start = Date.now();
  let minZ = Infinity;
  let s;
  do {
    s = await simState(page);
    minZ = Math.min(minZ, s.base_position[2]);
    if (Date.now() - start > timeoutMs) throw new Error(`simulation did not advance ${dt} s in ${timeoutMs / 1000} s`);
    await sleep(100);
  } while (s.time < t0 + dt);
  return { minZ, s };
}

async function setSlider(page, label, value) {
  await page.getByLabel(label, { exact: true }).fill(String(value));
}

async function setCommand(page, vx, vy = 0, wz = 0) {
  await setSlider(page, 'Forward velocity (m/s)', vx);
  await setSlider(page, 'Lateral velocity (m/s)', vy);
  await setSlider(page, 'Yaw rate (rad/s)', wz);
  await page.evaluate(() => document.activeElement && document.activeElement.blur());
}

async function restart(page, preset) {
  await page.getByLabel('Gait preset').selectOption(preset);
  const n = await page.evaluate(() => window.quadcore.resets());
  const t = (await simState(page)).time;
  await page.getByRole('button', { name: 'Reset', exact: true }).click();
  try {
    await page.waitForFunction((n) => window.quadcore.resets() > n, n, { timeout: 10_000, polling: 50 });
    const s = await simState(page);
    assert(s.time < t || s.time < 1.0, `time ${s.time} after reset`);
  } catch (err) {
    const s = await simState(page);
    throw new Error(`Reset did not restart the simulation (${preset}: ${err.message}): time ${s.time}, mode ${s.mode}, error ${s.sim_error}, page error text '${await page.locator('#error').textContent()}'`);
  }
}

/// Drags `leg`'s `which` edge (touchdown or liftoff) with the mouse to `phase` of the cycle, in `steps` moves.
async function dragEdge(page, leg, which, phase, steps) {
  const hb = await page.getByRole('slider', { name: `${leg} ${which}` }).boundingBox();
  const tb = await page.locator(`.track[data-leg="${leg}"]`).boundingBox();
  const y = hb.y + hb.height / 2;
  await page.mouse.move(hb.x + hb.width / 2, y);
  await page.mouse.down();
  await page.mouse.move(tb.x + tb.width * phase, y, { steps });
  await page.mouse.up();
}

/// Resumes the simulation through the page's button (so that it says so) when it is paused.
async function running(page) {
  if (await page.evaluate(() => window.quadcore.designer.paused())) await page.locator('#pause').click();
}

/// A URDF of PyPI's example-robot-data: under QUADCORE_ERD_ROBOTS, else in the
/// project's virtual environment (`make setup-python`).
function erdRobot(relative) {
  let root = process.env.QUADCORE_ERD_ROBOTS;
  if (!root) {
    const lib = path.join(WWW, '..', '.venv', 'lib');
    const py = fs.existsSync(lib) ? fs.readdirSync(lib).find((d) => d.startsWith('python')) : null;
    root = py ? path.join(lib, py, 'site-packages', 'cmeel.prefix', 'share', 'example-robot-data', 'robots') : '';
  }
  const file = path.join(root, relative);
  if (!root || !fs.existsSync(file)) throw new Error(`${relative} of example-robot-data is missing (${file || 'no .venv'}): run \`make setup-python\` or set QUADCORE_ERD_ROBOTS`);
  return file;
}

const ONLY = process.env.E2E_ONLY ? new RegExp(process.env.E2E_ONLY) : null;

/// Runs one check; `cleanup`, when given, runs after it either way (so that a
/// failed check leaves the page as the next ones expect it).
async function check(results, name, fn, cleanup) {
  if (ONLY && !ONLY.test(name)) return;
  try {
    await fn();
    results.push({ name, ok: true });
  } catch (err) {
    results.push({ name, ok: false, error: err.message });
  } finally {
    if (cleanup) await cleanup().catch(() => {});
  }
}

async function designerChecks(page, baseUrl, c, results, problems, context) {
  // A fresh page for the designer checks.
  await page.goto(`${baseUrl}/index.html?${c.query}`, { waitUntil: 'load' });
  await page.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, { timeout: CASE_TIMEOUT_MS });
  assert(await page.evaluate(() => window.quadcore.ready), 'designer did not start');
  const hideShot = async (file) => {
    await page.evaluate(() => { for (const el of document.querySelectorAll('.panel')) el.style.visibility = 'hidden'; });
    await sleep(250);
    const buf = await page.locator('#view').screenshot({ path: path.join(SCREENSHOT_DIR, file) });
    await page.evaluate(() => { for (const el of document.querySelectorAll('.panel')) el.style.visibility = ''; });
    return analyse(PNG.sync.read(buf));
  };

  await check(results, `${c.name}: the closed-loop simulation runs in the tab, with overlays, status and plots`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0.3);
    const s = await waitSim(page, 1.5);
    assert(s.mode === 'walk', `mode '${s.mode}' after 1.5 s, expected walk`);
    assert(!s.sim_error, `simulation stopped: ${s.sim_error}`);
    // fps and real-time factor over 4 s of wall time.
    const a = await page.evaluate(() => ({ t: window.quadcore.state().time, w: performance.now() }));
    await sleep(4000);
    const b = await page.evaluate(() => ({ t: window.quadcore.state().time, w: performance.now(), fps: window.quadcore.fps(), s: window.quadcore.state(), segs: window.quadcore.designer.overlay_segment_count(), plots: window.quadcore.plotSamples(), status: document.getElementById('status').textContent }));
    const rtf = (b.t - a.t) / ((b.w - a.w) / 1000);
    console.log(`  ${c.name}: ${b.fps.toFixed(1)} fps, real-time factor ${rtf.toFixed(2)} (page says ${b.s.real_time_factor.toFixed(2)}), planner ${b.s.plan_solve_ms?.toFixed(1)} ms per plan, plain tick ${b.s.tick_ms.toFixed(2)} ms, ${b.segs} overlay segments`);
    console.log(`  ${c.name}: status: ${b.status.replace(/\n/g, ' | ')}`);
    assert(rtf > 0.05, `the simulation barely moves: real-time factor ${rtf}`);
    assert(b.segs > 50, `only ${b.segs} overlay segments drawn`);
    assert(b.plots > 10, `plots have ${b.plots} samples`);
    // The top view: CoM trail near the robot, a support polygon while walking, drawn.
    let tv = null;
    for (let i = 0; i < 20 && !(tv && tv.polygon.length); i++) {
      tv = await page.evaluate(() => window.quadcore.topView());
      if (!tv.polygon.length) await sleep(50);
    }
    assert(tv.samples > 20, `top view has ${tv.samples} samples`);
    assert(tv.polygon.length >= 1, 'no support polygon in the top view while trotting');
    const base = (await simState(page)).base_position;
    assert(tv.com && Math.hypot(tv.com[0] - base[0], tv.com[1] - base[1]) < 0.3, `CoM ${tv.com} far from the base ${base}`);
    const xyShot = PNG.sync.read(await page.locator('#plot-xy').screenshot());
    let magenta = 0;
    for (let i = 0; i < xyShot.data.length; i += 4) {
      const [r, g, bl] = [xyShot.data[i], xyShot.data[i + 1], xyShot.data[i + 2]];
      if (r > 150 && bl > 130 && g < 110) magenta++;
    }
    assert(magenta > 15, `the top view shows no CoM trail (${magenta} magenta px)`);
    assert(/Real-time factor/.test(b.status) && /Planner/.test(b.status), `status text: ${b.status}`);
    assert(!b.s.body_on_ground && !/touches the ground/.test(b.status), `trotting, a knee or the body is said to touch the ground: ${b.status}`);
    assert(b.s.plan_solve_ms > 0, 'no planner time reported');
    const stats = await hideShot(`${c.name}-walking.png`);
    assert(stats.orangeAll >= 150, `robot not visible while walking (${stats.orangeAll} orange px)`);
  });

  await check(results, `${c.name}: with a forward command of 0.3 m/s the robot walks forward`, async () => {
    const s0 = await simState(page);
    const s1 = await waitSim(page, 2.0);
    const dx = s1.base_position[0] - s0.base_position[0];
    console.log(`  ${c.name}: trot at 0.3 m/s: x ${s0.base_position[0].toFixed(3)} -> ${s1.base_position[0].toFixed(3)} m over ${(s1.time - s0.time).toFixed(2)} s simulated`);
    assert(dx > 0.25, `x advanced only ${dx.toFixed(3)} m in 2 s`);
    assert(s1.base_position[2] > 0.35, `base height ${s1.base_position[2]}`);
  });

  if (!c.full) {
    assert(problems.length === 0, `errors in the designer:\n    ${problems.join('\n    ')}`);
    return;
  }

  await check(results, `${c.name}: each preset changes the timeline and the robot keeps walking`, async () => {
    for (const preset of await page.evaluate(() => window.quadcore.presets)) {
      const before = await page.locator('#timeline').getAttribute('data-gait');
      await page.getByLabel('Gait preset').selectOption(preset);
      const expected = await page.evaluate((p) => JSON.parse(window.quadcore.designer.preset_json(p)), preset);
      const dom = await page.evaluate(() => ({
        gait: document.getElementById('timeline').dataset.gait,
        lfTouchdown: Number(document.querySelector('[role=slider][aria-label="LF touchdown"]').getAttribute('aria-valuenow')),
        rhLiftoff: Number(document.querySelector('[role=slider][aria-label="RH liftoff"]').getAttribute('aria-valuenow')),
        core: JSON.parse(window.quadcore.gaitJson()),
      }));
      assert(dom.core.name === preset, `core gait is '${dom.core.name}' after choosing ${preset}`);
      assert(dom.gait.startsWith(`${preset}:${expected.cycle_s}:`), `timeline shows '${dom.gait}' for ${preset}`);
      assert(dom.gait !== before || preset === 'static_walk', `timeline unchanged after choosing ${preset}`);
      assert(dom.lfTouchdown === expected.legs.LF.touchdown && dom.rhLiftoff === expected.legs.RH.liftoff, `timeline handles for ${preset}: ${JSON.stringify(dom)}`);
      await page.getByRole('button', { name: 'Reset', exact: true }).click();
      await setCommand(page, 0.3);
      await waitSim(page, 1.0);
      const s0 = await simState(page);
      const { minZ, s } = await watchHeight(page, 2.0);
      const dx = s.base_position[0] - s0.base_position[0];
      const ok = minZ > 0.35 && dx > 0.15 && !s.sim_error;
      await page.screenshot({ path: path.join(SCREENSHOT_DIR, `preset-${preset}.png`) });
      const line = `${preset}: dx ${dx.toFixed(3)} m in 2 s at 0.3 m/s, lowest base ${minZ.toFixed(3)} m${s.sim_error ? `, stopped: ${s.sim_error}` : ''}${s.plan_error ? `, plan error: ${s.plan_error}` : ''}`;
      console.log(`  ${c.name}: ${line}`);
      assert(ok, `the robot does not keep walking with ${line}`);
    }
  });

  await check(results, `${c.name}: with a zero command the robot stays put`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 1.0);
    const s0 = await simState(page);
    const s1 = await waitSim(page, 2.5);
    const d = Math.hypot(s1.base_position[0] - s0.base_position[0], s1.base_position[1] - s0.base_position[1]);
    console.log(`  ${c.name}: zero command: moved ${(100 * d).toFixed(1)} cm in ${(s1.time - s0.time).toFixed(2)} s`);
    assert(s1.mode === 'walk', `mode ${s1.mode}`);
    assert(d < 0.04, `drifted ${d.toFixed(3)} m with a zero command`);
  });

  await check(results, `${c.name}: keyboard W walks the robot forward, Q and D turn it left and step it right`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 0.8);
    const s0 = await simState(page);
    await page.keyboard.down('w');
    let s1;
    try {
      s1 = await waitSim(page, 2.0);
    } finally {
      await page.keyboard.up('w');
    }
    const dx = s1.base_position[0] - s0.base_position[0];
    console.log(`  ${c.name}: W held: x advanced ${dx.toFixed(3)} m in ${(s1.time - s0.time).toFixed(2)} s, command ${s1.command.map((v) => v.toFixed(2)).join(', ')}`);
    assert(s1.command[0] > 0.3, `command while W is held: ${s1.command}`);
    assert(dx > 0.2, `x advanced only ${dx.toFixed(3)} m with W held`);
    const s2 = await waitSim(page, 0.1);
    assert(s2.command[0] === 0, `command after W released: ${s2.command}`);
    // Q turns left (counter-clockwise seen from above) and D steps right, together.
    await page.keyboard.down('q');
    await page.keyboard.down('d');
    let s3;
    try {
      await waitSim(page, 0.1);
      s3 = await waitSim(page, 1.5);
    } finally {
      await page.keyboard.up('d');
      await page.keyboard.up('q');
    }
    const turned = Math.atan2(Math.sin(s3.yaw - s2.yaw), Math.cos(s3.yaw - s2.yaw));
    console.log(`  ${c.name}: Q and D held: command ${s3.command.map((v) => v.toFixed(2)).join(', ')}, yaw ${s2.yaw.toFixed(3)} -> ${s3.yaw.toFixed(3)} rad`);
    assert(s3.command[0] === 0 && s3.command[1] < -0.2 && s3.command[2] > 0.5, `command while Q and D are held: ${s3.command}`);
    assert(turned > 0.4, `the robot turned ${turned.toFixed(3)} rad in 1.6 s with Q held`);
    assert((await waitSim(page, 0.1)).command.every((v) => v === 0), 'the command did not return to zero');
  });

  await check(results, `${c.name}: a 300 N push for 0.1 s is survived`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 1.2);
    await page.getByRole('button', { name: 'Push left' }).click();
    const { minZ, s } = await watchHeight(page, 2.5);
    console.log(`  ${c.name}: push: lowest base ${minZ.toFixed(3)} m, moved to y ${s.base_position[1].toFixed(3)} m`);
    assert(Math.abs(s.base_position[1]) > 0.02, `the push did not move the robot (y ${s.base_position[1]})`);
    assert(minZ > 0.35 && !s.sim_error, `the robot fell after the push: lowest base ${minZ}, ${s.sim_error}`);
  });

  await check(results, `${c.name}: a fall is said in words, and Reset stands the robot up again`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 1.0);
    // Ten times the Push button's force: more than any gait recovers from.
    await page.evaluate(() => window.quadcore.designer.push(0, 3000, 0.1));
    await waitSim(page, 2.0);
    const s = await simState(page);
    const status = await page.locator('#status').textContent();
    console.log(`  ${c.name}: fall: base at ${s.base_position[2].toFixed(3)} m (fallen below ${s.fall_height.toFixed(3)} m or over ${s.fall_tilt} rad); status: ${status.slice(0, 120)}`);
    assert(s.fallen, `a 3000 N push did not fell the robot: base at ${s.base_position[2]}`);
    assert(s.mode === 'damping' && status.startsWith('Drives damping'), `fallen, the mode is ${s.mode}; status: ${status}`);
    // Damped, it comes to rest (how long it tumbles first depends on how it lands).
    let rest = s;
    for (let k = 0; k < 10 && Math.hypot(...rest.base_velocity) >= 0.1; k++) rest = await waitSim(page, 0.5);
    const speed = Math.hypot(...rest.base_velocity);
    assert(speed < 0.1, `the fallen robot still moves at ${speed.toFixed(3)} m/s ${(rest.time - s.time).toFixed(1)} s later`);
    assert(rest.mode === 'damping', `at rest, the mode is ${rest.mode}`);
    assert(rest.body_on_ground, 'the fallen robot lies on the ground, yet nothing but its feet is said to touch it');
    assert(status.includes(`has fallen (base below ${s.fall_height.toFixed(2)} m, or tilted over ${s.fall_tilt.toFixed(1)} rad)`), `status: ${status}`);
    await page.getByRole('button', { name: 'Reset', exact: true }).click();
    const up = await waitSim(page, 1.0);
    const after = await page.locator('#status').textContent();
    assert(!up.fallen && up.mode !== 'damping' && up.base_position[2] > 0.35, `after Reset the robot is at ${up.base_position[2]} m (${up.mode})`);
    assert(!up.body_on_ground, 'standing again, a knee or the body is said to touch the ground');
    assert(!/fallen/.test(after), `the status still says fallen after Reset: ${after}`);
  });

  await check(results, `${c.name}: the status names the joints at their torque limit`, async () => {
    await restart(page, 'trot');
    // The trot slowed to a 1.2 s cycle cannot hold 1.2 m/s (its stride is beyond the legs'
    // reach): a hip, then the knees, saturate before it falls.
    await page.getByLabel('Cycle duration (s)').fill('1.2');
    await page.getByLabel('Cycle duration (s)').press('Enter');
    await page.evaluate(() => document.activeElement && document.activeElement.blur());
    await setCommand(page, 0);
    await waitSim(page, 1.0);
    const calm = await page.locator('#status').textContent();
    assert(!calm.includes('At the torque limit'), `standing: ${calm}`);
    assert(JSON.parse(await page.evaluate(() => window.quadcore.gaitJson())).cycle_s === 1.2, 'the cycle was not edited');
    await setCommand(page, 1.2);
    const t0 = (await simState(page)).time;
    const got = await page.waitForFunction(() => {
      const text = document.getElementById('status').textContent;
      return text.includes('At the torque limit') ? text : null;
    }, null, { timeout: 30_000, polling: 100 });
    const text = await got.jsonValue();
    const s = await simState(page);
    console.log(`  ${c.name}: torque limit named ${(s.time - t0).toFixed(2)} s after 1.2 m/s was asked: ${text.split('\n').find((l) => l.includes('torque limit'))}`);
    assert(/_(HAA|HFE|KFE)/.test(text), `no joint named: ${text}`);
    await setCommand(page, 0);
  });

  await check(results, `${c.name}: dragging a timeline edge changes the gait the core uses`, async () => {
    await restart(page, 'trot');
    const before = JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    const handle = page.getByRole('slider', { name: 'LF liftoff' });
    const target = before.legs.LF.liftoff + 0.1;
    await dragEdge(page, 'LF', 'liftoff', target, 8);
    const after = JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    const dom = await handle.getAttribute('aria-valuenow');
    console.log(`  ${c.name}: drag LF liftoff ${before.legs.LF.liftoff} -> ${after.legs.LF.liftoff} (timeline ${dom})`);
    assert(Math.abs(after.legs.LF.liftoff - target) < 0.021, `LF liftoff is ${after.legs.LF.liftoff}, expected about ${target}`);
    assert(Number(dom) === after.legs.LF.liftoff, `timeline shows ${dom}`);
    for (const leg of ['RF', 'LH', 'RH']) assert(JSON.stringify(after.legs[leg]) === JSON.stringify(before.legs[leg]), `${leg} changed`);
    assert(await page.getByLabel('Gait preset').inputValue() === 'custom', 'preset select does not say custom');
    const s = await waitSim(page, 1.0);
    assert(!s.sim_error && s.base_position[2] > 0.35, `the edited gait fails: ${JSON.stringify(s.sim_error)} z ${s.base_position[2]}`);
  });

  await check(results, `${c.name}: the plan's verdict is in the status, and where its reasons apply is marked on the timeline`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0.3);
    const settled = async () => {
      await page.waitForFunction(() => { const v = window.quadcore.verdict(); return !v.busy && (v.result || v.error); }, null, { timeout: 120_000, polling: 250 });
      return page.evaluate(() => window.quadcore.verdict());
    };
    let v = await settled();
    assert(!v.error, `the verdict failed: ${v.error}`);
    assert(v.result.feasible && v.result.reasons.length === 0, `the trot at 0.3 m/s: ${JSON.stringify(v.result)}`);
    assert(JSON.parse(v.asked.gait).name === 'trot' && v.asked.command[0] === 0.3, `judged ${JSON.stringify(v.asked)}`);
    await page.waitForFunction(() => /Plan verdict: feasible/.test(document.getElementById('status').textContent), null, { timeout: 5_000 });
    assert(await page.locator('#timeline .reason').count() === 0, 'a feasible plan has marks');
    // The pronk standing 0.2 of its 0.5 s cycle: no stance can launch its 0.4 s flights.
    await restart(page, 'pronk');
    for (const leg of ['LF', 'RF', 'LH', 'RH']) await dragEdge(page, leg, 'liftoff', 0.2, 6);
    const g = JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    assert(['LF', 'RF', 'LH', 'RH'].every((l) => Math.abs(g.legs[l].liftoff - 0.2) < 0.021), `liftoffs ${JSON.stringify(g.legs)}`);
    v = await settled();
    console.log(`  ${c.name}: verdict on the pronk at duty 0.2: ${v.result && v.result.summary}`);
    assert(v.result && !v.result.feasible, `said ${JSON.stringify(v.result)}`);
    const landing = v.result.reasons.find((r) => r.kind === 'landing');
    assert(landing && landing.unit === 'm/s' && landing.amount > 1, `landing reason ${JSON.stringify(v.result.reasons)}`);
    await page.waitForFunction(() => /Plan verdict: infeasible \(.*landing/.test(document.getElementById('status').textContent), null, { timeout: 5_000 });
    // Marked on every leg's track (the flight concerns the whole body), over the phases it names.
    for (const leg of ['LF', 'RF', 'LH', 'RH']) {
      const marks = page.locator(`.track[data-leg="${leg}"] .reason[data-kind="landing"]`);
      assert(await marks.count() >= 1, `no landing mark on ${leg}`);
      const left = await marks.first().evaluate((m) => parseFloat(m.style.left) / 100);
      const from = landing.phase_from;
      assert(Math.abs(left - from) < 0.011 || (landing.phase_to < from && left < 0.011), `${leg}'s mark starts at ${left}, the reason at ${from}`);
      assert(/landing/.test(await marks.first().getAttribute('aria-label')), 'the mark does not say what it marks');
    }
    // The marks let the edges under them be dragged.
    await dragEdge(page, 'LF', 'liftoff', 0.3, 4);
    const moved = JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    assert(Math.abs(moved.legs.LF.liftoff - 0.3) < 0.021, `LF liftoff under the marks: ${moved.legs.LF.liftoff}`);
    // Back to a feasible gait: the marks go.
    await restart(page, 'trot');
    v = await settled();
    assert(v.result && v.result.feasible, `the trot again: ${JSON.stringify(v.result)}`);
    await page.waitForFunction(() => document.querySelectorAll('#timeline .reason').length === 0, null, { timeout: 5_000 });
  }, async () => {
    await setCommand(page, 0);
  });

  await check(results, `${c.name}: dragging a stance bar shifts the leg's stance and keeps its duty factor; its arrow keys too`, async () => {
    await restart(page, 'trot');
    const gait = async () => JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    const duty = (l) => ((l.liftoff - l.touchdown) % 1 + 1) % 1;
    const near = (a, b) => Math.abs(a - b) < 1e-9;
    const before = await gait();
    // Trot: LH's stance is [0.5, 1), a bar of its own to grab in its middle.
    const bar = page.getByRole('slider', { name: 'LH stance' }).first();
    const bb = await bar.boundingBox();
    const tb = await page.locator('.track[data-leg="LH"]').boundingBox();
    const y = bb.y + bb.height / 2;
    await page.mouse.move(bb.x + bb.width / 2, y);
    await page.mouse.down();
    // 0.2 of the cycle later: the stance now wraps past the cycle's end.
    await page.mouse.move(bb.x + bb.width / 2 + 0.2 * tb.width, y, { steps: 8 });
    await page.mouse.up();
    const after = await gait();
    const [b, a] = [before.legs.LH, after.legs.LH];
    console.log(`  ${c.name}: drag the LH bar: ${b.touchdown}-${b.liftoff} -> ${a.touchdown}-${a.liftoff}`);
    const shift = ((a.touchdown - b.touchdown) % 1 + 1) % 1;
    assert(Math.abs(shift - 0.2) < 0.021, `LH's touchdown moved by ${shift}, expected about 0.2`);
    assert(near(duty(a), duty(b)), `LH's duty factor ${duty(b)} -> ${duty(a)}`);
    assert(a.touchdown > a.liftoff, `LH's stance ${a.touchdown}-${a.liftoff} does not wrap`);
    for (const leg of ['LF', 'RF', 'RH']) assert(JSON.stringify(after.legs[leg]) === JSON.stringify(before.legs[leg]), `${leg} changed`);
    assert(await page.locator('.track[data-leg="LH"]').getAttribute('data-stance') === `${a.touchdown}-1,0-${a.liftoff}`, 'the timeline does not show the shifted stance');
    // The arrow keys on a bar shift by 0.01, both edges.
    await page.getByRole('slider', { name: 'LF stance' }).first().focus();
    await page.keyboard.press('ArrowLeft');
    const keyed = await gait();
    const [f0, f1] = [after.legs.LF, keyed.legs.LF];
    assert(near((f0.touchdown - f1.touchdown + 1) % 1, 0.01) && near((f0.liftoff - f1.liftoff + 1) % 1, 0.01), `ArrowLeft on LF's bar: ${f0.touchdown}-${f0.liftoff} -> ${f1.touchdown}-${f1.liftoff}`);
    // One drag, one change; the robot walks the shifted gait.
    await page.getByRole('button', { name: 'Undo' }).click();
    await page.getByRole('button', { name: 'Undo' }).click();
    assert(JSON.stringify(await gait()) === JSON.stringify(before), 'two Undos did not bring back the trot');
    await page.getByRole('button', { name: 'Redo' }).click();
    const s = await waitSim(page, 1.0);
    assert(!s.sim_error && s.base_position[2] > 0.3, `the shifted gait fails: ${s.sim_error} z ${s.base_position[2]}`);
  });

  await check(results, `${c.name}: Undo and Redo step through the gait's changes, a drag being one`, async () => {
    const gaitNow = () => page.evaluate(() => window.quadcore.gaitJson());
    const undoBtn = page.getByRole('button', { name: 'Undo' });
    const redoBtn = page.getByRole('button', { name: 'Redo' });
    await page.getByLabel('Gait preset').selectOption('trot');
    const trot = await gaitNow();
    await page.getByLabel('Gait preset').selectOption('pace');
    const g0 = await gaitNow();
    // A drag of many moves.
    await dragEdge(page, 'RF', 'liftoff', JSON.parse(g0).legs.RF.liftoff + 0.12, 10);
    const g1 = await gaitNow();
    assert(g1 !== g0, 'the drag changed nothing');
    await page.getByLabel('Gait preset').selectOption('bound');
    const g2 = await gaitNow();
    await undoBtn.click();
    assert(await gaitNow() === g1, 'Undo after a preset did not bring back the dragged gait');
    await undoBtn.click();
    assert(await gaitNow() === g0, 'a second Undo did not bring back the gait before the drag (a drag is one change)');
    assert(await page.getByLabel('Gait preset').inputValue() === 'pace', 'the preset select does not follow Undo');
    await undoBtn.click();
    assert(await gaitNow() === trot, 'a third Undo did not bring back the trot chosen before (none of the drag\'s moves is a change of its own)');
    await redoBtn.click();
    await redoBtn.click();
    assert(await gaitNow() === g1, 'Redo did not bring back the dragged gait');
    await page.keyboard.press('Control+Shift+Z');
    assert(await gaitNow() === g2, 'Ctrl+Shift+Z did not redo');
    assert(await redoBtn.isDisabled(), 'Redo enabled with nothing to redo');
    await page.keyboard.press('Control+z');
    assert(await gaitNow() === g1, 'Ctrl+Z did not undo');
    // A new change drops what could be redone.
    await page.getByLabel('Gait preset').selectOption('trot');
    assert(await redoBtn.isDisabled(), 'Redo still enabled after a new change');
    // The gait is the core's (gait_json reads the gait the controller was given).
    await undoBtn.click();
    assert(await gaitNow() === g1, 'Undo after the new change did not bring back the dragged gait');
    console.log(`  ${c.name}: undo/redo: pace -> drag RF liftoff ${JSON.parse(g0).legs.RF.liftoff} -> ${JSON.parse(g1).legs.RF.liftoff} -> bound, back and forth`);
  });

  await check(results, `${c.name}: save -> load round trip reproduces the gait JSON exactly`, async () => {
    const current = await page.evaluate(() => window.quadcore.gaitJson());
    const [download] = await Promise.all([
      page.waitForEvent('download', { timeout: 10_000 }),
      page.getByRole('button', { name: 'Save gait' }).click(),
    ]);
    const file = await download.path();
    const saved = await fsp.readFile(file, 'utf8');
    assert(saved === current, 'the saved file differs from gait_json()');
    await page.getByLabel('Gait preset').selectOption('pronk');
    assert(await page.evaluate(() => JSON.parse(window.quadcore.gaitJson()).name) === 'pronk', 'preset not applied');
    await page.setInputFiles('#gait-file', { name: download.suggestedFilename(), mimeType: 'application/json', buffer: Buffer.from(saved) });
    await page.waitForFunction((t) => window.quadcore.gaitJson() === t, saved, { timeout: 10_000 });
    console.log(`  ${c.name}: saved ${download.suggestedFilename()} (${saved.length} bytes) and loaded it back`);
  });

  await check(results, `${c.name}: the share URL reproduces the gait JSON and the command`, async () => {
    await setCommand(page, 0.2, -0.05, 0.1);
    const gait = await page.evaluate(() => window.quadcore.gaitJson());
    await page.getByRole('button', { name: 'Share link' }).click();
    const url = await page.getByLabel('Share URL').inputValue();
    assert(/[?&]gait=[A-Za-z0-9_-]+/.test(url) && /vx=0.2/.test(url), `share URL ${url}`);
    const other = await context.newPage();
    const errs = [];
    other.on('console', (m) => { if (m.type() === 'error') errs.push(m.text()); });
    other.on('pageerror', (e) => errs.push(e.message));
    try {
      await other.goto(url, { waitUntil: 'load' });
      await other.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, { timeout: CASE_TIMEOUT_MS });
      const got = await other.evaluate(() => ({ gait: window.quadcore.gaitJson(), vx: document.getElementById('vx').value, vy: document.getElementById('vy').value, wz: document.getElementById('wz').value, error: document.getElementById('error').textContent }));
      assert(got.gait === gait, `gait from the link differs:\n${got.gait}\nvs\n${gait}`);
      assert(Number(got.vx) === 0.2 && Number(got.vy) === -0.05 && Number(got.wz) === 0.1, `command from the link ${JSON.stringify(got)}`);
      assert(!got.error && errs.length === 0, `errors on the shared page: ${got.error} ${errs.join('; ')}`);
      console.log(`  ${c.name}: share URL (${url.length} chars) reproduced the gait`);
    } finally {
      await other.close();
    }
    await setCommand(page, 0);
  });

  await check(results, `${c.name}: a link written by the old page opens its gait; a broken link says why and changes nothing`, async () => {
    // Written by the page's JavaScript encoder before the codec moved into the core
    // (core/src/gait/share.rs has the same link in its tests).
    const old = 'gait=eyJmb3JtYXQiOiJxdWFkY29yZS1nYWl0IiwidmVyc2lvbiI6MSwibmFtZSI6Im15IHBhY2UsIMOpZGl0w6kgXCJ4XCIg4pyTIiwiY3ljbGVfcyI6MC43MywibGVncyI6eyJMRiI6eyJ0b3VjaGRvd24iOjAsImxpZnRvZmYiOjAuNn0sIlJGIjp7InRvdWNoZG93biI6MC41LCJsaWZ0b2ZmIjowLjF9LCJMSCI6eyJ0b3VjaGRvd24iOjVlLTcsImxpZnRvZmYiOjAuNn0sIlJIIjp7InRvdWNoZG93biI6MC41MSwibGlmdG9mZiI6MC4xMX19fQ&vx=0.35&vy=-0.05&wz=0.1';
    const keptBefore = await page.evaluate(() => window.localStorage.getItem('quadcore.gait.v1'));
    const open = async (query) => {
      const other = await context.newPage();
      const errs = [];
      other.on('console', (m) => { if (m.type() === 'error') errs.push(m.text()); });
      other.on('pageerror', (e) => errs.push(e.message));
      try {
        await other.goto(`${baseUrl}/index.html?${c.query}&${query}`, { waitUntil: 'load' });
        await other.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, { timeout: CASE_TIMEOUT_MS });
        return await other.evaluate((errs) => ({
          ready: window.quadcore.ready,
          gait: JSON.parse(window.quadcore.gaitJson()),
          vx: document.getElementById('vx').value,
          wz: document.getElementById('wz').value,
          preset: document.getElementById('preset').value,
          undo: document.getElementById('undo').disabled,
          error: document.getElementById('error').textContent,
          kept: window.localStorage.getItem('quadcore.gait.v1'),
          errs,
        }), errs);
      } finally {
        await other.close();
      }
    };
    const got = await open(old);
    assert(got.ready && got.errs.length === 0 && !got.error, `the old link: ${JSON.stringify(got)}`);
    assert(got.gait.name === 'my pace, édité "x" ✓' && got.gait.cycle_s === 0.73 && got.gait.legs.LH.touchdown === 5e-7 && got.gait.legs.RH.liftoff === 0.11, `the old link's gait: ${JSON.stringify(got.gait)}`);
    assert(Number(got.vx) === 0.35 && Number(got.wz) === 0.1, `the old link's command: ${got.vx}, ${got.wz}`);
    assert(got.preset === 'custom' && got.undo, `preset ${got.preset}, Undo disabled ${got.undo}: the opened gait starts the history`);
    assert(got.kept === keptBefore, 'opening a link replaced the kept gait');
    // Cut short in its gait: refused whole (its command too), the person's own gait used.
    const cut = await open(`${old.slice(0, 40)}&vx=0.3`);
    console.log(`  ${c.name}: a cut link: ${cut.error.slice(0, 160)}`);
    assert(cut.ready && /link could not be used/.test(cut.error) && /the link's gait/.test(cut.error), `a cut link: '${cut.error}'`);
    assert(Number(cut.vx) === 0, `a refused link set the command: vx ${cut.vx}`);
    const own = keptBefore ? JSON.parse(keptBefore) : JSON.parse(await page.evaluate(() => window.quadcore.designer.preset_json('trot')));
    assert(JSON.stringify(cut.gait) === JSON.stringify(own), `after a broken link the gait is ${JSON.stringify(cut.gait)}, not the person's own`);
    assert(cut.kept === keptBefore && cut.errs.length === 0, `a broken link changed the kept gait or logged errors: ${cut.errs}`);
    const junk = await open('gait=%zz');
    assert(/broken %-escape/.test(junk.error), `a broken escape: '${junk.error}'`);
  });

  await check(results, `${c.name}: the share link takes the gait and the command to quadctl (plan --link)`, async () => {
    await page.getByLabel('Gait preset').selectOption('pace');
    // An edited gait: RH's stance shifted, a cycle of 0.65 s.
    await page.getByRole('slider', { name: 'RH stance' }).first().focus();
    await page.keyboard.press('ArrowRight');
    await page.getByLabel('Cycle duration (s)').fill('0.65');
    await page.getByLabel('Cycle duration (s)').press('Enter');
    await setCommand(page, 0.3, 0.05, -0.2);
    const gait = JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    assert(gait.cycle_s === 0.65 && await page.getByLabel('Gait preset').inputValue() === 'custom', `the gait was not edited: ${JSON.stringify(gait)}`);
    await page.getByRole('button', { name: 'Share link' }).click();
    const url = await page.getByLabel('Share URL').inputValue();
    await setCommand(page, 0);
    const plan = (...extra) => {
      const r = spawnSync(QUADCTL, ['plan', '--link', url, ...extra, '--json'], { encoding: 'utf8', timeout: 60_000 });
      // 0: a feasible plan, 3: planned but infeasible (its verdict says why).
      assert(r.status === 0 || r.status === 3, `quadctl plan --link failed (${r.status}): ${r.stderr || r.error}`);
      const out = JSON.parse(r.stdout);
      assert(out.verdict.feasible === (r.status === 0), `the exit status ${r.status} and the verdict ${JSON.stringify(out.verdict)} disagree`);
      return out;
    };
    const p = plan();
    // Compared whatever the order of the keys (quadctl's JSON sorts them).
    const canon = (v) => (v && typeof v === 'object' ? `{${Object.keys(v).sort().map((k) => `${JSON.stringify(k)}:${canon(v[k])}`).join(',')}}` : JSON.stringify(v));
    assert(canon(p.gait_definition) === canon(gait), `quadctl planned another gait:\n${canon(p.gait_definition)}\nvs the page's\n${canon(gait)}`);
    assert(p.command.vx === 0.3 && p.command.vy === 0.05 && p.command.wz === -0.2, `quadctl's command ${JSON.stringify(p.command)}`);
    assert(p.segments.length > 0, 'quadctl planned no segment');
    // A flag after the link changes that part of the command only.
    const q = plan('--vx', '0.1');
    assert(q.command.vx === 0.1 && q.command.vy === 0.05, `with --vx after --link: ${JSON.stringify(q.command)}`);
    // A cut link is refused with the reason.
    const cut = spawnSync(QUADCTL, ['plan', '--link', url.slice(0, url.indexOf('gait=') + 20)], { encoding: 'utf8', timeout: 60_000 });
    assert(cut.status !== 0 && /--link: /.test(cut.stderr), `a cut link: status ${cut.status}, ${cut.stderr}`);
    console.log(`  ${c.name}: quadctl plan --link: ${p.gait} over ${p.horizon.toFixed(2)} s at (${p.command.vx}, ${p.command.vy}, ${p.command.wz}); a cut link: ${cut.stderr.trim().slice(0, 90)}`);
  });

  await check(results, `${c.name}: the speed check walks the gait at each speed in a worker while the view goes on`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await page.getByLabel('Speed check: up to (m/s or rad/s)').selectOption('0.5');
    // Watched from inside the page: the live simulation's time and the wall
    // clock from the click to the check's end.
    const live = page.evaluate(async () => {
      const q = window.quadcore;
      const [t0, w0] = [q.state().time, performance.now()];
      document.getElementById('check-speeds').click();
      const stopOffered = document.getElementById('check-speeds').textContent === 'Stop check';
      await new Promise((done) => {
        const poll = setInterval(() => { if (!q.speedCheck().running) { clearInterval(poll); done(); } }, 50);
      });
      return { simS: q.state().time - t0, wallS: (performance.now() - w0) / 1000, stopOffered };
    });
    const l = await withTimeout(live, 180_000, 'the speed check');
    const r = await page.evaluate(() => window.quadcore.speedCheck());
    console.log(`  ${c.name}: speed check: ${r.text.replace(/\s+/g, ' ').trim()} (in ${l.wallS.toFixed(1)} s; the live simulation went on ${l.simS.toFixed(1)} s meanwhile)`);
    assert(l.stopOffered, 'the button does not offer to stop the check');
    assert(r.trials.length === 2 && r.trials.map((t) => t.command[0]).join() === '0.25,0.5', `trials ${JSON.stringify(r.trials.map((t) => t.command))}`);
    assert(r.trials.every((t) => t.robot === DEFAULT_ROBOT), `trials of ${r.trials.map((t) => t.robot)}`);
    for (const t of r.trials) {
      assert(t.walks && t.fell_at == null && Math.abs(t.reached[0] - t.command[0]) < 0.1, `the trot at ${t.command[0]} m/s: ${JSON.stringify(t)}`);
      assert(Math.abs(t.walked_s - 4) < 0.01, `walked ${t.walked_s} s`);
    }
    assert(r.summary === 'Walks every speed checked, up to 0.50 m/s forward.', `summary: ${r.summary}`);
    assert(/0\.25 m\/s: walks, reaching 0\.2\d m\/s/.test(r.text), `results: ${r.text}`);
    // The page's own simulation ran on meanwhile (a check on the page's thread
    // would stall it for the whole check): the check is not on its thread.
    assert(l.simS > 0.3 * l.wallS, `the live simulation advanced ${l.simS.toFixed(2)} s in the check's ${l.wallS.toFixed(2)} s`);
    // Turning, the other two axes as the command set (here zero).
    await page.getByLabel('Speed check: along').selectOption('yaw');
    await page.getByRole('button', { name: 'Check speeds' }).click();
    await page.waitForFunction(() => !window.quadcore.speedCheck().running, null, { timeout: 180_000, polling: 250 });
    const turn = await page.evaluate(() => window.quadcore.speedCheck());
    console.log(`  ${c.name}: speed check turning: ${turn.text.replace(/\s+/g, ' ').trim()}`);
    assert(turn.trials.map((t) => t.command.join()).join(' ') === '0,0,0.25 0,0,0.5', `turning trials ${JSON.stringify(turn.trials.map((t) => t.command))}`);
    assert(turn.trials.every((t) => t.walks && Math.abs(t.reached[2] - t.command[2]) < 0.1), `turning: ${JSON.stringify(turn.trials)}`);
    assert(turn.summary === 'Walks every speed checked, up to 0.50 rad/s turning left.', `summary: ${turn.summary}`);
    await page.getByLabel('Speed check: along').selectOption('forward');
    // A change of gait during a check stops it: its results would be of another gait.
    await page.getByLabel('Speed check: up to (m/s or rad/s)').selectOption('1');
    await page.getByRole('button', { name: 'Check speeds' }).click();
    await page.getByLabel('Gait preset').selectOption('pace');
    await page.waitForFunction(() => /the gait or the robot changed/.test(window.quadcore.speedCheck().text), null, { timeout: 120_000, polling: 250 });
    const stopped = await page.evaluate(() => window.quadcore.speedCheck());
    assert(!stopped.running && stopped.trials.length === 0, `after the change: ${JSON.stringify(stopped)}`);
    assert(await page.getByRole('button', { name: 'Check speeds' }).isVisible(), 'the button still says Stop check');
  }, async () => {
    await page.getByLabel('Gait preset').selectOption('trot');
  });

  await check(results, `${c.name}: a search runs its variants in a worker beside the view, and a point of its plot loads that gait as one edit`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await page.getByLabel('Search: forward speed (m/s)').fill('0.5');
    await page.getByLabel('Search: variants').selectOption('8');
    // At full speed: the pacing that keeps the view's frame rate is the benchmark's to measure.
    await page.getByLabel("keep the view's fps").uncheck();
    const live = page.evaluate(async () => {
      const q = window.quadcore;
      const [t0, w0] = [q.state().time, performance.now()];
      document.getElementById('search-start').click();
      const stopOffered = document.getElementById('search-start').textContent === 'Stop search';
      await new Promise((done) => {
        const poll = setInterval(() => { if (!q.search().running) { clearInterval(poll); done(); } }, 100);
      });
      return { simS: q.state().time - t0, wallS: (performance.now() - w0) / 1000, stopOffered };
    });
    const l = await withTimeout(live, 300_000, 'the search');
    const r = await page.evaluate(() => window.quadcore.search());
    console.log(`  ${c.name}: search: ${r.text} (in ${l.wallS.toFixed(1)} s; the live simulation went on ${l.simS.toFixed(1)} s meanwhile)`);
    assert(l.stopOffered, 'the button does not offer to stop the search');
    assert(!r.error && r.done === 8 && r.budget === 8 && r.ranking.length === 8, `search state: ${JSON.stringify({ done: r.done, error: r.error, n: r.ranking.length })}`);
    // The first variant is the starting gait, and the trot walks 0.5 m/s.
    const start = r.ranking.find((v) => v.id === 0);
    assert(start && start.walks && start.cost_of_transport > 0.05 && start.cost_of_transport < 5, `the starting trot: ${JSON.stringify(start)}`);
    // Gait files compared leg by leg (the keys' order is the writer's).
    const sameGait = (a, b) => a.cycle_s === b.cycle_s && ['LF', 'RF', 'LH', 'RH'].every((k) => a.legs[k].touchdown === b.legs[k].touchdown && a.legs[k].liftoff === b.legs[k].liftoff);
    assert(sameGait(start.gait, JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()))), 'variant 0 is not the gait searched from');
    // Best first; the front holds walking variants only; every walking one is drawn.
    for (let i = 1; i < r.ranking.length; i++) assert(r.ranking[i - 1].objective <= r.ranking[i].objective, 'the ranking is not sorted');
    const walking = r.ranking.filter((v) => v.walks);
    assert(r.front.length > 0 && r.front.every((id) => walking.some((v) => v.id === id)), `front ${r.front}`);
    assert(r.points.length === walking.length, `${r.points.length} points drawn for ${walking.length} walking variants`);
    assert(l.simS > 0.3 * l.wallS, `the live simulation advanced ${l.simS.toFixed(2)} s in the search's ${l.wallS.toFixed(2)} s`);
    // A click on the plot's best point loads that variant's gait: one edit, undone by Undo.
    const before = await page.evaluate(() => window.quadcore.gaitJson());
    // A point other than the starting gait's (loading that one changes nothing).
    const target = r.points.find((p) => p.id !== 0 && r.front.includes(p.id)) ?? r.points.find((p) => p.id !== 0);
    assert(target, `no walking variant but the start: ${JSON.stringify(r.points)}`);
    await page.locator('#search-plot').click({ position: { x: target.x, y: target.y } });
    const loaded = JSON.parse(await page.evaluate(() => window.quadcore.gaitJson()));
    const chosen = r.ranking.find((v) => v.id === target.id);
    assert(sameGait(loaded, chosen.gait), `loaded ${JSON.stringify(loaded)} for variant ${JSON.stringify(chosen.gait)}`);
    await page.getByRole('button', { name: 'Undo' }).click();
    assert(await page.evaluate(() => window.quadcore.gaitJson()) === before, 'Undo did not bring the gait back');
  }, async () => {
    await page.getByLabel("keep the view's fps").check();
    await page.getByLabel('Gait preset').selectOption('trot');
  });

  await check(results, `${c.name}: a malformed gait and a malformed URDF show an error and change nothing`, async () => {
    await page.evaluate(() => { document.getElementById('error').textContent = ''; });
    const before = await page.evaluate(() => ({ gait: window.quadcore.gaitJson(), name: window.quadcore.designer.robot_name(), t: window.quadcore.state().time }));
    await page.setInputFiles('#gait-file', { name: 'broken.gait.json', mimeType: 'application/json', buffer: Buffer.from('{"format": "quadcore-gait", "version": 1, "name": "x", "cycle_s": ') });
    await page.waitForFunction(() => document.getElementById('error').textContent.length > 0, null, { timeout: 10_000 });
    const gaitErr = await page.getByRole('alert').textContent();
    const api = await page.evaluate(() => {
      const g = JSON.parse(window.quadcore.gaitJson());
      g.cycle_s = -1;
      try { window.quadcore.designer.set_gait_json(JSON.stringify(g)); return null; } catch (e) { return String(e.message || e); }
    });
    await page.evaluate(() => { document.getElementById('error').textContent = ''; });
    await page.setInputFiles('#urdf-file', { name: 'bad.urdf', mimeType: 'application/xml', buffer: Buffer.from('<robot name="x"><link name="base"/></robot>') });
    await page.waitForFunction(() => document.getElementById('error').textContent.length > 0, null, { timeout: 10_000 });
    const urdfErr = await page.getByRole('alert').textContent();
    await sleep(300);
    const after = await page.evaluate(() => ({ gait: window.quadcore.gaitJson(), name: window.quadcore.designer.robot_name(), t: window.quadcore.state().time, panel: document.getElementById('robot-name').textContent }));
    console.log(`  ${c.name}: bad gait file: ${gaitErr.slice(0, 140)}`);
    console.log(`  ${c.name}: bad gait via API: ${api}`);
    console.log(`  ${c.name}: bad URDF: ${urdfErr.slice(0, 140)}`);
    assert(/gait/i.test(gaitErr), `gait error text: ${gaitErr}`);
    assert(api && /cycle/i.test(api), `set_gait_json accepted a negative cycle (${api})`);
    assert(after.gait === before.gait, 'the gait changed after bad input');
    assert(after.name === before.name && after.panel === before.name, `robot changed: ${before.name} -> ${after.name}`);
    assert(after.t >= before.t, `the simulation restarted (time ${before.t} -> ${after.t})`);
  });

  await check(results, `${c.name}: Pause holds the simulation, Step advances one 2.5 ms tick, slow motion runs at its speed`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0.3);
    await waitSim(page, 0.5);
    await page.getByRole('button', { name: 'Pause' }).click();
    const resume = page.getByRole('button', { name: 'Resume' });
    assert(await resume.getAttribute('aria-pressed') === 'true', 'the pause button does not say it is pressed');
    const t0 = (await simState(page)).time;
    await sleep(400);
    const held = await simState(page);
    assert(held.paused && held.time === t0, `paused: time ${t0} -> ${held.time}`);
    await page.waitForFunction(() => /paused/.test(document.getElementById('status').textContent), null, { timeout: 5_000 });
    // A step is one 400 Hz control tick: the plant's 1 ms steps up to the next
    // tick, 2 or 3 ms, and four of them 10 ms give or take a step.
    const times = [t0];
    for (let i = 0; i < 4; i++) {
      await page.getByRole('button', { name: 'Step' }).click();
      times.push((await simState(page)).time);
    }
    const steps = times.slice(1).map((t, i) => 1000 * (t - times[i]));
    console.log(`  ${c.name}: paused at ${t0.toFixed(4)} s; each Step advanced ${steps.map((d) => d.toFixed(3)).join(', ')} ms`);
    assert(steps.every((d) => Math.abs(d - 2) < 1e-6 || Math.abs(d - 3) < 1e-6), `Step advanced ${steps} ms, not one tick each`);
    assert(Math.abs(1000 * (times[4] - t0) - 10) <= 1 + 1e-6, `4 steps advanced ${1000 * (times[4] - t0)} ms`);
    // Slow motion: simulated over wall time, measured in the page.
    await page.getByLabel('Simulation speed').selectOption('0.25');
    await resume.click();
    assert(await page.getByRole('button', { name: 'Pause' }).getAttribute('aria-pressed') === 'false', 'Resume did not resume');
    await sleep(300);
    const a = await page.evaluate(() => ({ t: window.quadcore.state().time, w: performance.now() }));
    await sleep(2000);
    const b = await page.evaluate(() => ({ t: window.quadcore.state().time, w: performance.now(), s: window.quadcore.state() }));
    const rate = (b.t - a.t) / ((b.w - a.w) / 1000);
    console.log(`  ${c.name}: at 0.25x: ${rate.toFixed(3)} simulated s per wall s`);
    assert(b.s.speed === 0.25, `speed in the state is ${b.s.speed}`);
    // Not a speed test: it only has to be slow motion, well below 1x and not stopped.
    assert(rate > 0.1 && rate < 0.4, `at 0.25x the simulation runs at ${rate.toFixed(3)}x`);
    await page.getByLabel('Simulation speed').selectOption('1');
    assert((await simState(page)).speed === 1, 'speed not back to 1');
  }, async () => {
    await page.getByLabel('Simulation speed').selectOption('1');
    await running(page);
  });

  await check(results, `${c.name}: the status says the browser cannot keep up only once the simulation has lagged for 2 s`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    // At half speed the page keeps its pace on a loaded two-core machine
    // (at full speed the trot's plans took it to 0.94 of real time there),
    // and 12x throttling still puts it far behind.
    await page.getByLabel('Simulation speed').selectOption('0.5');
    await waitSim(page, 0.5);
    const cdp = await context.newCDPSession(page);
    const samples = [];
    const sample = async () => {
      const x = await page.evaluate(() => ({ w: performance.now(), s: window.quadcore.state(), status: document.getElementById('status').textContent }));
      samples.push({ w: x.w, behind: x.s.real_time_factor < 0.95 * x.s.speed, warned: /cannot simulate in real time/.test(x.status), rtf: x.s.real_time_factor });
    };
    // Before: at its pace, nothing said (waited for, up to 10 s). The page's
    // 2 s cannot start before this.
    const calmBy = Date.now() + 10_000;
    let calm;
    do {
      await sample();
      calm = samples.pop();
      if (!calm.behind && !calm.warned) break;
      await sleep(200);
    } while (Date.now() < calmBy);
    assert(!calm.behind && !calm.warned, `before throttling: real-time factor ${calm.rtf}, warned ${calm.warned}`);
    try {
      // A slow machine, made by throttling the page's CPU.
      await cdp.send('Emulation.setCPUThrottlingRate', { rate: 12 });
      const end = Date.now() + 8000;
      while (Date.now() < end && !samples.some((x) => x.warned)) { await sample(); await sleep(100); }
    } finally {
      await cdp.send('Emulation.setCPUThrottlingRate', { rate: 1 });
      await cdp.detach();
    }
    const firstBehind = samples.find((x) => x.behind);
    const firstWarned = samples.find((x) => x.warned);
    console.log(`  ${c.name}: throttled 12x: real-time factor ${samples.at(-1).rtf.toFixed(2)}; behind from ${firstBehind ? (firstBehind.w - calm.w).toFixed(0) : '-'} ms, said from ${firstWarned ? (firstWarned.w - calm.w).toFixed(0) : '-'} ms after the throttling began`);
    assert(firstBehind, 'throttled 12x, the simulation still kept real time');
    assert(firstWarned, 'the status never said the simulation cannot keep up');
    // The page's own clock starts at its first status refresh that sees it
    // behind, after the throttling began: whatever this test's sampling.
    assert(firstWarned.w - calm.w >= 2000, `said ${(firstWarned.w - calm.w).toFixed(0)} ms after the throttling began`);
    assert(samples.filter((x) => x.warned).every((x) => x.behind), 'said while keeping real time');
    // Unthrottled, the warning goes once the figure recovers.
    await page.waitForFunction(() => !/cannot simulate/.test(document.getElementById('status').textContent), null, { timeout: 15_000 });
    await page.getByLabel('Simulation speed').selectOption('1');
  });

  await check(results, `${c.name}: mouse and touch move the camera: drag orbits, right or shift drag pans, the wheel and a pinch zoom`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 0.3);
    await page.getByRole('button', { name: 'Pause' }).click();
    const cam = () => page.evaluate(() => window.quadcore.designer.camera());
    // The middle of the view has no panel over it at 960x640.
    const [x0, y0] = [460, 420];
    const drag = async (dx, dy, opts = {}) => {
      await page.mouse.move(x0, y0);
      if (opts.shift) await page.keyboard.down('Shift');
      await page.mouse.down({ button: opts.button || 'left' });
      await page.mouse.move(x0 + dx, y0 + dy, { steps: 5 });
      await page.mouse.up({ button: opts.button || 'left' });
      if (opts.shift) await page.keyboard.up('Shift');
    };
    const near = (a, b, tol) => Math.abs(a - b) <= tol;
    const c0 = await cam();
    const shot0 = PNG.sync.read(await page.locator('#view').screenshot());
    await drag(100, 0);
    const c1 = await cam();
    assert(near(c1.yaw, c0.yaw - 0.8, 1e-4) && c1.pitch === c0.pitch && c1.distance === c0.distance, `a 100 px drag to the right: ${JSON.stringify(c0)} -> ${JSON.stringify(c1)}`);
    await sleep(100);
    const shot1 = PNG.sync.read(await page.locator('#view').screenshot());
    let changed = 0;
    for (let i = 0; i < shot0.data.length; i += 4) {
      if (Math.abs(shot0.data[i] - shot1.data[i]) + Math.abs(shot0.data[i + 1] - shot1.data[i + 1]) + Math.abs(shot0.data[i + 2] - shot1.data[i + 2]) > 30) changed++;
    }
    console.log(`  ${c.name}: orbit by 0.8 rad changed ${changed} of ${shot0.width * shot0.height} pixels`);
    assert(changed > 0.05 * shot0.width * shot0.height, `the view barely changed after orbiting (${changed} px)`);
    // Down raises the eye, within the pitch limits [-0.2, 1.5] rad.
    await drag(0, 50);
    const c2 = await cam();
    assert(near(c2.pitch, c1.pitch + 0.4, 1e-4) && c2.yaw === c1.yaw, `a 50 px drag down: pitch ${c1.pitch} -> ${c2.pitch}`);
    await drag(0, -150);
    assert(near((await cam()).pitch, -0.2, 1e-6), `pitch is not held at its lower limit -0.2: ${(await cam()).pitch}`);
    await drag(0, 200);
    await drag(0, 200);
    assert(near((await cam()).pitch, 1.5, 1e-6), `pitch is not held at its upper limit 1.5: ${(await cam()).pitch}`);
    await drag(0, -130);
    // Pan: the ground follows the cursor, so the target moves by the drag's length in metres.
    const pan = async (opts) => {
      const before = await cam();
      await drag(80, 0, opts);
      const after = await cam();
      const metresPerPx = (2 * before.distance * Math.tan(0.5 * (45 * Math.PI) / 180)) / 640;
      const d = [0, 1, 2].map((k) => after.target[k] - before.target[k]);
      // Screen right on the ground is (-sin yaw, cos yaw, 0); the target moves against the drag.
      const along = -d[0] * -Math.sin(before.yaw) - d[1] * Math.cos(before.yaw);
      assert(after.yaw === before.yaw && after.pitch === before.pitch && after.distance === before.distance, `a pan rotated or zoomed: ${JSON.stringify(before)} -> ${JSON.stringify(after)}`);
      assert(near(along, 80 * metresPerPx, 0.02 * 80 * metresPerPx) && Math.abs(d[2]) < 1e-6, `a ${JSON.stringify(opts)} pan of 80 px moved the target by ${d.map((v) => v.toFixed(4))} (expected ${(80 * metresPerPx).toFixed(4)} m against screen right)`);
      return along;
    };
    const panned = await pan({ button: 'right' });
    await pan({ shift: true });
    console.log(`  ${c.name}: an 80 px pan moved the target ${(100 * panned).toFixed(1)} cm`);
    // The wheel: one notch of 100 px zooms out by e^0.1; a huge one stops at the nearest allowed distance.
    await page.mouse.move(x0, y0);
    const w0 = await cam();
    await page.mouse.wheel(0, 100);
    await page.waitForFunction((d) => window.quadcore.designer.camera().distance !== d, w0.distance, { timeout: 5_000 });
    const w1 = await cam();
    assert(near(w1.distance / w0.distance, Math.exp(0.1), 1e-3), `a 100 px wheel: distance ${w0.distance} -> ${w1.distance}`);
    await page.mouse.wheel(0, -20000);
    await page.waitForFunction(() => window.quadcore.designer.camera().distance < 0.31, null, { timeout: 5_000 });
    const w2 = await cam();
    assert(near(w2.distance, 0.3, 1e-6), `zoomed in past the limit: distance ${w2.distance}`);
    await page.mouse.wheel(0, 2000);
    // Touch, through the browser's input pipeline: one finger orbits, two pinch and pan.
    const cdp = await context.newCDPSession(page);
    try {
      const touch = (type, points) => cdp.send('Input.dispatchTouchEvent', { type, touchPoints: points.map(([x, y], id) => ({ x, y, id })) });
      const t0 = await cam();
      await touch('touchStart', [[x0, y0]]);
      for (let k = 1; k <= 5; k++) await touch('touchMove', [[x0 + 10 * k, y0]]);
      await touch('touchEnd', []);
      const t1 = await cam();
      assert(near(t1.yaw, t0.yaw - 0.4, 1e-4), `a 50 px one-finger drag: yaw ${t0.yaw} -> ${t1.yaw}`);
      // Two fingers 100 px apart spread to 200 px: the distance halves.
      await touch('touchStart', [[x0 - 50, y0], [x0 + 50, y0]]);
      for (let k = 1; k <= 10; k++) await touch('touchMove', [[x0 - 50 - 5 * k, y0], [x0 + 50 + 5 * k, y0]]);
      await touch('touchEnd', []);
      const t2 = await cam();
      const ratio = t2.distance / t1.distance;
      assert(near(ratio, 0.5, 1e-3) && t2.yaw === t1.yaw, `a pinch from 100 to 200 px: distance ${t1.distance} -> ${t2.distance} (x${ratio.toFixed(3)}), yaw ${t1.yaw} -> ${t2.yaw}`);
      // Two fingers moving together pan.
      await touch('touchStart', [[x0 - 50, y0], [x0 + 50, y0]]);
      for (let k = 1; k <= 5; k++) await touch('touchMove', [[x0 - 50 + 10 * k, y0], [x0 + 50 + 10 * k, y0]]);
      await touch('touchEnd', []);
      const t3 = await cam();
      const moved = Math.hypot(t3.target[0] - t2.target[0], t3.target[1] - t2.target[1]);
      console.log(`  ${c.name}: touch: one finger yaw ${t0.yaw.toFixed(3)} -> ${t1.yaw.toFixed(3)}, pinch x${ratio.toFixed(3)}, two-finger pan ${(100 * moved).toFixed(1)} cm`);
      assert(moved > 0.005 && near(t3.distance, t2.distance, 1e-4 * t2.distance), `a two-finger move: target moved ${moved} m, distance ${t2.distance} -> ${t3.distance}`);
    } finally {
      await cdp.detach().catch(() => {});
    }
    // Reset view (or a double-click) brings back the view the page started with.
    await page.getByRole('button', { name: 'Reset view' }).click();
    await sleep(100);
    const r = await cam();
    const base = (await simState(page)).base_position;
    // Framed as the robot stands now, close to how it stood at the start.
    assert(r.yaw === c0.yaw && r.pitch === c0.pitch && near(r.distance, c0.distance, 0.03 * c0.distance), `Reset view: ${JSON.stringify(r)}, the start was ${JSON.stringify(c0)}`);
    assert(near(r.target[0], base[0], 1e-4) && near(r.target[1], base[1], 1e-4) && near(r.target[2], c0.target[2], 0.02), `Reset view looks at ${r.target}, the robot is at ${base}`);
    await page.mouse.wheel(0, 300);
    await page.mouse.dblclick(x0, y0);
    await page.waitForFunction((d) => window.quadcore.designer.camera().distance === d, r.distance, { timeout: 5_000 });
  }, async () => {
    await page.evaluate(() => window.quadcore.designer.reset_view());
    await running(page);
  });

  await check(results, `${c.name}: the camera follows the walking robot, and stays put with Follow off`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0.3);
    await waitSim(page, 1.0);
    const look = () => page.evaluate(() => ({ cam: window.quadcore.designer.camera(), base: window.quadcore.state().base_position }));
    const a = await look();
    await waitSim(page, 1.0);
    const b = await look();
    const offA = a.cam.target[0] - a.base[0];
    const offB = b.cam.target[0] - b.base[0];
    assert(b.base[0] - a.base[0] > 0.15, `the robot did not walk (x ${a.base[0]} -> ${b.base[0]})`);
    assert(a.cam.follow && Math.abs(offB - offA) < 0.03, `following: the target kept ${offA.toFixed(3)} m, then ${offB.toFixed(3)} m from the base`);
    await page.getByLabel('Follow robot', { exact: true }).uncheck();
    const c0 = await look();
    await waitSim(page, 1.0);
    const c1 = await look();
    console.log(`  ${c.name}: follow: target - base ${offA.toFixed(3)} / ${offB.toFixed(3)} m; off: target ${c0.cam.target[0].toFixed(3)} -> ${c1.cam.target[0].toFixed(3)} while the base went ${c0.base[0].toFixed(3)} -> ${c1.base[0].toFixed(3)}`);
    assert(!c1.cam.follow && c1.cam.target.every((v, k) => v === c0.cam.target[k]), `Follow off, the target moved: ${c0.cam.target} -> ${c1.cam.target}`);
    assert(c1.base[0] - c0.base[0] > 0.15, 'the robot stopped walking');
    await page.getByLabel('Follow robot', { exact: true }).check();
    await waitSim(page, 0.3);
    // Following again from where the view is: the target keeps the offset it had when turned on.
    const d0 = await look();
    await waitSim(page, 0.5);
    const d1 = await look();
    const [o0, o1] = [d0.cam.target[0] - d0.base[0], d1.cam.target[0] - d1.base[0]];
    assert(d1.cam.follow && d1.base[0] - d0.base[0] > 0.08 && Math.abs(o1 - o0) < 0.03, `Follow on again: target - base ${o0.toFixed(3)} -> ${o1.toFixed(3)} m while the base went ${d0.base[0].toFixed(3)} -> ${d1.base[0].toFixed(3)}`);
  }, async () => {
    await page.getByLabel('Follow robot', { exact: true }).check();
    await page.evaluate(() => window.quadcore.designer.reset_view());
    await setCommand(page, 0);
  });

  await check(results, `${c.name}: a gamepad's sticks command the robot, outside their deadzone`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 0.8);
    // Headless Chromium has no gamepad: stand one in for navigator.getGamepads (what the page polls each frame).
    const pad = (axes) => page.evaluate((axes) => {
      const pads = axes ? [{ id: 'Test pad (STANDARD GAMEPAD)', axes, buttons: [] }] : [];
      Object.defineProperty(navigator, 'getGamepads', { value: () => pads, configurable: true });
    }, axes);
    const source = () => page.locator('#input-source').textContent();
    const limits = await page.evaluate(() => ['vx', 'vy', 'wz'].map((id) => Number(document.getElementById(id).max)));
    // The sliders end at the loop's limits, which the core owns.
    const core = await page.evaluate(() => Array.from(window.quadcore.designer.command_limits()));
    assert(limits.every((l, k) => l === core[k]), `sliders end at ${limits}, the core's limits are ${core}`);
    try {
      await pad([0.1, -0.1, 0.1, 0]);
      await waitSim(page, 0.1);
      const idle = await simState(page);
      assert(idle.command.every((v) => v === 0) && !/from the gamepad/.test(await source()), `inside the deadzone: command ${idle.command}, '${await source()}'`);
      await pad([0, -0.6, 0, 0]);
      const s0 = await waitSim(page, 0.1);
      const s1 = await waitSim(page, 1.5);
      const dx = s1.base_position[0] - s0.base_position[0];
      console.log(`  ${c.name}: gamepad left stick 0.6 forward: command ${s1.command.map((v) => v.toFixed(2))}, x advanced ${dx.toFixed(3)} m in 1.5 s, '${await source()}'`);
      assert(Math.abs(s1.command[0] - 0.6 * limits[0]) < 1e-9 && s1.command[1] === 0 && s1.command[2] === 0, `command ${s1.command} for a 0.6 forward stick (limit ${limits[0]})`);
      assert(/command from the gamepad \(Test pad/.test(await source()), `input source: '${await source()}'`);
      assert(dx > 0.1, `x advanced only ${dx.toFixed(3)} m`);
      // Stick left and right stick right: lateral left, yaw clockwise.
      await pad([-0.5, 0, 0.5, 0]);
      const s2 = await waitSim(page, 0.1);
      assert(Math.abs(s2.command[1] - 0.5 * limits[1]) < 1e-9 && Math.abs(s2.command[2] + 0.5 * limits[2]) < 1e-9 && s2.command[0] === 0, `command ${s2.command} for sticks left / right`);
    } finally {
      await pad(null);
    }
    const s3 = await waitSim(page, 0.1);
    assert(s3.command.every((v) => v === 0) && !/from the gamepad/.test(await source()), `after the pad left: command ${s3.command}, '${await source()}'`);
  });

  await check(results, `${c.name}: Overlays off hides the planner's drawings, on shows them again`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0.3);
    // A fixed resolution: Auto may change it between the shots compared.
    await page.getByLabel('Drawing resolution').selectOption('0.75');
    await waitSim(page, 1.0);
    await page.getByRole('button', { name: 'Pause' }).click();
    const shot = async () => {
      // The view alone: the panels (which scroll when the checkbox is clicked) hidden.
      await page.evaluate(() => { for (const el of document.querySelectorAll('.panel')) el.style.visibility = 'hidden'; });
      await sleep(150);
      const png = PNG.sync.read(await page.locator('#view').screenshot());
      await page.evaluate(() => { for (const el of document.querySelectorAll('.panel')) el.style.visibility = ''; });
      return { png, segs: await page.evaluate(() => window.quadcore.designer.overlay_segment_count()) };
    };
    const diff = (p, q) => {
      let n = 0;
      for (let i = 0; i < p.data.length; i += 4) {
        if (Math.abs(p.data[i] - q.data[i]) + Math.abs(p.data[i + 1] - q.data[i + 1]) + Math.abs(p.data[i + 2] - q.data[i + 2]) > 30) n++;
      }
      return n;
    };
    const on = await shot();
    await page.getByLabel('Overlays', { exact: true }).uncheck();
    const off = await shot();
    await page.getByLabel('Overlays', { exact: true }).check();
    const again = await shot();
    const [gone, back] = [diff(on.png, off.png), diff(on.png, again.png)];
    console.log(`  ${c.name}: overlays: ${on.segs} segments on, ${off.segs} off; ${gone} px change when hidden, ${back} px differ when shown again`);
    assert(on.segs > 50 && off.segs === 0 && again.segs === on.segs, `overlay segments ${on.segs} / ${off.segs} / ${again.segs}`);
    assert(gone > 2000, `hiding the overlays changed only ${gone} px`);
    assert(back < 0.05 * gone, `showing them again does not restore the view (${back} px differ)`);
  }, async () => {
    await page.getByLabel('Overlays', { exact: true }).check();
    await page.getByLabel('Drawing resolution').selectOption('auto');
    await running(page);
  });

  await check(results, `${c.name}: a third-party robot from a file (Go1, whose visuals are meshes) stands and trots`, async () => {
    await page.getByLabel('Gait preset').selectOption('trot');
    const text = fs.readFileSync(erdRobot('go1_description/urdf/go1.urdf'), 'utf8');
    await page.setInputFiles('#urdf-file', { name: 'go1.urdf', mimeType: 'application/xml', buffer: Buffer.from(text) });
    await page.waitForFunction(() => window.quadcore.designer.robot_name() === 'go1', null, { timeout: 10_000 });
    assert(await page.locator('#robot-name').textContent() === 'go1', 'the panel does not name the Go1');
    await setCommand(page, 0.2);
    await waitSim(page, 1.5);
    const s0 = await simState(page);
    const { minZ, s } = await watchHeight(page, 2.0);
    const dx = s.base_position[0] - s0.base_position[0];
    const status = await page.locator('#status').textContent();
    const stats = await hideShot(`${c.name}-go1.png`);
    console.log(`  ${c.name}: Go1: lowest base ${minZ.toFixed(3)} m (falls below ${s.fall_height.toFixed(3)}), walked ${dx.toFixed(3)} m in 2 s at 0.2 m/s, ${await page.evaluate(() => window.quadcore.designer.triangle_count())} triangles, ${stats.distinctColours} colours`);
    assert(!s.fallen && minZ > 0.3 && !s.sim_error, `the Go1 fell: lowest base ${minZ}, ${s.sim_error}`);
    assert(dx > 0.2, `the Go1 walked ${dx.toFixed(3)} m`);
    assert(!/fallen/.test(status), `status: ${status}`);
    // The speed check runs the robot loaded from the file, not the default one.
    await page.getByLabel('Speed check: up to (m/s or rad/s)').selectOption('0.5');
    await page.getByRole('button', { name: 'Check speeds' }).click();
    await page.waitForFunction(() => !window.quadcore.speedCheck().running, null, { timeout: 180_000, polling: 250 });
    const chk = await page.evaluate(() => window.quadcore.speedCheck());
    console.log(`  ${c.name}: Go1 speed check: ${chk.text.replace(/\s+/g, ' ').trim()}`);
    assert(chk.trials.length === 2 && chk.trials.every((t) => t.robot === 'go1'), `the check ran ${JSON.stringify(chk.trials.map((t) => [t.robot, t.command[0]]))}`);
    assert(chk.trials[0].walks, `the Go1 does not walk 0.25 m/s in the check: ${JSON.stringify(chk.trials[0])}`);
  }, async () => {
    await setCommand(page, 0);
    await page.getByRole('button', { name: 'Default robot' }).click();
  });

  await check(results, `${c.name}: the gait and a loaded robot are kept for the next visit; Default robot forgets the robot; a bad kept gait is set aside`, async () => {
    const reload = async () => {
      await page.reload({ waitUntil: 'load' });
      await page.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, { timeout: CASE_TIMEOUT_MS });
      assert(await page.evaluate(() => window.quadcore.ready), 'the designer did not start after a reload');
      return page.evaluate(() => ({ gait: window.quadcore.gaitJson(), name: window.quadcore.designer.robot_name(), panel: document.getElementById('robot-name').textContent, error: document.getElementById('error').textContent }));
    };
    await restart(page, 'pace');
    await page.getByLabel('Cycle duration (s)').fill('0.7');
    await page.getByLabel('Cycle duration (s)').press('Enter');
    await page.evaluate(() => document.activeElement && document.activeElement.blur());
    const gait = await page.evaluate(() => window.quadcore.gaitJson());
    assert(JSON.parse(gait).cycle_s === 0.7, `cycle not edited: ${gait}`);
    const urdf = (await page.evaluate(() => window.quadcore.defaultUrdf())).replace('name="quadcore_dog"', 'name="kept_dog"');
    await page.setInputFiles('#urdf-file', { name: 'kept.urdf', mimeType: 'application/xml', buffer: Buffer.from(urdf) });
    await page.waitForFunction(() => window.quadcore.designer.robot_name() === 'kept_dog', null, { timeout: 10_000 });
    const back = await reload();
    console.log(`  ${c.name}: after a reload: robot '${back.name}', gait ${JSON.parse(back.gait).name} at ${JSON.parse(back.gait).cycle_s} s`);
    assert(back.gait === gait, `the gait after a reload differs:\n${back.gait}\nvs\n${gait}`);
    assert(back.name === 'kept_dog' && back.panel === 'kept_dog' && !back.error, `robot after a reload: ${JSON.stringify(back)}`);
    assert(await page.getByRole('button', { name: 'Undo' }).isDisabled(), 'the gait kept from the last visit is a change to undo');
    // Opening a link with another gait shows that gait, and keeps the person's own for their next visit.
    const bound = await page.evaluate(() => window.quadcore.designer.preset_json('bound'));
    const link = `${baseUrl}/index.html?${c.query}&gait=${await page.evaluate((t) => window.quadcore.encodeGait(t), bound)}`;
    await page.goto(link, { waitUntil: 'load' });
    await page.waitForFunction(() => window.quadcore && window.quadcore.ready, null, { timeout: CASE_TIMEOUT_MS });
    assert(await page.evaluate(() => window.quadcore.gaitJson()) === bound, 'the link did not bring its gait');
    await page.goto(`${baseUrl}/index.html?${c.query}`, { waitUntil: 'load' });
    const own = await reload();
    assert(own.gait === gait, `after opening a link, the kept gait is ${JSON.parse(own.gait).name} at ${JSON.parse(own.gait).cycle_s} s`);
    await page.getByRole('button', { name: 'Default robot' }).click();
    assert(await page.evaluate(() => window.quadcore.designer.robot_name()) === DEFAULT_ROBOT, 'Default robot did not bring back the default robot');
    const fresh = await reload();
    assert(fresh.name === DEFAULT_ROBOT && fresh.gait === gait, `after Default robot and a reload: ${fresh.name}, gait kept ${fresh.gait === gait}`);
    // A kept gait the core refuses: the page starts with its own gait, says so, and keeps the text aside.
    const bad = '{"format": "quadcore-gait", "version": 1, "name": "x", "cycle_s": ';
    await page.evaluate((bad) => window.localStorage.setItem('quadcore.gait.v1', bad), bad);
    const after = await reload();
    const aside = await page.evaluate(() => window.localStorage.getItem('quadcore.refused-gait.v1'));
    console.log(`  ${c.name}: a bad kept gait: ${after.error.slice(0, 160)}`);
    assert(/last visit/.test(after.error) && /set aside/.test(after.error), `error for a bad kept gait: '${after.error}'`);
    assert(aside === bad, `the bad gait was not set aside: ${aside}`);
    assert(after.name === DEFAULT_ROBOT && (await page.evaluate(() => window.quadcore.presets)).includes(JSON.parse(after.gait).name), `started with ${after.name}, gait ${after.gait}`);
    // The same for a kept robot that no longer loads.
    const badUrdf = '<robot name="gone"><link name="base"/></robot>';
    await page.evaluate((t) => window.localStorage.setItem('quadcore.urdf.v1', t), badUrdf);
    const robotless = await reload();
    const urdfAside = await page.evaluate(() => window.localStorage.getItem('quadcore.refused-urdf.v1'));
    console.log(`  ${c.name}: a bad kept robot: ${robotless.error.slice(0, 160)}`);
    assert(robotless.name === DEFAULT_ROBOT && /robot kept from your last visit/.test(robotless.error), `a bad kept robot: ${JSON.stringify(robotless)}`);
    assert(!/gait/.test(robotless.error), `the gait set aside at the last visit is refused again: ${robotless.error}`);
    assert(urdfAside === badUrdf, `the bad robot was not set aside: ${urdfAside}`);
  }, async () => {
    await page.evaluate(() => window.localStorage.clear());
    await page.reload({ waitUntil: 'load' });
    await page.waitForFunction(() => window.quadcore && window.quadcore.ready, null, { timeout: CASE_TIMEOUT_MS });
  });

  await check(results, `${c.name}: the resolution control sets the drawing buffer; a bad value is refused`, async () => {
    const size = () => page.evaluate(() => {
      const v = document.getElementById('view');
      const dpr = window.devicePixelRatio || 1;
      return { w: v.width, h: v.height, fw: Math.round(v.clientWidth * dpr), fh: Math.round(v.clientHeight * dpr), scale: window.quadcore.renderScale(), mode: window.quadcore.designer.resolution() };
    });
    await page.getByLabel('Drawing resolution').selectOption('0.5');
    const half = await size();
    console.log(`  ${c.name}: resolution 1/2: drawing buffer ${half.w}x${half.h} for a ${half.fw}x${half.fh} canvas`);
    assert(half.scale === 0.5 && half.mode === '0.5', `scale ${half.scale}, mode ${half.mode}`);
    assert(Math.abs(half.w - half.fw / 2) <= 1 && Math.abs(half.h - half.fh / 2) <= 1, `drawing buffer ${half.w}x${half.h} for ${half.fw}x${half.fh}`);
    await sleep(400);
    const status = await page.locator('#status').textContent();
    assert(/50 % resolution/.test(status), `status does not name the resolution: ${status}`);
    const stats = await hideShot(`${c.name}-half-resolution.png`);
    assert(stats.orangeAll >= 150, `robot not visible at half resolution (${stats.orangeAll} orange px)`);
    const refused = await page.evaluate(() => {
      try { window.quadcore.designer.set_resolution('2'); return null; } catch (e) { return String(e.message || e); }
    });
    assert(refused && /resolution/.test(refused), `set_resolution('2') was accepted (${refused})`);
    assert((await size()).mode === '0.5', 'a refused resolution changed the mode');
    await page.getByLabel('Drawing resolution').selectOption('1');
    const full = await size();
    assert(full.w === full.fw && full.h === full.fh, `full resolution: ${full.w}x${full.h} for ${full.fw}x${full.fh}`);
    await page.getByLabel('Drawing resolution').selectOption('auto');
    assert((await size()).mode === 'auto', 'auto mode not restored');
  });

  await check(results, `${c.name}: Hide panels (or H) leaves the view alone, and the panels come back`, async () => {
    const gait = page.getByRole('region', { name: 'Gait' });
    const show = page.getByRole('button', { name: 'Show panels' });
    assert(await gait.isVisible() && !(await show.isVisible()), 'panels not shown at the start');
    await page.getByRole('button', { name: 'Hide panels' }).click();
    assert(!(await gait.isVisible()) && !(await page.getByRole('region', { name: 'Plots' }).isVisible()), 'panels still shown after Hide panels');
    assert(await show.isVisible(), 'no Show panels button while the panels are hidden');
    // The page is the view alone: the robot in it, no panel white in the corner where the Simulation panel was.
    const page0 = analyse(PNG.sync.read(await page.screenshot({ path: path.join(SCREENSHOT_DIR, `${c.name}-panels-hidden.png`) })));
    assert(page0.orangeAll >= 150, `robot not visible with the panels hidden (${page0.orangeAll} orange px)`);
    assert(page0.corners['bottom-left'] > 0.5, `bottom-left corner is not the view (${page0.corners['bottom-left']})`);
    await page.keyboard.press('h');
    assert(await gait.isVisible() && !(await show.isVisible()), 'H did not bring the panels back');
    // H typed into a field is text, not the shortcut.
    await page.getByLabel('Cycle duration (s)').focus();
    await page.keyboard.press('h');
    assert(await gait.isVisible(), 'H typed in the cycle field hid the panels');
    await page.evaluate(() => document.activeElement && document.activeElement.blur());
    await page.keyboard.press('h');
    assert(!(await gait.isVisible()), 'H did not hide the panels');
    await show.click();
    assert(await gait.isVisible(), 'Show panels did not bring them back');
  });

  // Main-view screenshots, one per preset, after walking a little.
  await check(results, `${c.name}: screenshots of the main view for each preset`, async () => {
    for (const preset of await page.evaluate(() => window.quadcore.presets)) {
      await restart(page, preset);
      await setCommand(page, 0.3);
      await waitSim(page, 1.3);
      const stats = await hideShot(`view-${preset}.png`);
      assert(stats.distinctColours >= 64, `${preset}: image nearly uniform`);
    }
    await setCommand(page, 0);
  });

  assert(problems.length === 0, `errors in the designer:\n    ${problems.join('\n    ')}`);
  results.push({ name: `${c.name}: no console error during the designer checks`, ok: true });
}

async function main() {
  const wanted = (process.env.E2E_CASES || '').split(',').map((s) => s.trim()).filter(Boolean);
  const cases = wanted.length ? CASES.filter((c) => wanted.includes(c.name)) : CASES;
  if (!fs.existsSync(path.join(WWW, 'pkg', 'web.js')) || !fs.existsSync(path.join(WWW, 'pkg', 'web_bg.wasm'))) {
    console.error(`e2e: ${path.join(WWW, 'pkg')} has no web.js / web_bg.wasm: build the page first (make wasm)`);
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
        await withTimeout(runCase(browserPath, baseUrl, c, results), c.budgetMs || CASE_TIMEOUT_MS * 1.5, `case ${c.name}`);
      } catch (err) {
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
  failed = results.filter((r) => !r.ok).length;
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
