// The speed check's panel: which speeds the gait walks along one axis, each
// walked in a Web Worker (speed-check-worker.js) beside the live view. The
// wasm module's SpeedCheck chooses the speeds and says what the trials found;
// this runs the worker and shows what it says.

import { SpeedCheck } from './pkg/web.js';
import { $ } from './dom.js';

/// `base()` is the command set (the axes not checked keep it).
export function createSpeedCheck(designer, base) {
  const box = $('speed-check');
  const button = $('check-speeds');
  const run = { worker: null, job: 0, check: null, gait: null, urdf: null, note: '' };

  function show() {
    const r = run.check ? run.check.report() : { running: false, head: '', lines: [] };
    box.replaceChildren();
    if (r.head) box.append(Object.assign(document.createElement('div'), { textContent: r.head }));
    const list = document.createElement('ul');
    for (const line of r.lines) {
      const li = document.createElement('li');
      if (line.level !== 'good') li.className = line.level;
      li.textContent = line.text;
      list.append(li);
    }
    box.append(list);
    if (run.note) box.append(Object.assign(document.createElement('div'), { className: 'warn', textContent: run.note }));
    button.textContent = r.running ? 'Stop check' : 'Check speeds';
  }

  /// Ends the check (done, stopped or failed: `note` says which).
  function stop(note = '') {
    if (run.worker) run.worker.terminate();
    run.worker = null;
    if (run.check) run.check.finish();
    run.note = note;
    show();
  }

  function start() {
    run.gait = designer.gait_json();
    run.urdf = designer.robot_urdf() ?? null;
    const [vx, vy, wz] = base();
    try {
      run.check = new SpeedCheck($('check-axis').value, Number($('check-max').value), vx, vy, wz, designer.gait_view().name);
    } catch (err) {
      run.check = null;
      stop(`The check could not start: ${err && err.message ? err.message : err}`);
      return;
    }
    run.note = '';
    run.job++;
    if (run.worker) run.worker.terminate();
    run.worker = new Worker(new URL('./speed-check-worker.js', import.meta.url), { type: 'module' });
    const job = run.job;
    run.worker.onmessage = (e) => {
      const m = e.data;
      if (m.id !== job) return;
      // Results for a gait or robot that is no longer the one designed say nothing of it.
      if (designer.gait_json() !== run.gait || (designer.robot_urdf() ?? null) !== run.urdf) {
        run.check.discard();
        stop('Stopped: the gait or the robot changed during the check; check again.');
        return;
      }
      if (m.trial) {
        try { run.check.record(m.trial); } catch (err) { stop(`The check failed: ${err && err.message ? err.message : err}`); return; }
      }
      if (m.error) {
        stop(`The check failed${m.command ? ` at ${m.command.join(', ')}` : ''}: ${m.error}`);
        return;
      }
      if (m.done) { stop(); return; }
      show();
    };
    run.worker.onerror = (e) => stop(`The check failed: ${e.message || 'its worker could not run'}`);
    run.worker.postMessage({ id: job, urdf: run.urdf, gait: run.gait, commands: run.check.commands(), walkS: run.check.walk_s() });
    show();
  }

  button.addEventListener('click', () => {
    if (run.check && run.check.running()) stop('Stopped.');
    else start();
  });

  /// For the tests: the check as the page holds it.
  return () => {
    const r = run.check ? run.check.report() : { running: false, summary: '' };
    return { running: r.running, trials: run.check ? run.check.trials() : [], summary: r.summary, text: box.textContent, axis: run.check ? run.check.axis_index() : 0 };
  };
}
