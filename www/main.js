// quadcore gait designer page: the wasm GaitDesigner (closed-loop simulation,
// renderer, the gait being designed and its history) on the full-window
// canvas, with the DOM panels around it. This file wires the modules together:
// input.js (camera, command, shortcuts), persistence.js (localStorage),
// gait-panel.js, panels.js, files.js (gait files, share link, URDF),
// speed-check.js, search.js, verdict.js and status.js (which shows the status the
// designer words).
// URL parameters: backend=webgpu|webgl|auto picks the graphics backend;
// gait=<base64url gait JSON>, vx=, vy=, wz= set the gait and the command (a
// share link). The gait being edited and a robot loaded from a file are kept
// in localStorage for the next visit (a link's gait is shown without
// replacing the kept one).
import init, { GaitDesigner, decode_share_gait, default_robot_urdf, encode_share_gait, gait_presets } from './pkg/web.js';
import { $, errText, showError } from './dom.js';
import { bindFiles, openLink } from './files.js';
import { createGaitPanel } from './gait-panel.js';
import { bindCamera, bindShortcuts, createCommand } from './input.js';
import { bindSimulationPanel, showRobot, togglePanels } from './panels.js';
import { restoreGait, restoreRobot } from './persistence.js';
import { createPlots } from './plots.js';
import { createSearch } from './search.js';
import { createSpeedCheck } from './speed-check.js';
import { showStatus } from './status.js';
import { LEGS } from './timeline.js';
import { createVerdict } from './verdict.js';

const canvas = $('view');

function fitCanvas(designer) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  designer.resize(w, h);
}

async function main() {
  const t0 = performance.now();
  const backend = new URLSearchParams(window.location.search).get('backend') || 'auto';
  await init();
  const designer = await GaitDesigner.new(canvas, backend);
  fitCanvas(designer);
  designer.render();
  const firstFrameMs = performance.now() - t0;
  // Since the navigation started (the page's time origin), for the benchmark.
  const firstFrameAtMs = performance.now();

  $('backend').textContent = designer.backend() === 'webgpu' ? 'WebGPU' : 'WebGL2';
  showRobot(designer);
  bindCamera(canvas, designer);
  window.addEventListener('resize', () => fitCanvas(designer));

  const presets = gait_presets();
  const command = createCommand(designer.command_limits());
  let verdict = null;
  const gaitPanel = createGaitPanel(designer, presets, { onShown: () => verdict && verdict.wanted() });
  verdict = createVerdict(designer, gaitPanel.timeline.markReasons);
  bindShortcuts({ togglePanels, undo: gaitPanel.undo, redo: gaitPanel.redo });
  const sim = bindSimulationPanel(designer, command.command);
  const speedCheck = createSpeedCheck(designer, command.sliders);
  const search = createSearch(designer, gaitPanel, command.sliders, () => fps);
  const robotChanged = () => { showRobot(designer); verdict.wanted(); search.robotChanged(); };
  const files = bindFiles(designer, { gaitPanel, command, onRobot: robotChanged });

  // What the last visit left and the link brings: the robot, then the link's
  // gait and command, else the gait kept.
  const notes = restoreRobot(designer, robotChanged);
  const link = openLink(designer, command);
  if (link.note) notes.push(link.note);
  if (!link.gait) notes.push(...restoreGait(designer));
  command.showValues();
  gaitPanel.show();
  if (notes.length) showError(notes.join(' '));

  // --- status, plots, frame loop
  const plots = createPlots($('plots'), $('plot-xy'));
  const statusBox = $('status');
  let fps = 0;
  let frames = 0;
  let fpsT0 = performance.now();
  let lastStatus = 0;
  let lastT = performance.now();
  let failed = false;
  // Time spent per frame in the simulation and in drawing, for the benchmark.
  const cost = { frames: 0, advanceMs: 0, renderMs: 0, stateMs: 0, frameMs: 0 };
  const frame = (now) => {
    try {
      const dt = Math.max(0, (now - lastT) / 1000);
      lastT = now;
      const [vx, vy, wz] = command.command();
      designer.set_command(vx, vy, wz);
      verdict.tick(now, [vx, vy, wz]);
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
      gaitPanel.timeline.setPhase(s.phase);
      if (now - lastStatus > 200) {
        lastStatus = now;
        showStatus(statusBox, designer.status(fps, verdict.judging()));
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

  // What the tests and the benchmark read of the page.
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
    shareUrl: files.shareUrl,
    verdict: verdict.state,
    speedCheck,
    search: search.state,
    encodeGait: encode_share_gait,
    decodeGait: decode_share_gait,
    fps: () => fps,
    renderScale: () => designer.render_scale(),
    legs: LEGS,
    plotSamples: () => plots.samples(),
    topView: () => plots.topView(),
    resets: sim.resets,
  };
}

main().catch((err) => {
  console.error('quadcore: start failed', err);
  $('backend').textContent = 'unavailable';
  showError(`The designer could not start: ${errText(err)}`);
  window.quadcore = { ready: false, error: errText(err) };
});
