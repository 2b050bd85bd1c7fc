// The planner's verdict on the gait at the command, asked of a Web Worker
// (verdict-worker.js) once the gait, the robot or the command has held still
// for a moment; the designer says it in the status, and where its reasons
// apply is marked on the timeline.

// How long a change must hold still before the plan is judged again (ms).
const WAIT_MS = 300;

/// `markReasons(reasons)` shows a verdict's reasons (the timeline's).
export function createVerdict(designer, markReasons) {
  const v = { worker: null, job: 0, busy: false, dirtySince: null, command: null, result: null, error: null, asked: null };

  /// Hands the designer the worker's answer, for the status.
  function tell() {
    try {
      designer.set_plan_verdict(v.error ? null : v.result, v.error ?? undefined);
    } catch (err) {
      v.error = String(err && err.message ? err.message : err);
      designer.set_plan_verdict(null, v.error);
    }
  }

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
        tell();
        markReasons(v.result ? v.result.reasons : []);
      };
      v.worker.onerror = (e) => {
        v.busy = false;
        v.error = e.message || 'its worker could not run';
        tell();
      };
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

  /// Whether a change waits for its verdict.
  const judging = () => v.busy || v.dirtySince !== null;

  return {
    wanted,
    tick,
    judging,
    /// For the tests: what was asked and answered.
    state: () => ({ busy: judging(), result: v.result, error: v.error, asked: v.asked }),
  };
}
