// The plan verdict's worker: settles and judges the planner's plan of a gait
// at a command (`plan_verdict` of the wasm module), off the page's thread: it
// re-plans for two cycles first, tens of milliseconds the view must not wait.
//
//   in:  { id, urdf (text, or null for the default robot), gait (JSON text), command: [vx, vy, wz] }
//   out: { id, verdict } or { id, error }

import init, { plan_verdict } from './pkg/web.js';

const ready = init();

self.onmessage = async (e) => {
  const { id, urdf, gait, command } = e.data;
  try {
    await ready;
    self.postMessage({ id, verdict: plan_verdict(urdf ?? undefined, gait, command[0], command[1], command[2]) });
  } catch (err) {
    self.postMessage({ id, error: String(err && err.message ? err.message : err) });
  }
};
