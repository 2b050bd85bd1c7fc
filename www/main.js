// quadcore gait designer page: the wasm GaitDesigner (closed-loop simulation +
// renderer) on the full-window canvas, with the DOM panels around it.
// URL parameters: backend=webgpu|webgl|auto picks the graphics backend;
// gait=<base64url gait JSON>, vx=, vy=, wz= set the gait and the command.
// The gait being edited and a robot loaded from a file are kept in localStorage
// for the next visit (a link's gait is shown without replacing the kept one).
import init, { GaitDesigner, default_robot_urdf, gait_presets } from './pkg/web.js';
import { createTimeline, LEGS } from './timeline.js';
import { createPlots } from './plots.js';

const $ = (id) => document.getElementById(id);
const canvas = $('view');
const errorBox = $('error');
const PUSH_N = 300;
const PUSH_S = 0.1;
// Keyboard command magnitudes.
const KEY_VX = 0.4;
const KEY_VY = 0.25;
const KEY_WZ = 0.6;
const DEADZONE = 0.15;

function showError(message) {
  errorBox.textContent = message;
  // The panel scrolls when the window is short: bring the message into sight.
  if (message) errorBox.scrollIntoView({ block: 'nearest' });
}

const errText = (err) => String(err && err.message ? err.message : err);

// ---------------------------------------------------------------- kept for the next visit

// The gait being designed and a robot loaded from a file outlive a reload or a
// closed tab (localStorage); a link's gait wins over the kept one.
const KEPT = { gait: 'quadcore.gait.v1', urdf: 'quadcore.urdf.v1', refusedGait: 'quadcore.refused-gait.v1', refusedUrdf: 'quadcore.refused-urdf.v1' };
const kept = {
  get(key) {
    try { return window.localStorage.getItem(key); } catch { return null; }
  },
  /// Stores `text` (null removes it); false where the browser refuses (storage off, full).
  set(key, text) {
    try {
      if (text === null) window.localStorage.removeItem(key);
      else window.localStorage.setItem(key, text);
      return true;
    } catch (err) {
      console.warn(`quadcore: could not keep ${key} for the next visit: ${errText(err)}`);
      return false;
    }
  },
};

function showRobot(designer) {
  $('robot-name').textContent = designer.robot_name();
  $('robot-mass').textContent = `${designer.mass().toFixed(2)} kg`;
}

function fitCanvas(designer) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  designer.resize(w, h);
}

// ---------------------------------------------------------------- base64url

export function encodeGait(text) {
  const bytes = new TextEncoder().encode(JSON.stringify(JSON.parse(text)));
  let bin = '';
  for (const b of bytes) bin += String.fromCharCode(b);
  return btoa(bin).replace(/\+/g, '-').replace(/\//g, '_').replace(/=+$/, '');
}

export function decodeGait(b64) {
  const s = b64.replace(/-/g, '+').replace(/_/g, '/');
  const bin = atob(s + '='.repeat((4 - (s.length % 4)) % 4));
  return new TextDecoder().decode(Uint8Array.from(bin, (c) => c.charCodeAt(0)));
}

// ---------------------------------------------------------------- camera input

function bindCamera(designer) {
  const pointers = new Map();
  // Two fingers: their distance and midpoint at the last event.
  let pinch = null;
  const twoFingers = () => {
    const [a, b] = [...pointers.values()];
    return { dist: Math.hypot(a.x - b.x, a.y - b.y), mid: { x: 0.5 * (a.x + b.x), y: 0.5 * (a.y + b.y) } };
  };
  canvas.addEventListener('contextmenu', (e) => e.preventDefault());
  canvas.addEventListener('pointerdown', (e) => {
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY, button: e.button, shift: e.shiftKey });
    canvas.setPointerCapture(e.pointerId);
    canvas.classList.add('dragging');
    // From where the second finger lands, so that the first move counts too.
    pinch = pointers.size >= 2 ? twoFingers() : null;
  });
  canvas.addEventListener('pointermove', (e) => {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    const dx = e.clientX - p.x;
    const dy = e.clientY - p.y;
    if (pointers.size >= 2) {
      // Two fingers: pinch to zoom, move together to pan.
      p.x = e.clientX;
      p.y = e.clientY;
      const now = twoFingers();
      if (pinch) {
        if (now.dist > 1 && pinch.dist > 1) designer.zoom(pinch.dist / now.dist);
        designer.pan(now.mid.x - pinch.mid.x, now.mid.y - pinch.mid.y);
      }
      pinch = now;
      return;
    }
    if (p.button === 2 || p.button === 1 || p.shift || e.shiftKey) designer.pan(dx, dy);
    else designer.orbit(dx, dy);
    p.x = e.clientX;
    p.y = e.clientY;
  });
  const end = (e) => {
    pointers.delete(e.pointerId);
    pinch = null;
    if (!pointers.size) canvas.classList.remove('dragging');
  };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
  canvas.addEventListener('dblclick', () => designer.reset_view());
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    designer.zoom(Math.exp(e.deltaY * 0.001));
  }, { passive: false });
}

// ---------------------------------------------------------------- the page

async function main() {
  const t0 = performance.now();
  const params = new URLSearchParams(window.location.search);
  const backend = params.get('backend') || 'auto';
  await init();
  const designer = await GaitDesigner.new(canvas, backend);
  fitCanvas(designer);
  designer.render();
  const firstFrameMs = performance.now() - t0;
  // Since the navigation started (the page's time origin), for the benchmark.
  const firstFrameAtMs = performance.now();

  $('backend').textContent = designer.backend() === 'webgpu' ? 'WebGPU' : 'WebGL2';
  showRobot(designer);
  bindCamera(designer);
  window.addEventListener('resize', () => fitCanvas(designer));

  // --- gait: presets, cycle, timeline
  const presetSel = $('preset');
  const presets = gait_presets();
  const presetJson = Object.fromEntries(presets.map((p) => [p, designer.preset_json(p)]));
  for (const p of [...presets, 'custom']) {
    const o = document.createElement('option');
    o.value = p;
    o.textContent = p === 'custom' ? 'custom (edited)' : p.replace(/_/g, ' ');
    if (p === 'custom') o.disabled = true;
    presetSel.appendChild(o);
  }
  // Undo / Redo over the gait's changes: one entry per change, and a drag of a
  // timeline edge is one change however many moves it takes.
  const HISTORY_LIMIT = 200;
  const undo = { back: [], forward: [], dragFrom: null };
  const showUndo = () => {
    $('undo').disabled = undo.back.length === 0;
    $('redo').disabled = undo.forward.length === 0;
  };
  /// Records that the gait was `before` until now (nothing when it did not change).
  function changed(before) {
    if (undo.dragFrom !== null || before === designer.gait_json()) return;
    undo.back.push(before);
    if (undo.back.length > HISTORY_LIMIT) undo.back.shift();
    undo.forward.length = 0;
    showUndo();
  }
  /// Moves one change back (`from` undo.back) or forward (`from` undo.forward).
  function travel(from, to) {
    if (!from.length) return;
    const now = designer.gait_json();
    const text = from.pop();
    try {
      designer.set_gait_json(text);
      to.push(now);
      showError('');
      keepGait();
    } catch (err) {
      showError(`Could not go back to that gait: ${errText(err)}`);
    }
    showGait();
    showUndo();
  }
  $('undo').addEventListener('click', () => travel(undo.back, undo.forward));
  $('redo').addEventListener('click', () => travel(undo.forward, undo.back));
  // The plan's verdict (asked below, in a worker): changed gaits, robots and commands ask again.
  const VERDICT_WAIT_MS = 300;
  const verdict = { worker: null, job: 0, busy: false, dirtySince: null, command: null, result: null, error: null, asked: null };
  function verdictWanted() { verdict.dirtySince = performance.now(); }
  const timeline = createTimeline($('timeline'), (leg, phases) => {
    const g = JSON.parse(designer.gait_json());
    Object.assign(g.legs[leg], phases);
    return applyGait(JSON.stringify(g, null, 2), 'edit');
  }, {
    begin: () => { undo.dragFrom = designer.gait_json(); },
    end: () => {
      const from = undo.dragFrom;
      undo.dragFrom = null;
      if (from !== null) changed(from);
    },
  });
  function showGait() {
    verdictWanted();
    const text = designer.gait_json();
    const g = JSON.parse(text);
    timeline.show(g);
    const match = presets.find((p) => presetJson[p] === text);
    presetSel.value = match || 'custom';
    if (document.activeElement !== $('cycle')) $('cycle').value = String(g.cycle_s);
  }
  // The gait is kept for the next visit when the person changes it here; one
  // that came with a link is not, so that opening a link loses no gait of theirs.
  const keepGait = () => kept.set(KEPT.gait, designer.gait_json());
  /// Uses the gait in `text`; false (and a message) when the core refuses it.
  function applyGait(text, what) {
    const before = designer.gait_json();
    try {
      designer.set_gait_json(text);
      changed(before);
      showError('');
      showGait();
      if (what !== 'from the link') keepGait();
      return true;
    } catch (err) {
      showError(`${what === 'edit' ? 'That edit was refused' : `Could not use the gait (${what})`}: ${errText(err)}`);
      console.warn(`quadcore: gait refused: ${errText(err)}`);
      showGait();
      return false;
    }
  }
  presetSel.addEventListener('change', () => {
    if (presetSel.value === 'custom') return;
    const before = designer.gait_json();
    try {
      designer.set_preset(presetSel.value);
      changed(before);
      showError('');
      keepGait();
    } catch (err) {
      showError(errText(err));
    }
    showGait();
  });
  $('cycle').addEventListener('change', () => {
    const g = JSON.parse(designer.gait_json());
    g.cycle_s = Number($('cycle').value);
    applyGait(JSON.stringify(g, null, 2), 'edit');
  });

  // --- velocity command: sliders, keys, gamepad
  const sliders = ['vx', 'vy', 'wz'].map((id) => $(id));
  const updateOutputs = () => sliders.forEach((s) => { $(`${s.id}-out`).textContent = Number(s.value).toFixed(2); });
  sliders.forEach((s) => s.addEventListener('input', updateOutputs));
  $('stop').addEventListener('click', () => { sliders.forEach((s) => { s.value = '0'; }); updateOutputs(); });
  const keys = new Set();
  const typing = (el) => el && (el.tagName === 'TEXTAREA' || el.tagName === 'SELECT' ||
    (el.tagName === 'INPUT' && !['range', 'checkbox', 'button', 'file'].includes(el.type)));
  // Panels hidden or shown (H, or the buttons); focus follows the button that stays visible.
  const setPanelsHidden = (hidden) => {
    document.body.classList.toggle('panels-hidden', hidden);
    if (hidden && document.activeElement && document.activeElement.closest('.panel')) $('show-panels').focus();
  };
  $('hide-panels').addEventListener('click', () => setPanelsHidden(true));
  $('show-panels').addEventListener('click', () => setPanelsHidden(false));
  window.addEventListener('keydown', (e) => {
    if (e.key.toLowerCase() !== 'h' || typing(e.target) || e.ctrlKey || e.metaKey || e.altKey || e.repeat) return;
    setPanelsHidden(!document.body.classList.contains('panels-hidden'));
    e.preventDefault();
  });
  window.addEventListener('keydown', (e) => {
    // Undo / Redo of gait changes; in a text field the field's own undo.
    if (!(e.ctrlKey || e.metaKey) || e.altKey || typing(e.target)) return;
    const k = e.key.toLowerCase();
    if (k === 'z' && !e.shiftKey) travel(undo.back, undo.forward);
    else if ((k === 'z' && e.shiftKey) || k === 'y') travel(undo.forward, undo.back);
    else return;
    e.preventDefault();
  });
  window.addEventListener('keydown', (e) => {
    const k = e.key.toLowerCase();
    if (!'wasdqe'.includes(k) || k.length !== 1 || typing(e.target) || e.ctrlKey || e.metaKey || e.altKey) return;
    keys.add(k);
    e.preventDefault();
  });
  window.addEventListener('keyup', (e) => keys.delete(e.key.toLowerCase()));
  window.addEventListener('blur', () => keys.clear());
  let source = 'sliders';
  function command() {
    let [vx, vy, wz] = sliders.map((s) => Number(s.value));
    let src = 'sliders';
    const pads = navigator.getGamepads ? [...navigator.getGamepads()].filter(Boolean) : [];
    for (const pad of pads) {
      const a = pad.axes || [];
      const dz = (v) => (Math.abs(v || 0) > DEADZONE ? v : 0);
      const [lx, ly, rx] = [dz(a[0]), dz(a[1]), dz(a[2])];
      if (lx || ly || rx) {
        // Full stick is the sliders' range.
        vx = -ly * Number($('vx').max);
        vy = -lx * Number($('vy').max);
        wz = -rx * Number($('wz').max);
        src = `gamepad (${pad.id.slice(0, 24)})`;
        break;
      }
    }
    if (keys.size) {
      const has = (k) => (keys.has(k) ? 1 : 0);
      if (keys.has('w') || keys.has('s')) vx = KEY_VX * (has('w') - has('s'));
      if (keys.has('a') || keys.has('d')) vy = KEY_VY * (has('a') - has('d'));
      if (keys.has('q') || keys.has('e')) wz = KEY_WZ * (has('q') - has('e'));
      src = 'keyboard';
    }
    if (src !== source) {
      source = src;
      $('input-source').textContent = src === 'sliders' ? 'keys: W A S D, Q E; gamepad sticks' : `command from the ${src}`;
    }
    return [vx, vy, wz];
  }

  // --- simulation controls
  const pauseBtn = $('pause');
  const showPaused = () => {
    const p = designer.paused();
    pauseBtn.textContent = p ? 'Resume' : 'Pause';
    pauseBtn.setAttribute('aria-pressed', String(p));
  };
  pauseBtn.addEventListener('click', () => { if (designer.paused()) designer.resume(); else designer.pause(); showPaused(); });
  $('step').addEventListener('click', () => {
    if (!designer.paused()) { designer.pause(); showPaused(); }
    const [vx, vy, wz] = command();
    designer.set_command(vx, vy, wz);
    designer.step();
  });
  let resets = 0;
  $('reset').addEventListener('click', () => {
    try { designer.reset(); resets++; showError(''); } catch (err) { showError(errText(err)); }
  });
  $('speed').addEventListener('change', () => designer.set_speed(Number($('speed').value)));
  $('resolution').addEventListener('change', () => {
    // An error shown for something else (a refused file) stays.
    try { designer.set_resolution($('resolution').value); } catch (err) { showError(errText(err)); }
  });
  const pushRobot = (fwd, left) => {
    const yaw = designer.state().yaw;
    const [c, s] = [Math.cos(yaw), Math.sin(yaw)];
    designer.push(PUSH_N * (c * fwd - s * left), PUSH_N * (s * fwd + c * left), PUSH_S);
  };
  $('push-front').addEventListener('click', () => pushRobot(1, 0));
  $('push-back').addEventListener('click', () => pushRobot(-1, 0));
  $('push-left').addEventListener('click', () => pushRobot(0, 1));
  $('push-right').addEventListener('click', () => pushRobot(0, -1));
  $('follow').addEventListener('change', () => designer.set_follow($('follow').checked));
  $('overlays').addEventListener('change', () => designer.set_overlays($('overlays').checked));
  $('reset-view').addEventListener('click', () => designer.reset_view());

  // --- speed check: the gait walked at speeds 0.25 apart along one axis, in a worker
  const CHECK_STEP = 0.25;
  const CHECK_WALK_S = 4;
  // Per axis: its index in a command, its unit, and words for it.
  const CHECK_AXES = {
    forward: { k: 0, unit: 'm/s', words: 'forward' },
    lateral: { k: 1, unit: 'm/s', words: 'to the left' },
    yaw: { k: 2, unit: 'rad/s', words: 'turning left' },
  };
  const check = { worker: null, job: 0, running: false, trials: [], summary: '', gait: null, urdf: null, axis: CHECK_AXES.forward, commands: [] };
  const checkBox = $('speed-check');
  const checkBtn = $('check-speeds');
  const trialText = (t) => {
    const { k, unit } = check.axis;
    const v = `${t.command[k].toFixed(2)} ${unit}`;
    if (t.error) return `<span class="bad">${v}: the simulation stopped: ${escapeHtml(t.error)}</span>`;
    if (t.fell_at != null) return `<span class="bad">${v}: falls after ${(t.walked_s).toFixed(1)} s</span>`;
    if (t.body_contact_at != null) return `<span class="bad">${v}: a knee or the body hits the ground ${(t.body_contact_at - t.walk_start).toFixed(1)} s into the walk</span>`;
    const notes = [];
    if (t.max_plan_slack >= 0.005) notes.push(`its plans let the ZMP out of the support by up to ${(1000 * t.max_plan_slack).toFixed(0)} mm`);
    if (t.torque_limited_share >= 0.01) notes.push(`a joint at its torque limit ${(100 * t.torque_limited_share).toFixed(0)} % of the time`);
    if (t.plan_error) notes.push(`its planner refused a horizon (${escapeHtml(t.plan_error)}) and it followed its last plan`);
    const slack = notes.length ? ` — ${notes.join('; ')}` : '';
    if (t.walks) return `${v}: walks, reaching ${t.reached[k].toFixed(2)} ${unit}${slack}`;
    const off = t.untracked;
    const offText = off === 0 ? `goes ${t.reached[0].toFixed(2)} m/s forward`
      : off === 1 ? `goes ${t.reached[1].toFixed(2)} m/s sideways` : `turns at ${t.reached[2].toFixed(2)} rad/s`;
    return `<span class="warn">${v}: stays up but ${offText}${slack}</span>`;
  };
  function showCheck(note = '') {
    const { k, unit, words } = check.axis;
    const sorted = [...check.trials].sort((a, b) => a.command[k] - b.command[k]);
    let upTo = null;
    for (const t of sorted) { if (!t.walks) break; upTo = t.command[k]; }
    const done = !check.running && sorted.length > 0;
    check.summary = !done ? '' : upTo === null ? 'Walks none of the speeds checked.'
      : upTo === sorted.at(-1).command[k] ? `Walks every speed checked, up to ${upTo.toFixed(2)} ${unit} ${words}.`
        : `Walks up to ${upTo.toFixed(2)} ${unit} ${words}.`;
    const head = check.running ? `Checking ${check.gaitName} ${words}: ${sorted.length} of ${check.commands.length} speeds…` : check.summary;
    checkBox.innerHTML = `${head ? `<div>${escapeHtml(head)}</div>` : ''}<ul>${sorted.map((t) => `<li>${trialText(t)}</li>`).join('')}</ul>${note ? `<div class="warn">${escapeHtml(note)}</div>` : ''}`;
    checkBtn.textContent = check.running ? 'Stop check' : 'Check speeds';
  }
  function stopCheck(note) {
    if (check.worker) check.worker.terminate();
    check.worker = null;
    check.running = false;
    showCheck(note);
  }
  checkBtn.addEventListener('click', () => {
    if (check.running) { stopCheck('Stopped.'); return; }
    check.axis = CHECK_AXES[$('check-axis').value] || CHECK_AXES.forward;
    // The other two axes keep the command set above.
    const base = sliders.map((x) => Number(x.value));
    const max = Number($('check-max').value);
    check.commands = [];
    for (let v = CHECK_STEP; v <= max + 1e-9; v += CHECK_STEP) {
      const c = [...base];
      c[check.axis.k] = Number(v.toFixed(2));
      check.commands.push(c);
    }
    check.gait = designer.gait_json();
    check.gaitName = JSON.parse(check.gait).name;
    check.urdf = designer.robot_urdf() ?? null;
    check.trials = [];
    check.running = true;
    check.job++;
    if (check.worker) check.worker.terminate();
    check.worker = new Worker(new URL('./speed-check-worker.js', import.meta.url), { type: 'module' });
    const job = check.job;
    check.worker.onmessage = (e) => {
      const m = e.data;
      if (m.id !== job) return;
      // Results for a gait or robot that is no longer the one designed say nothing of it.
      if (designer.gait_json() !== check.gait || (designer.robot_urdf() ?? null) !== check.urdf) {
        check.trials = [];
        stopCheck('Stopped: the gait or the robot changed during the check; check again.');
        return;
      }
      if (m.trial) check.trials.push(m.trial);
      if (m.error) {
        stopCheck(`The check failed${m.command ? ` at ${m.command.join(', ')}` : ''}: ${m.error}`);
        return;
      }
      if (m.done) { stopCheck(); return; }
      showCheck();
    };
    check.worker.onerror = (e) => stopCheck(`The check failed: ${e.message || 'its worker could not run'}`);
    check.worker.postMessage({ id: job, urdf: check.urdf, gait: check.gait, commands: check.commands, walkS: CHECK_WALK_S });
    showCheck();
  });

  // --- files and the share link
  $('save-gait').addEventListener('click', () => {
    const text = designer.gait_json();
    const name = (JSON.parse(text).name || 'gait').replace(/[^A-Za-z0-9_-]+/g, '_');
    const url = URL.createObjectURL(new Blob([text], { type: 'application/json' }));
    const a = document.createElement('a');
    a.href = url;
    a.download = `${name}.gait.json`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
  });
  $('gait-file').addEventListener('change', async (e) => {
    const file = e.target.files && e.target.files[0];
    if (!file) return;
    try {
      applyGait(await file.text(), file.name);
    } finally {
      e.target.value = '';
    }
  });
  function shareUrl() {
    const [vx, vy, wz] = sliders.map((s) => Number(s.value));
    const u = new URL(window.location.href);
    u.search = '';
    const keep = params.get('backend');
    if (keep) u.searchParams.set('backend', keep);
    u.searchParams.set('gait', encodeGait(designer.gait_json()));
    u.searchParams.set('vx', String(vx));
    u.searchParams.set('vy', String(vy));
    u.searchParams.set('wz', String(wz));
    return u.toString();
  }
  $('share').addEventListener('click', async () => {
    const url = shareUrl();
    $('share-url').value = url;
    $('share-url').select();
    try { await navigator.clipboard.writeText(url); } catch { /* clipboard not allowed: the text box has it */ }
  });
  $('urdf-file').addEventListener('change', async (e) => {
    const file = e.target.files && e.target.files[0];
    if (!file) return;
    try {
      const text = await file.text();
      designer.load_urdf(text);
      showError('');
      showRobot(designer);
      verdictWanted();
      kept.set(KEPT.urdf, text);
    } catch (err) {
      const message = `Could not load ${file.name}: ${errText(err)} (the robot stays as it was)`;
      showError(message);
      console.warn(message);
    } finally {
      e.target.value = '';
    }
  });

  $('default-robot').addEventListener('click', () => {
    try {
      designer.load_default_robot();
      showError('');
      showRobot(designer);
      verdictWanted();
      kept.set(KEPT.urdf, null);
    } catch (err) {
      showError(errText(err));
    }
  });

  // --- what the last visit left: the robot, then the gait (unless a link brings one)
  const startNotes = [];
  const keptUrdf = kept.get(KEPT.urdf);
  if (keptUrdf) {
    try {
      designer.load_urdf(keptUrdf);
      showRobot(designer);
      verdictWanted();
    } catch (err) {
      // Not lost: set aside, and the default robot is used.
      kept.set(KEPT.refusedUrdf, keptUrdf);
      kept.set(KEPT.urdf, null);
      startNotes.push(`The robot kept from your last visit could not be loaded (${errText(err)}); it is set aside in localStorage '${KEPT.refusedUrdf}', and the default robot is used.`);
    }
  }
  const keptGait = params.get('gait') ? null : kept.get(KEPT.gait);
  if (keptGait && !applyGait(keptGait, 'kept from your last visit')) {
    kept.set(KEPT.refusedGait, keptGait);
    kept.set(KEPT.gait, null);
    startNotes.push(`${$('error').textContent.replace(/\.?$/, '.')} It is set aside in localStorage '${KEPT.refusedGait}', and the page starts with its default gait.`);
  }
  if (startNotes.length) showError(startNotes.join(' '));

  // --- URL parameters
  for (const id of ['vx', 'vy', 'wz']) {
    const v = params.get(id);
    if (v !== null && Number.isFinite(Number(v))) $(id).value = v;
  }
  updateOutputs();
  if (params.get('gait')) {
    let text = null;
    try { text = decodeGait(params.get('gait')); } catch (err) { showError(`The gait in the link is not valid base64url: ${errText(err)}`); }
    if (text !== null) applyGait(text, 'from the link');
  }
  showGait();
  showPaused();

  // --- the plan's verdict on the gait at the command, in a worker, after each change
  function askVerdict(cmd) {
    if (verdict.busy && verdict.worker) { verdict.worker.terminate(); verdict.worker = null; }
    if (!verdict.worker) {
      verdict.worker = new Worker(new URL('./verdict-worker.js', import.meta.url), { type: 'module' });
      verdict.worker.onmessage = (e) => {
        const m = e.data;
        if (m.id !== verdict.job) return;
        verdict.busy = false;
        verdict.result = m.verdict ?? null;
        verdict.error = m.error ?? null;
        timeline.markReasons(verdict.result ? verdict.result.reasons : []);
      };
      verdict.worker.onerror = (e) => { verdict.busy = false; verdict.error = e.message || 'its worker could not run'; };
    }
    verdict.job++;
    verdict.busy = true;
    verdict.asked = { gait: designer.gait_json(), command: cmd };
    verdict.worker.postMessage({ id: verdict.job, urdf: designer.robot_urdf() ?? null, gait: verdict.asked.gait, command: cmd });
  }
  /// Each frame: asks again once the gait, the robot or the command has held still for a moment.
  function verdictTick(now, cmd) {
    const rounded = cmd.map((v) => Number(v.toFixed(2)));
    if (!verdict.command || rounded.some((v, i) => v !== verdict.command[i])) {
      verdict.command = rounded;
      verdictWanted();
    }
    if (verdict.dirtySince !== null && now - verdict.dirtySince >= VERDICT_WAIT_MS) {
      verdict.dirtySince = null;
      askVerdict(rounded);
    }
  }
  const kindWords = { unilateral: 'the feet would pull', friction: 'friction', support: 'support', torque: 'joint torque', reach: 'reach', landing: 'landing', timing: 'timing' };
  function verdictText() {
    if (verdict.error) return `<span class="warn">Plan verdict: not judged (${escapeHtml(verdict.error)})</span>`;
    const v = verdict.result;
    if (!v) return verdict.busy || verdict.dirtySince !== null ? 'Plan verdict: judging…' : '';
    const stale = verdict.busy || verdict.dirtySince !== null ? ' (judging the change…)' : '';
    if (v.feasible) return `Plan verdict: feasible — the plan obeys its physics${stale}`;
    const kinds = [...new Set(v.reasons.map((r) => kindWords[r.kind] || r.kind))].join(', ');
    const first = v.reasons[0];
    return `<span class="bad">Plan verdict: infeasible (${escapeHtml(kinds)}): ${escapeHtml(first ? first.message : '')} — marked on the timeline${stale}</span>`;
  }

  // --- status, plots, frame loop
  const plots = createPlots($('plots'), $('plot-xy'));
  const statusBox = $('status');
  let fps = 0;
  let frames = 0;
  let fpsT0 = performance.now();
  let lastStatus = 0;
  // Since when the simulation has run slower than asked (ms), and how long
  // that must last before the status says the browser cannot keep up.
  let behindSince = null;
  const SLOW_AFTER_MS = 2000;
  function statusText(s) {
    const lines = [];
    const modeWords = { walk: `Walking (${s.gait_name})`, stand: 'Standing', stand_up: 'Standing up', damping: 'Drives damping', stopped: 'Stopped' };
    let head = modeWords[s.mode] || s.mode;
    if (s.paused) head += ', paused';
    lines.push(`${head} · sim time ${s.time.toFixed(2)} s`);
    const rtf = s.real_time_factor;
    // Said only when it lasts: the first frames after a load or a reset
    // (shaders compiling, the model building) are slow on every machine.
    const behind = !s.paused && s.mode !== 'damping' && rtf < 0.95 * s.speed;
    const now = performance.now();
    if (!behind) behindSince = null;
    else if (behindSince === null) behindSince = now;
    const slow = behind && now - behindSince >= SLOW_AFTER_MS;
    lines.push(`<span class="${slow ? 'warn' : ''}">Real-time factor ${rtf.toFixed(2)}×${s.speed < 1 ? ` (slow motion ${s.speed}×)` : ''}${slow ? ' — this browser cannot simulate in real time' : ''} · ${fps.toFixed(0)} fps${resolutionText()}</span>`);
    if (s.plan_solve_ms != null && s.mode !== 'damping') {
      lines.push(`Planner ≈ ${s.plan_solve_ms.toFixed(1)} ms per plan (re-plan tick ${s.plan_tick_ms.toFixed(1)} ms, plain tick ${s.tick_ms.toFixed(2)} ms)`);
    } else if (s.mode === 'walk') {
      lines.push('Planner: no plan yet');
    }
    if (s.mode === 'walk') {
      const mm = 1000 * s.plan_slack;
      lines.push(mm >= 0.5
        ? `<span class="${mm >= 10 ? 'bad' : 'warn'}">Slack used: the plan had to let the ZMP leave its support polygon by up to ${mm >= 10 ? `${(mm / 10).toFixed(1)} cm` : `${mm.toFixed(1)} mm`}${mm >= 10 ? ' — the gait is hard to balance at this speed' : ''}</span>`
        : `Slack used: ${mm > 1e-3 ? 'under half a millimetre' : 'none'}, the plan keeps the ZMP inside its support polygons`);
    }
    const limited = s.torque_limited_joints || [];
    if (s.mode === 'walk' && limited.length) {
      lines.push(`<span class="${limited.length >= 4 ? 'bad' : 'warn'}">At the torque limit: ${limited.map(escapeHtml).join(', ')} — the legs cannot push harder; slower, or a quicker cycle, asks less</span>`);
    }
    const said = verdictText();
    if (said) lines.push(said);
    if (s.plan_error) lines.push(`<span class="bad">This gait is infeasible: ${escapeHtml(s.plan_error)}. The robot keeps following its last feasible plan.</span>`);
    if (s.sim_error) lines.push(`<span class="bad">The simulation stopped: ${escapeHtml(s.sim_error)}. Press Reset.</span>`);
    if (s.body_on_ground && !s.fallen && s.mode === 'walk') lines.push('<span class="warn">A knee or the body touches the ground: the legs fold too far, or a landing is too hard</span>');
    if (s.fallen) lines.push(`<span class="bad">The robot has fallen (base below ${s.fall_height.toFixed(2)} m, or tilted over ${s.fall_tilt.toFixed(1)} rad)${s.mode === 'damping' ? ': the drives damp, as on the robot when the bridge stops' : ''}. Press Reset.</span>`);
    return lines.join('\n');
  }
  const resolutionText = () => {
    const scale = designer.render_scale();
    if (scale >= 1) return '';
    const auto = designer.resolution() === 'auto';
    return ` · ${Math.round(100 * scale)} % resolution${auto ? ' (auto)' : ''}`;
  };
  let lastT = performance.now();
  let failed = false;
  // Time spent per frame in the simulation and in drawing, for the benchmark.
  const cost = { frames: 0, advanceMs: 0, renderMs: 0, stateMs: 0, frameMs: 0 };
  const frame = (now) => {
    try {
      const dt = Math.max(0, (now - lastT) / 1000);
      lastT = now;
      const [vx, vy, wz] = command();
      designer.set_command(vx, vy, wz);
      verdictTick(now, [vx, vy, wz]);
      const a0 = performance.now();
      designer.advance(dt);
      const a1 = performance.now();
      designer.render();
      cost.advanceMs += a1 - a0;
      cost.renderMs += performance.now() - a1;
      cost.frames++;
      frames++;
      if (now - fpsT0 > 1000) {
        fps = (1000 * frames) / (now - fpsT0);
        frames = 0;
        fpsT0 = now;
      }
      const s0 = performance.now();
      const s = designer.state();
      cost.stateMs += performance.now() - s0;
      plots.push(s);
      timeline.setPhase(s.phase);
      if (now - lastStatus > 200) {
        lastStatus = now;
        statusBox.innerHTML = statusText(s);
        const p = s.base_position;
        $('robot-pos').textContent = `${p[0].toFixed(2)}, ${p[1].toFixed(2)}, ${p[2].toFixed(2)} m`;
        plots.draw();
      }
      cost.frameMs += performance.now() - a0;
    } catch (err) {
      if (!failed) console.error('quadcore: frame failed', err);
      failed = true;
      return;
    }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);

  window.quadcore = {
    ready: true,
    designer,
    viewer: designer,
    backend: designer.backend(),
    firstFrameMs,
    firstFrameAtMs,
    /// Mean milliseconds per frame in `advance` (simulation) and `render` since the last call.
    frameCost: () => {
      const n = Math.max(1, cost.frames);
      const r = { frames: cost.frames, advanceMs: cost.advanceMs / n, renderMs: cost.renderMs / n, stateMs: cost.stateMs / n, frameMs: cost.frameMs / n };
      Object.assign(cost, { frames: 0, advanceMs: 0, renderMs: 0, stateMs: 0, frameMs: 0 });
      return r;
    },
    defaultUrdf: default_robot_urdf,
    showRobot: () => showRobot(designer),
    state: () => designer.state(),
    gaitJson: () => designer.gait_json(),
    presets,
    shareUrl,
    verdict: () => ({ busy: verdict.busy || verdict.dirtySince !== null, result: verdict.result, error: verdict.error, asked: verdict.asked }),
    speedCheck: () => ({ running: check.running, trials: check.trials, summary: check.summary, text: checkBox.textContent, axis: check.axis.k }),
    encodeGait,
    decodeGait,
    fps: () => fps,
    renderScale: () => designer.render_scale(),
    legs: LEGS,
    plotSamples: () => plots.samples(),
    topView: () => plots.topView(),
    resets: () => resets,
  };
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
}

main().catch((err) => {
  console.error('quadcore: start failed', err);
  $('backend').textContent = 'unavailable';
  showError(`The designer could not start: ${errText(err)}`);
  window.quadcore = { ready: false, error: errText(err) };
});
