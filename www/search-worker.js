// A gait search's worker: simulates the variants it is given in the closed
// loop (the wasm module's SearchEvaluation, the same evaluation as `quadctl
// search`), off the page's thread, a slice of control ticks at a time with a
// pause between slices that the page sets, so that the live view keeps its
// frame rate. The search itself (the optimizer, the bookkeeping) stays on the
// page: search.js.
//
//   in:  { id, urdf (text, or null for the default robot), variant, settings }
//        { pace: { ticks, pauseMs } }   (any time; the pace of every slice after)
//   out: { id, result } or { id, variantId, error }

import init, { SearchEvaluation } from './pkg/web.js';

const ready = init();
const pace = { ticks: 40, pauseMs: 0 };
const sleep = (ms) => new Promise((done) => setTimeout(done, ms));

self.onmessage = async (e) => {
  if (e.data.pace) {
    Object.assign(pace, e.data.pace);
    return;
  }
  const { id, urdf, variant, settings } = e.data;
  try {
    await ready;
    const evaluation = new SearchEvaluation(urdf ?? undefined, variant, settings);
    let result;
    while ((result = evaluation.advance(pace.ticks)) === undefined) {
      // Even at no pause, yield: a pace message gets in between slices.
      await sleep(pace.pauseMs);
    }
    evaluation.free();
    self.postMessage({ id, result });
  } catch (err) {
    self.postMessage({ id, variantId: variant && variant.id, error: String(err && err.message ? err.message : err) });
  }
};
