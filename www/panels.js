// The simulation panel's controls: pause, step, reset, slow motion, the
// drawing resolution, pushes, the camera's follow and the overlays; the robot
// shown; and the panels hidden or shown.

import { $, errText, showError } from './dom.js';

// A push of the buttons: force (N) and duration (s).
const PUSH_N = 300;
const PUSH_S = 0.1;

export function showRobot(designer) {
  $('robot-name').textContent = designer.robot_name();
  $('robot-mass').textContent = `${designer.mass().toFixed(2)} kg`;
}

/// Hides or shows the panels; focus follows the button that stays visible.
export function setPanelsHidden(hidden) {
  document.body.classList.toggle('panels-hidden', hidden);
  if (hidden && document.activeElement && document.activeElement.closest('.panel')) $('show-panels').focus();
}

export const togglePanels = () => setPanelsHidden(!document.body.classList.contains('panels-hidden'));

/// `command()` is the velocity command now (Step uses it).
export function bindSimulationPanel(designer, command) {
  const pauseBtn = $('pause');
  const showPaused = () => {
    const p = designer.paused();
    pauseBtn.textContent = p ? 'Resume' : 'Pause';
    pauseBtn.setAttribute('aria-pressed', String(p));
  };
  pauseBtn.addEventListener('click', () => {
    if (designer.paused()) designer.resume();
    else designer.pause();
    showPaused();
  });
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
  // Forward and left in the robot's heading.
  const push = (fwd, left) => {
    const yaw = designer.state().yaw;
    const [c, s] = [Math.cos(yaw), Math.sin(yaw)];
    designer.push(PUSH_N * (c * fwd - s * left), PUSH_N * (s * fwd + c * left), PUSH_S);
  };
  $('push-front').addEventListener('click', () => push(1, 0));
  $('push-back').addEventListener('click', () => push(-1, 0));
  $('push-left').addEventListener('click', () => push(0, 1));
  $('push-right').addEventListener('click', () => push(0, -1));
  $('follow').addEventListener('change', () => designer.set_follow($('follow').checked));
  $('overlays').addEventListener('change', () => designer.set_overlays($('overlays').checked));
  $('reset-view').addEventListener('click', () => designer.reset_view());
  $('hide-panels').addEventListener('click', () => setPanelsHidden(true));
  $('show-panels').addEventListener('click', () => setPanelsHidden(false));
  showPaused();
  return { resets: () => resets };
}
