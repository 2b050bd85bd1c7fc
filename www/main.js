// quadcore viewer page: creates the wasm Viewer on the full-window canvas.
// URL parameter ?backend=webgpu|webgl|auto picks the graphics backend.
import init, { Viewer, default_robot_urdf } from './pkg/web.js';

const $ = (id) => document.getElementById(id);
const canvas = $('view');
const errorBox = $('error');

function showError(message) {
  errorBox.textContent = message;
}

function showRobot(viewer) {
  $('robot-name').textContent = viewer.robot_name();
  $('robot-mass').textContent = `${viewer.mass().toFixed(2)} kg`;
}

function fitCanvas(viewer) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  viewer.resize(w, h);
}

function bindInput(viewer) {
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY, id: e.pointerId };
    canvas.setPointerCapture(e.pointerId);
    canvas.classList.add('dragging');
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag || e.pointerId !== drag.id) return;
    viewer.orbit(e.clientX - drag.x, e.clientY - drag.y);
    drag.x = e.clientX;
    drag.y = e.clientY;
  });
  const end = (e) => {
    if (drag && e.pointerId === drag.id) {
      drag = null;
      canvas.classList.remove('dragging');
    }
  };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    viewer.zoom(Math.exp(e.deltaY * 0.001));
  }, { passive: false });

  $('urdf-file').addEventListener('change', async (e) => {
    const file = e.target.files && e.target.files[0];
    if (!file) return;
    try {
      viewer.load_urdf(await file.text());
      showError('');
      showRobot(viewer);
    } catch (err) {
      const message = `Could not load ${file.name}: ${err && err.message ? err.message : err}`;
      showError(message);
      console.warn(message);
    } finally {
      e.target.value = '';
    }
  });
}

async function main() {
  const t0 = performance.now();
  const backend = new URLSearchParams(window.location.search).get('backend') || 'auto';
  await init();
  const viewer = await Viewer.new(canvas, backend);
  fitCanvas(viewer);
  viewer.render();
  const firstFrameMs = performance.now() - t0;

  $('backend').textContent = viewer.backend() === 'webgpu' ? 'WebGPU' : 'WebGL2';
  showRobot(viewer);
  bindInput(viewer);
  window.addEventListener('resize', () => fitCanvas(viewer));

  const frame = () => {
    try {
      viewer.render();
    } catch (err) {
      console.error('quadcore: render failed', err);
      return;
    }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);

  window.quadcore = { viewer, ready: true, backend: viewer.backend(), firstFrameMs, defaultUrdf: default_robot_urdf, showRobot: () => showRobot(viewer) };
}

main().catch((err) => {
  console.error('quadcore: start failed', err);
  $('backend').textContent = 'unavailable';
  showError(`The viewer could not start: ${err && err.message ? err.message : err}`);
  window.quadcore = { ready: false, error: String(err && err.message ? err.message : err) };
});
