// The speed check's worker: runs the page's closed loop without a view, one
// trial per speed (`speed_trial` of the wasm module), off the page's thread so
// that the view and the live simulation go on. Posts each trial as it ends.
//
//   in:  { id, urdf (text, or null for the default robot), gait (JSON text),
//          speeds: [vx...], vy, wz, walkS }
//   out: { id, trial } per speed, { id, error, vx } for a speed that could not
//        be tried, then { id, done: true }.

import init, { speed_trial } from './pkg/web.js';

const ready = init();

self.onmessage = async (e) => {
  const { id, urdf, gait, speeds, vy, wz, walkS } = e.data;
  try {
    await ready;
  } catch (err) {
    self.postMessage({ id, error: `the simulation could not start here: ${err && err.message ? err.message : err}` });
    self.postMessage({ id, done: true });
    return;
  }
  for (const vx of speeds) {
    try {
      self.postMessage({ id, trial: speed_trial(urdf ?? undefined, gait, vx, vy, wz, walkS) });
    } catch (err) {
      self.postMessage({ id, vx, error: String(err && err.message ? err.message : err) });
    }
  }
  self.postMessage({ id, done: true });
};
