// Input: the camera under the mouse and fingers, the velocity command from the
// sliders, the keys (W A S D, Q E) and a gamepad's sticks, and the page's
// shortcuts (H for the panels, Ctrl+Z / Ctrl+Shift+Z / Ctrl+Y for the gait).

import { $ } from './dom.js';

// Keyboard command magnitudes.
const KEY_VX = 0.4;
const KEY_VY = 0.25;
const KEY_WZ = 0.6;
// A stick's deflection below this is taken for its rest.
const DEADZONE = 0.15;

/// Orbit (drag), pan (right, middle or shift drag; two fingers), zoom (wheel,
/// pinch) and reset (double-click) of the designer's camera on `canvas`.
export function bindCamera(canvas, designer) {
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

/// Whether keys pressed in `el` are typing (its own shortcuts), not the page's.
const typing = (el) => el && (el.tagName === 'TEXTAREA' || el.tagName === 'SELECT' ||
  (el.tagName === 'INPUT' && !['range', 'checkbox', 'button', 'file'].includes(el.type)));

/// H hides or shows the panels (`togglePanels()`); Ctrl+Z undoes and
/// Ctrl+Shift+Z or Ctrl+Y redoes a gait change, but in a text field, whose own
/// undo it is.
export function bindShortcuts({ togglePanels, undo, redo }) {
  window.addEventListener('keydown', (e) => {
    if (e.key.toLowerCase() !== 'h' || typing(e.target) || e.ctrlKey || e.metaKey || e.altKey || e.repeat) return;
    togglePanels();
    e.preventDefault();
  });
  window.addEventListener('keydown', (e) => {
    if (!(e.ctrlKey || e.metaKey) || e.altKey || typing(e.target)) return;
    const k = e.key.toLowerCase();
    if (k === 'z' && !e.shiftKey) undo();
    else if ((k === 'z' && e.shiftKey) || k === 'y') redo();
    else return;
    e.preventDefault();
  });
}

/// The velocity command: the sliders (vx, vy, wz), overridden by a gamepad's
/// sticks outside their deadzone, those by the keys held. `sliders()` reads
/// the sliders alone; `command()` all of it, once a frame, and names its source
/// on the page. `limits` are the loop's ([forward, lateral, yaw rate], from the
/// core): the sliders, and so the sticks, end there.
export function createCommand(limits) {
  const sliders = ['vx', 'vy', 'wz'].map((id) => $(id));
  sliders.forEach((s, k) => {
    const l = limits && Number(limits[k]);
    if (Number.isFinite(l) && l > 0) {
      s.min = String(-l);
      s.max = String(l);
    }
  });
  const showValues = () => sliders.forEach((s) => { $(`${s.id}-out`).textContent = Number(s.value).toFixed(2); });
  sliders.forEach((s) => s.addEventListener('input', showValues));
  $('stop').addEventListener('click', () => { sliders.forEach((s) => { s.value = '0'; }); showValues(); });
  const keys = new Set();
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

  return {
    command,
    /// The sliders' command alone.
    sliders: () => sliders.map((s) => Number(s.value)),
    /// Sets the sliders to the numbers given (null leaves one as it is).
    setSliders(values) {
      values.forEach((v, k) => { if (v !== null && v !== undefined && Number.isFinite(v)) sliders[k].value = String(v); });
      showValues();
    },
    showValues,
  };
}
