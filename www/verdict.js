// The planner's verdict on the gait at the command, asked of a Web Worker
// (verdict-worker.js) once the gait, the robot or the command has held still
// for a moment, and said in the status; where its reasons apply is marked on
// the timeline.

import { escapeHtml } from './dom.js';

// How long a change must hold still before the plan is judged again (ms).
const WAIT_MS = 300;
// Words for the kinds of reasons the core gives.
const KIND_WORDS = { unilateral: 'the feet would pull', friction: 'friction', support: 'support', torque: 'joint torque', reach: 'reach', landing: 'landing', timing: 'timing' };

/// `markReasons(reasons)` shows a verdict's reasons (the timeline's).
export function createVerdict(designer, markReasons) {
  const v = { worker: null, job: 0, busy: false, dirtySince: null, command: null, result: null, error: null, asked: null };

  /// Something judged changed: ask again once it holds still.
  const wanted = () => { v.dirtySince = performance.now(); };

  function ask(cmd) {
    if (v.busy && v.worker) { v.worker.terminate(); v.worker = null; }
    if (!v.worker) {
      v.worker = new Worker(new URL('./verdict-worker.js', import.meta.url), { type: 'module' });
      v.worker.onmessage = (e) => {
        const m = e.data;
        if (m.id !== v.job) return;
        v.busy = false;
        v.result = m.verdict ?? null;
        v.error = m.error ?? null;
        markReasons(v.result ? v.result.reasons : []);
      };
      v.worker.onerror = (e) => { v.busy = false; v.error = e.message || 'its worker could not run'; };
    }
    v.job++;
    v.busy = true;
    v.asked = { gait: designer.gait_json(), command: cmd };
    v.worker.postMessage({ id: v.job, urdf: designer.robot_urdf() ?? null, gait: v.asked.gait, command: cmd });
  }

  /// Each frame, with the command now.
  function tick(now, cmd) {
    const rounded = cmd.map((x) => Number(x.toFixed(2)));
    if (!v.command || rounded.some((x, i) => x !== v.command[i])) {
      v.command = rounded;
      wanted();
    }
    if (v.dirtySince !== null && now - v.dirtySince >= WAIT_MS) {
      v.dirtySince = null;
      ask(rounded);
    }
  }

  const judging = () => v.busy || v.dirtySince !== null;

  /// The status line (HTML), or '' before anything was asked.
  function html() {
    if (v.error) return `<span class="warn">Plan verdict: not judged (${escapeHtml(v.error)})</span>`;
    const r = v.result;
    if (!r) return judging() ? 'Plan verdict: judging…' : '';
    const stale = judging() ? ' (judging the change…)' : '';
    if (r.feasible) return `Plan verdict: feasible — the plan obeys its physics${stale}`;
    const kinds = [...new Set(r.reasons.map((x) => KIND_WORDS[x.kind] || x.kind))].join(', ');
    const first = r.reasons[0];
    return `<span class="bad">Plan verdict: infeasible (${escapeHtml(kinds)}): ${escapeHtml(first ? first.message : '')} — marked on the timeline${stale}</span>`;
  }

  return {
    wanted,
    tick,
    html,
    /// For the tests: what was asked and answered.
    state: () => ({ busy: judging(), result: v.result, error: v.error, asked: v.asked }),
  };
}
