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
//   E2E_ONLY        regular expression: run only the designer checks whose name matches
// Besides rendering, each case drives the live gait designer: the simulation
// running in the tab, presets, timeline drags, keyboard, pushes, gait files,
// share links and bad input (the webgpu case runs a shorter set).

import fs from 'node:fs';
import fsp from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { PNG } from 'pngjs';
import { BASE_FLAGS, WEBGPU_FLAGS, chromiumPath, startServer, withTimeout } from './harness.mjs';

const WWW = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const SCREENSHOT_DIR = path.resolve(process.env.SCREENSHOT_DIR || path.join(WWW, '..', 'target', 'screenshots'));
const CASE_TIMEOUT_MS = 60_000;
const TOTAL_TIMEOUT_MS = 720_000;
const VIEWPORT = { width: 960, height: 640 };

// Colours the renderer uses (display-referred, written unchanged to a non-sRGB target).
const BACKGROUND = [214, 222, 232]; // web/src/render.rs BACKGROUND = [0.84, 0.87, 0.91]
const DEFAULT_ROBOT = 'quadcore_dog';

const CASES = [
  { name: 'webgl2', query: 'backend=webgl', flags: BASE_FLAGS, expect: 'webgl2', needsGpu: false, full: true, budgetMs: 420_000 },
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
  await page.getByRole('button', { name: 'Reset' }).click();
  try {
    await page.waitForFunction((n) => window.quadcore.resets() > n, n, { timeout: 10_000, polling: 50 });
    const s = await simState(page);
    assert(s.time < t || s.time < 1.0, `time ${s.time} after reset`);
  } catch (err) {
    const s = await simState(page);
    throw new Error(`Reset did not restart the simulation (${preset}): time ${s.time}, mode ${s.mode}, error ${s.sim_error}, page error text '${await page.locator('#error').textContent()}'`);
  }
}

const ONLY = process.env.E2E_ONLY ? new RegExp(process.env.E2E_ONLY) : null;

async function check(results, name, fn) {
  if (ONLY && !ONLY.test(name)) return;
  try {
    await fn();
    results.push({ name, ok: true });
  } catch (err) {
    results.push({ name, ok: false, error: err.message });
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
      await page.getByRole('button', { name: 'Reset' }).click();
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

  await check(results, `${c.name}: keyboard W walks the robot forward`, async () => {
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

  await check(results, `${c.name}: the status names the joints at their torque limit`, async () => {
    await restart(page, 'trot');
    await setCommand(page, 0);
    await waitSim(page, 1.0);
    const calm = await page.locator('#status').textContent();
    assert(!calm.includes('At the torque limit'), `standing: ${calm}`);
    // The 0.8 s trot cannot hold 1.2 m/s: a hip, then the knees, saturate before it falls.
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
    const track = page.locator('.track[data-leg="LF"]');
    const hb = await handle.boundingBox();
    const tb = await track.boundingBox();
    const y = hb.y + hb.height / 2;
    await page.mouse.move(hb.x + hb.width / 2, y);
    await page.mouse.down();
    const target = before.legs.LF.liftoff + 0.1;
    await page.mouse.move(tb.x + tb.width * target, y, { steps: 8 });
    await page.mouse.up();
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
