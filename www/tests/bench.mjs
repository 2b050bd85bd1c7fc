// The page benchmark (`make bench`): in headless Debian Chromium, for the WebGL2
// and the WebGPU (SwiftShader) paths, with the default robot trotting at
// 0.5 m/s: page load to first frame, frames per second, the simulation's
// real-time factor, where a frame's time goes (simulation vs drawing), plan
// solve time in wasm; and the wasm size raw and gzip. Prints figures against
// the goals (60 fps at >= 1x real time, first frame <= 2 s, wasm <= 3 MB gzip);
// fails only when the page cannot run.
//
//   cd www && node tests/bench.mjs        (BENCH_SECONDS: measuring time, default 10;
//                                          BENCH_VIEWPORT: page size, default 960x640;
//                                          BENCH_CASES: a comma-separated list of cases)

import fs from 'node:fs';
import path from 'node:path';
import zlib from 'node:zlib';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { BASE_FLAGS, WEBGPU_FLAGS, chromiumPath, startServer, withTimeout } from './harness.mjs';

const WWW = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const SECONDS = Number(process.env.BENCH_SECONDS || 10);
// BENCH_VIEWPORT=WxH changes the page size (960x640 by default, as the e2e test).
const [VW, VH] = (process.env.BENCH_VIEWPORT || '960x640').split('x').map(Number);
const VIEWPORT = { width: VW || 960, height: VH || 640 };
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// Each backend at full resolution, then with the page's default (auto: the
// resolution is lowered while frames come too slowly; given longer to settle).
const ALL_CASES = [
  { name: 'webgl2 full', query: 'backend=webgl', flags: BASE_FLAGS, resolution: '1', settleMs: 3000 },
  { name: 'webgl2 auto', query: 'backend=webgl', flags: BASE_FLAGS, resolution: 'auto', settleMs: 15000 },
  { name: 'webgpu full', query: 'backend=webgpu', flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], resolution: '1', settleMs: 3000 },
  { name: 'webgpu auto', query: 'backend=webgpu', flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], resolution: 'auto', settleMs: 15000 },
  // The view alone (Hide panels): what redrawing the panels over the live view costs.
  { name: 'webgpu view only', query: 'backend=webgpu', flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], resolution: 'auto', settleMs: 15000, hidePanels: true },
  // The speed check (four trials in a Web Worker) while the trot runs live.
  { name: 'speed check', query: 'backend=webgl', flags: BASE_FLAGS, speedCheck: true },
  // A search of 8 quick variants in one Web Worker (searchWorkers=1) beside
  // the live trot: the view's frame rate before and during it, and the
  // worker's variants per second.
  { name: 'search', query: 'backend=webgl&searchWorkers=1', flags: BASE_FLAGS, search: true, paced: true },
  { name: 'search at full speed', query: 'backend=webgl&searchWorkers=1', flags: BASE_FLAGS, search: true, paced: false },
];
// BENCH_CASES="webgl2 full,webgpu auto" runs only the cases named.
const WANTED = (process.env.BENCH_CASES || '').split(',').map((s) => s.trim()).filter(Boolean);
const CASES = WANTED.length ? ALL_CASES.filter((c) => WANTED.includes(c.name)) : ALL_CASES;

// CPU time (ms) used so far by Chromium's GPU process and its renderers, read
// from /proc (Linux); null where that cannot be read or where another Chromium
// runs beside ours (two GPU processes). Frames are capped at the display's
// 60 Hz, so the CPU a frame costs says more than the frame rate about where
// time goes.
function chromiumCpuMs() {
  try {
    const hz = 100; // USER_HZ: clock ticks per second in /proc/<pid>/stat
    const out = { gpu: 0, renderer: 0, gpuProcesses: 0 };
    for (const pid of fs.readdirSync('/proc').filter((d) => /^\d+$/.test(d))) {
      let cmd;
      try { cmd = fs.readFileSync(`/proc/${pid}/cmdline`, 'utf8'); } catch { continue; }
      const type = cmd.includes('--type=gpu-process') ? 'gpu' : cmd.includes('--type=renderer') ? 'renderer' : null;
      if (!type || !/chrom/.test(cmd.split('\0')[0])) continue;
      const stat = fs.readFileSync(`/proc/${pid}/stat`, 'utf8');
      const f = stat.slice(stat.lastIndexOf(')') + 2).split(' ');
      out[type] += ((Number(f[11]) + Number(f[12])) * 1000) / hz;
      if (type === 'gpu') out.gpuProcesses++;
    }
    return out.gpuProcesses === 1 ? out : null;
  } catch {
    return null;
  }
}

function percentile(xs, p) {
  if (!xs.length) return NaN;
  const s = [...xs].sort((a, b) => a - b);
  return s[Math.min(s.length - 1, Math.round((s.length - 1) * p))];
}

/// Runs `fn(page)` on the page of case `c`, the trot at 0.5 m/s set, in a browser of its own.
async function withTrotPage(browserPath, baseUrl, c, fn) {
  const browser = await chromium.launch({ executablePath: browserPath, headless: true, args: c.flags });
  try {
    const page = await (await browser.newContext({ viewport: VIEWPORT, deviceScaleFactor: 1 })).newPage();
    await page.goto(`${baseUrl}/index.html?${c.query}`, { waitUntil: 'load' });
    await page.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, { timeout: 60_000 });
    await page.getByLabel('Gait preset').selectOption('trot');
    await page.getByLabel('Forward velocity (m/s)', { exact: true }).fill('0.5');
    return await fn(page);
  } finally {
    await browser.close();
  }
}

/// The speed check up to 1 m/s (four trials of 4.5 s simulated each) beside
/// the live trot: its wall time, its trials' real-time factor in the worker,
/// and the live view's frame rate and real-time factor meanwhile.
async function runSpeedCheck(browserPath, baseUrl, c) {
  return withTrotPage(browserPath, baseUrl, c, async (page) => {
    await page.getByLabel('Speed check: up to (m/s or rad/s)').selectOption('1');
    await sleep(3000);
    return await page.evaluate(async () => {
      const q = window.quadcore;
      let frames = 0;
      let counting = true;
      const tick = () => { frames++; if (counting) requestAnimationFrame(tick); };
      requestAnimationFrame(tick);
      const t0 = q.state().time;
      const w0 = performance.now();
      document.getElementById('check-speeds').click();
      await new Promise((done) => {
        const poll = setInterval(() => { if (!q.speedCheck().running) { clearInterval(poll); done(); } }, 50);
      });
      counting = false;
      const wallS = (performance.now() - w0) / 1000;
      const r = q.speedCheck();
      const simS = r.trials.reduce((a, t) => a + t.walk_start + t.walked_s, 0);
      return { wallS, simS, trials: r.trials.length, summary: r.summary, fps: frames / wallS, liveRtf: (q.state().time - t0) / wallS };
    });
  });
}

/// The live view's frame rate over 15 s, then while a search of 8 quick
/// variants runs in one worker (paced to keep the view's frame rate, or at
/// full speed), and the worker's variants per second.
async function runSearch(browserPath, baseUrl, c) {
  return withTrotPage(browserPath, baseUrl, c, async (page) => {
    await page.getByLabel('Search: forward speed (m/s)').fill('0.5');
    await page.getByLabel('Search: variants').selectOption('8');
    if (!c.paced) await page.getByLabel("keep the view's fps").uncheck();
    await sleep(3000);
    return await page.evaluate(async () => {
      const q = window.quadcore;
      let frames = 0;
      let counting = true;
      const tick = () => { frames++; if (counting) requestAnimationFrame(tick); };
      requestAnimationFrame(tick);
      const w0 = performance.now();
      await new Promise((done) => setTimeout(done, 15_000));
      const before = frames / ((performance.now() - w0) / 1000);
      frames = 0;
      const w1 = performance.now();
      document.getElementById('search-start').click();
      await new Promise((done) => {
        const poll = setInterval(() => { if (!q.search().running) { clearInterval(poll); done(); } }, 100);
      });
      counting = false;
      const wallS = (performance.now() - w1) / 1000;
      const r = q.search();
      return { before, during: frames / wallS, wallS, done: r.done, workers: 1, walking: r.ranking.filter((v) => v.walks).length, error: r.error };
    });
  });
}

async function runCase(browserPath, baseUrl, c) {
  const browser = await chromium.launch({ executablePath: browserPath, headless: true, args: c.flags });
  try {
    const page = await (await browser.newContext({ viewport: VIEWPORT, deviceScaleFactor: 1 })).newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await page.goto(`${baseUrl}/index.html?${c.query}`, { waitUntil: 'load' });
    await page.waitForFunction(() => window.quadcore && (window.quadcore.ready || window.quadcore.error), null, { timeout: 60_000 });
    const start = await page.evaluate(() => ({
      ready: window.quadcore.ready,
      error: window.quadcore.error || null,
      backend: window.quadcore.backend,
      firstFrameAtMs: window.quadcore.firstFrameAtMs,
    }));
    if (!start.ready) throw new Error(`the page did not start: ${start.error}`);
    // Trot at 0.5 m/s: the preset, a reset, the forward slider.
    // (Through the DOM: at small page sizes the panels overlap.)
    await page.getByLabel('Gait preset').selectOption('trot');
    await page.getByRole('button', { name: 'Reset', exact: true }).evaluate((el) => el.click());
    await page.getByLabel('Forward velocity (m/s)', { exact: true }).fill('0.5');
    await page.getByLabel('Drawing resolution').selectOption(c.resolution);
    await page.evaluate(() => document.activeElement && document.activeElement.blur());
    if (c.hidePanels) await page.getByRole('button', { name: 'Hide panels' }).evaluate((el) => el.click());
    // Let it stand up and start walking (and auto settle), then measure.
    // Record what auto does meanwhile: each change of scale, and the frame
    // rate of the second before it.
    await page.evaluate(() => {
      const q = window.quadcore;
      const start = performance.now();
      const frames = [];
      let scale = q.renderScale();
      window.__benchSteps = [];
      const tick = (now) => {
        frames.push(now);
        while (frames.length && frames[0] < now - 1000) frames.shift();
        const s = q.renderScale();
        if (s !== scale) {
          window.__benchSteps.push({ at: (now - start) / 1000, from: scale, to: s, fps: frames.length });
          scale = s;
        }
        if (!window.__benchStop) requestAnimationFrame(tick);
      };
      requestAnimationFrame(tick);
    });
    await sleep(c.settleMs);
    const steps = await page.evaluate(() => {
      window.__benchStop = true;
      return window.__benchSteps;
    });
    const scale0 = await page.evaluate(() => window.quadcore.renderScale());
    const cpu0 = chromiumCpuMs();
    // Measured inside the page, with no round trip to it meanwhile (each one
    // takes the page's main thread and would cost frames): every frame's
    // time, and the planner's figures a few times a second.
    const m = await page.evaluate(async (seconds) => {
      const q = window.quadcore;
      q.frameCost();
      const t0 = q.state().time;
      const w0 = performance.now();
      const frames = [];
      const plans = [];
      let lastPlans = -1;
      const sampler = setInterval(() => {
        const st = q.state();
        if (st.plans !== lastPlans && st.plan_solve_ms != null) {
          plans.push(st.plan_solve_ms);
          lastPlans = st.plans;
        }
      }, 250);
      await new Promise((done) => {
        const end = performance.now() + 1000 * seconds;
        const tick = (now) => {
          frames.push(now);
          if (now < end) requestAnimationFrame(tick);
          else done();
        };
        requestAnimationFrame(tick);
      });
      clearInterval(sampler);
      const s = q.state();
      return {
        frames,
        plans,
        simS: s.time - t0,
        wallS: (performance.now() - w0) / 1000,
        cost: q.frameCost(),
        s,
        scale: q.renderScale(),
        buffer: [document.getElementById('view').width, document.getElementById('view').height],
      };
    }, SECONDS);
    const cpu1 = chromiumCpuMs();
    const intervals = m.frames.slice(1).map((t, i) => t - m.frames[i]);
    const wallS = (m.frames.at(-1) - m.frames[0]) / 1000;
    // A frame is missed when an interval spans more than one display period
    // (taken as the shortest common interval: frames that keep up).
    const period = percentile(intervals, 0.05);
    const missed = intervals.reduce((n, d) => n + Math.max(0, Math.round(d / period) - 1), 0);
    // Frame rate over each whole second.
    const perSecond = [];
    for (let i = 0, j = 0; j < m.frames.length; j++) {
      if (m.frames[j] - m.frames[i] >= 1000) {
        perSecond.push((1000 * (j - i)) / (m.frames[j] - m.frames[i]));
        i = j;
      }
    }
    const rtf = m.simS / m.wallS;
    const frames = Math.max(1, m.cost.frames);
    const cpu = cpu0 && cpu1 ? { gpu: (cpu1.gpu - cpu0.gpu) / frames, renderer: (cpu1.renderer - cpu0.renderer) / frames } : null;
    return {
      name: c.name,
      backend: start.backend,
      firstFrameMs: start.firstFrameAtMs,
      fpsMean: intervals.length / wallS,
      fpsMin: Math.min(...perSecond),
      missed,
      intervals: intervals.length,
      periodMs: period,
      rtf,
      cost: m.cost,
      planMedian: percentile(m.plans, 0.5),
      planP99: percentile(m.plans, 0.99),
      plans: m.plans.length,
      mode: m.s.mode,
      cpu,
      scale0,
      steps,
      scale: m.scale,
      buffer: m.buffer,
      height: m.s.base_position[2],
      errors,
    };
  } finally {
    await browser.close();
  }
}

async function main() {
  if (!CASES.length) {
    console.error(`page-bench: BENCH_CASES names no case (the cases: ${ALL_CASES.map((c) => c.name).join(', ')})`);
    process.exit(1);
  }
  const wasm = path.join(WWW, 'pkg', 'web_bg.wasm');
  if (!fs.existsSync(wasm)) {
    console.error(`page-bench: ${wasm} is missing: build the page first (make wasm)`);
    process.exit(1);
  }
  const raw = fs.readFileSync(wasm);
  const gz = zlib.gzipSync(raw, { level: 9 });
  const mb = (n) => (n / 1e6).toFixed(2);
  console.log(`page-bench: wasm ${mb(raw.length)} MB raw, ${mb(gz.length)} MB gzip (goal <= 3 MB gzip)`);
  const server = await startServer(WWW);
  const baseUrl = `http://127.0.0.1:${server.address().port}`;
  const browserPath = chromiumPath();
  let failed = 0;
  try {
    for (const c of CASES) {
      if (c.speedCheck) {
        try {
          const r = await withTimeout(runSpeedCheck(browserPath, baseUrl, c), 180_000, `page-bench ${c.name}`);
          console.log(`page-bench: speed check: ${r.trials} trials (${r.simS.toFixed(1)} s simulated) in ${r.wallS.toFixed(1)} s, ${(r.simS / r.wallS).toFixed(1)}x real time in the worker; meanwhile the live view ${r.fps.toFixed(1)} fps at real-time factor ${r.liveRtf.toFixed(2)}; "${r.summary}"`);
        } catch (err) {
          failed++;
          console.log(`page-bench: ${c.name}: could not run: ${err.message}`);
        }
        continue;
      }
      if (c.search) {
        try {
          const r = await withTimeout(runSearch(browserPath, baseUrl, c), 900_000, `page-bench ${c.name}`);
          if (r.error) throw new Error(r.error);
          console.log(`page-bench: ${c.name}: ${r.done} quick variants in ${r.wallS.toFixed(1)} s in one Web Worker, ${(r.done / r.wallS).toFixed(3)} variants/s (${r.walking} walk)`);
          console.log(`page-bench: ${c.name}: the live view ${r.before.toFixed(1)} fps before, ${r.during.toFixed(1)} fps during the search (${(100 * (r.during / r.before - 1)).toFixed(1)} %; goal within 10 %)`);
        } catch (err) {
          failed++;
          console.log(`page-bench: ${c.name}: could not run: ${err.message}`);
        }
        continue;
      }
      try {
        const r = await withTimeout(runCase(browserPath, baseUrl, c), 120_000, `page-bench ${c.name}`);
        console.log(`page-bench: ${r.name} (${r.backend}) at ${VIEWPORT.width}x${VIEWPORT.height}: first frame ${r.firstFrameMs.toFixed(0)} ms after navigation (goal <= 2000)`);
        console.log(`page-bench: ${r.name}: drawn at ${Math.round(100 * r.scale)} % resolution (${r.buffer.join('x')} pixels${r.scale0 !== r.scale ? `; ${Math.round(100 * r.scale0)} % when measuring began` : ''})`);
        if (r.steps.length) console.log(`page-bench: ${r.name}: resolution steps while settling: ${r.steps.map((x) => `${Math.round(100 * x.from)} -> ${Math.round(100 * x.to)} % at ${x.at.toFixed(1)} s (${x.fps} fps the second before)`).join(', ')}`);
        console.log(`page-bench: ${r.name}: ${r.fpsMean.toFixed(1)} fps mean, ${r.fpsMin.toFixed(1)} in the slowest second of ${SECONDS} s (goal 60), sim real-time factor ${r.rtf.toFixed(2)} (goal >= 1)`);
        console.log(`page-bench: ${r.name}: ${r.missed} display frames missed of ${r.intervals + r.missed} (${((100 * r.missed) / (r.intervals + r.missed)).toFixed(1)} %; display period ${r.periodMs.toFixed(1)} ms)`);
        console.log(`page-bench: ${r.name}: per frame ${r.cost.frameMs.toFixed(1)} ms of script: ${r.cost.advanceMs.toFixed(1)} simulating, ${r.cost.renderMs.toFixed(1)} drawing, ${r.cost.stateMs.toFixed(1)} reading the state (${r.cost.frames} frames; the rest of ${(1000 / Math.max(r.fpsMean, 1e-9)).toFixed(0)} ms a frame is the browser's)`);
        if (r.cpu) console.log(`page-bench: ${r.name}: CPU a frame: ${r.cpu.gpu.toFixed(1)} ms in the browser's GPU process (drawing, present, compositing), ${r.cpu.renderer.toFixed(1)} ms in the page's renderer process`);
        console.log(`page-bench: ${r.name}: plan solve in wasm ${r.planMedian.toFixed(2)} ms median, ${r.planP99.toFixed(2)} ms p99 (${r.plans} plans sampled); robot ${r.mode}, base at ${r.height.toFixed(2)} m`);
        if (r.errors.length) console.log(`page-bench: ${r.name}: page errors: ${r.errors.join('; ')}`);
      } catch (err) {
        failed++;
        console.log(`page-bench: ${c.name}: could not run: ${err.message}`);
      }
    }
  } finally {
    await new Promise((r) => server.close(r));
  }
  console.log('page-bench: SwiftShader renders on the CPU here; a GPU machine draws far faster.');
  process.exit(failed === CASES.length ? 1 : 0);
}

main().catch((err) => {
  console.error(`page-bench: ${err.stack || err}`);
  process.exit(1);
});
