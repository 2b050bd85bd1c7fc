// A gait search's worker: simulates the variants it is given in the closed
// loop (`evaluate_search_variant` of the wasm module, the same evaluation as
// `quadctl search`), off the page's thread, one at a time. The search itself
// (the optimizer, the bookkeeping) stays on the page: search.js.
//
//   in:  { id, urdf (text, or null for the default robot), variant, settings }
//   out: { id, result } or { id, variantId, error }

import init, { evaluate_search_variant } from './pkg/web.js';

const ready = init();

self.onmessage = async (e) => {
  const { id, urdf, variant, settings } = e.data;
  try {
    await ready;
    self.postMessage({ id, result: evaluate_search_variant(urdf ?? undefined, variant, settings) });
  } catch (err) {
    self.postMessage({ id, variantId: variant && variant.id, error: String(err && err.message ? err.message : err) });
  }
};
