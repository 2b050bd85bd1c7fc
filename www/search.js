// The Search panel: which timing of the gait walks the speed set here with
// the least energy. The wasm module's GaitSearch (the core's search: its
// optimizer, its bookkeeping, its ranking and Pareto front) runs on this
// thread; its variants are simulated in Web Workers (search-worker.js) beside
// the live view. The plot shows every walking variant, cost of transport
// against push margin, the Pareto front joined; clicking a point loads that
// variant's gait into the editor (one Undo step).

import { GaitSearch } from './pkg/web.js';
import { $, errText } from './dom.js';

const PAD = { l: 34, r: 6, t: 6, b: 20 };
// The view keeps the page's own core: the other cores, at most four, search
// (`?searchWorkers=N` sets it, as the benchmark does).
const ASKED = Number(new URLSearchParams(window.location.search).get('searchWorkers'));
const WORKERS = ASKED >= 1 && ASKED <= 16 ? Math.floor(ASKED) : Math.max(1, Math.min(4, (navigator.hardwareConcurrency || 2) - 1));

// The workers' pace: slices of this many control ticks, the pause between
// them held so that the view keeps at least PACE_KEEP of the frame rate it
// had when the search started (checked every PACE_EVERY_MS).
const PACE_TICKS = 40;
const PACE_KEEP = 0.93;
const PACE_EVERY_MS = 500;
const MAX_PAUSE_MS = 2000;

/// `gaitPanel.useGaitFile` loads a gait as one edit; `command()` is the set
/// command; `fps()` the view's frame rate over the last second.
export function createSearch(designer, gaitPanel, command, fps) {
  const canvas = $('search-plot');
  const ctx = canvas.getContext('2d', { willReadFrequently: true });
  const box = $('search-status');
  const button = $('search-start');
  const run = { search: null, job: 0, workers: [], queue: [], busy: 0, urdf: null, note: '', started: 0, ranking: [], front: [], points: [], error: '', baseline: 0, pauseMs: 0, pacer: null };

  /// Holds the view's frame rate: a longer pause between the workers' slices
  /// while the view runs below PACE_KEEP of its rate before the search, a
  /// shorter one while it keeps it.
  function pace() {
    if (!$('search-keep-fps').checked || !run.baseline) {
      run.pauseMs = 0;
    } else {
      const ratio = fps() / run.baseline;
      if (ratio < PACE_KEEP) run.pauseMs = Math.min(MAX_PAUSE_MS, Math.max(10, run.pauseMs * 1.5));
      else if (ratio > PACE_KEEP + 0.04) run.pauseMs = run.pauseMs < 5 ? 0 : run.pauseMs / 1.25;
    }
    for (const w of run.workers) w.postMessage({ pace: { ticks: PACE_TICKS, pauseMs: run.pauseMs } });
  }

  function fmt(x, digits) { return x == null ? '-' : x.toFixed(digits); }

  function draw() {
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.clientWidth;
    const h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * dpr)) { canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr); }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    ctx.font = '10px sans-serif';
    ctx.fillStyle = '#5a6475';
    ctx.strokeStyle = '#c3cad5';
    ctx.strokeRect(PAD.l, PAD.t, w - PAD.l - PAD.r, h - PAD.t - PAD.b);
    ctx.fillText('cost of transport', w / 2 - 36, h - 5);
    ctx.save();
    ctx.translate(9, h / 2 + 30);
    ctx.rotate(-Math.PI / 2);
    ctx.fillText('push margin N s', 0, 0);
    ctx.restore();
    const walking = run.ranking.filter((r) => r.walks);
    run.points = [];
    if (!walking.length) return;
    const xs = walking.map((r) => r.objective);
    const ys = walking.map((r) => r.push_margin ?? 0);
    const [x0, x1] = [Math.min(...xs), Math.max(...xs)];
    const y1 = Math.max(1, ...ys);
    const sx = (x) => PAD.l + ((x - x0) / Math.max(1e-9, x1 - x0) * 0.9 + 0.05) * (w - PAD.l - PAD.r);
    const sy = (y) => h - PAD.b - (y / y1 * 0.9 + 0.05) * (h - PAD.t - PAD.b);
    ctx.fillText(x0.toFixed(2), PAD.l, h - PAD.b + 10);
    ctx.fillText(x1.toFixed(2), w - PAD.r - 24, h - PAD.b + 10);
    ctx.fillText(y1.toFixed(0), 12, PAD.t + 8);
    const front = new Set(run.front);
    ctx.strokeStyle = '#2b7bd0';
    ctx.beginPath();
    walking.filter((r) => front.has(r.id)).sort((a, b) => a.objective - b.objective).forEach((r, i) => {
      const [px, py] = [sx(r.objective), sy(r.push_margin ?? 0)];
      if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
    });
    ctx.stroke();
    for (const r of walking) {
      const [px, py] = [sx(r.objective), sy(r.push_margin ?? 0)];
      ctx.fillStyle = r.id === 0 ? '#d0452b' : front.has(r.id) ? '#2b7bd0' : '#9aa3b0';
      ctx.beginPath();
      ctx.arc(px, py, front.has(r.id) || r.id === 0 ? 4 : 3, 0, 2 * Math.PI);
      ctx.fill();
      run.points.push({ id: r.id, x: px, y: py });
    }
  }

  function show() {
    const s = run.search;
    const running = !!(s && !s.finished() && run.workers.length);
    button.textContent = running ? 'Stop search' : 'Search';
    const lines = [];
    if (s) {
      const best = run.ranking.find((r) => r.walks);
      const start = run.ranking.find((r) => r.id === 0);
      const perS = s.done() / Math.max(1e-3, (performance.now() - run.started) / 1000);
      const paced = running && run.pauseMs > 0 ? `, paused ${run.pauseMs.toFixed(0)} ms a slice for the view` : '';
      lines.push(`${s.done()} of ${s.budget()} variants${running ? ` (${perS.toFixed(2)}/s on ${run.workers.length} worker${run.workers.length > 1 ? 's' : ''}${paced})` : ''}; ${run.ranking.filter((r) => r.walks).length} walk.`);
      if (best) lines.push(`Best: variant ${best.id}, cost of transport ${fmt(best.cost_of_transport, 3)}, push margin ${fmt(best.push_margin, 1)} N s${start && start.walks ? `; the starting gait ${fmt(start.cost_of_transport, 3)}` : ''}.`);
      else if (s.done()) lines.push('No variant walks yet.');
    }
    if (run.note) lines.push(run.note);
    box.textContent = lines.join(' ');
    draw();
  }

  function stop(note = '') {
    clearInterval(run.pacer);
    run.pacer = null;
    for (const w of run.workers) w.terminate();
    run.workers = [];
    run.queue = [];
    run.busy = 0;
    run.note = note;
    show();
  }

  /// Gives each idle worker a variant; proposes the next generation once
  /// the last one's results are all in.
  function dispatch() {
    const s = run.search;
    if (!s || !run.workers.length) return;
    if (!run.queue.length && run.busy === 0) {
      run.queue = s.next_batch();
      if (!run.queue.length) { stop(`Done: ${s.done()} variants.`); return; }
    }
    const settings = s.settings();
    for (const w of run.workers) {
      if (w.busy || !run.queue.length) continue;
      const variant = run.queue.shift();
      w.busy = true;
      run.busy++;
      w.postMessage({ id: run.job, urdf: run.urdf, variant, settings });
    }
  }

  function start() {
    const vx = Number($('search-vx').value);
    const [, vy, wz] = command();
    try {
      run.search = new GaitSearch(designer.gait_json(), vx, vy, wz, Number($('search-budget').value), 8, 1,
        $('search-cycle').checked, $('search-duty').checked, $('search-phase').checked, $('search-quick').checked);
    } catch (err) {
      run.search = null;
      stop(`The search could not start: ${errText(err)}`);
      return;
    }
    run.urdf = designer.robot_urdf() ?? null;
    run.ranking = [];
    run.front = [];
    run.note = '';
    run.error = '';
    run.started = performance.now();
    run.baseline = fps();
    run.pauseMs = 0;
    run.job++;
    const job = run.job;
    for (let i = 0; i < WORKERS; i++) {
      const w = new Worker(new URL('./search-worker.js', import.meta.url), { type: 'module' });
      w.onmessage = (e) => {
        const m = e.data;
        if (m.id !== job) return;
        w.busy = false;
        run.busy--;
        if (m.error) { run.error = m.error; stop(`The search failed at variant ${m.variantId}: ${m.error}`); return; }
        try {
          run.search.report(m.result);
        } catch (err) { stop(`The search failed: ${errText(err)}`); return; }
        run.ranking = run.search.ranking();
        run.front = Array.from(run.search.pareto_ids());
        dispatch();
        show();
      };
      w.onerror = (e) => stop(`The search failed: ${e.message || 'its worker could not run'}`);
      run.workers.push(w);
    }
    pace();
    run.pacer = setInterval(pace, PACE_EVERY_MS);
    dispatch();
    show();
  }

  button.addEventListener('click', () => {
    if (run.workers.length) stop('Stopped; the results so far stay.');
    else start();
  });

  canvas.addEventListener('click', (e) => {
    const rect = canvas.getBoundingClientRect();
    const [x, y] = [e.clientX - rect.left, e.clientY - rect.top];
    let best = null;
    for (const p of run.points) {
      const d = Math.hypot(p.x - x, p.y - y);
      if (d < 10 && (!best || d < best.d)) best = { ...p, d };
    }
    if (!best) return;
    const r = run.ranking.find((v) => v.id === best.id);
    if (!r) return;
    const text = JSON.stringify(r.gait);
    if (gaitPanel.useGaitFile(text, `search variant ${r.id}`)) {
      run.note = `Variant ${r.id} is in the editor (Undo brings the last gait back).`;
      show();
    }
  });

  /// A robot loaded during a search makes its results say nothing of it.
  const robotChanged = () => {
    if (run.workers.length && (designer.robot_urdf() ?? null) !== run.urdf) stop('Stopped: the robot changed during the search.');
  };

  /// For the tests and the benchmark: the search as the page holds it.
  const state = () => ({
    running: run.workers.length > 0,
    workers: run.workers.length,
    done: run.search ? run.search.done() : 0,
    budget: run.search ? run.search.budget() : 0,
    ranking: run.ranking,
    front: run.front,
    points: run.points,
    text: box.textContent,
    error: run.error,
    baselineFps: run.baseline,
    pauseMs: run.pauseMs,
  });
  return { state, robotChanged };
}
