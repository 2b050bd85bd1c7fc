// The speed check's worker: runs the page's closed loop without a view, one
// trial per command (`speed_trial` of the wasm module), off the page's thread so
// that the view and the live simulation go on. Posts each trial as it ends.
//
//   in:  { id, urdf (text, or null for the default robot), gait (JSON text),
//          commands: [[vx, vy, wz]...], walkS }
//   out: { id, trial } per command, { id, error, command } for one that could
//        not be tried, then { id, done: true }.

import init, { speed_trial } from './pkg/web.js';

const ready = init();

self.onmessage = async (e) => {
  const { id, urdf, gait, commands, walkS } = e.data;
  try {
    await ready;
  } catch (err) {
    self.postMessage({ id, error: `the simulation could not start here: ${err && err.message ? err.message : err}` });
    self.postMessage({ id, done: true });
    return;
  }
  for (const command of commands) {
    try {
      self.postMessage({ id, trial: speed_trial(urdf ?? undefined, gait, command[0], command[1], command[2], walkS) });
    } catch (err) {
      self.postMessage({ id, command, error: String(err && err.message ? err.message : err) });
    }
  }
  self.postMessage({ id, done: true });
};
