// The status panel's words: what the simulation is doing, how fast, what the
// planner and the robot's joints are up to, the plan's verdict and what went
// wrong. Refreshed a few times a second from the designer's state.

import { escapeHtml } from './dom.js';

// The status says the browser cannot keep up once the simulation has run
// slower than asked for this long (ms): the first frames after a load or a
// reset (shaders compiling, the model building) are slow on every machine.
const SLOW_AFTER_MS = 2000;
const MODE_WORDS = { stand: 'Standing', stand_up: 'Standing up', damping: 'Drives damping', stopped: 'Stopped' };

/// The status of `designer`; `verdictHtml()` is the plan verdict's line.
export function createStatus(designer, verdictHtml) {
  // Since when the simulation has run slower than asked (ms).
  let behindSince = null;

  const resolutionText = () => {
    const scale = designer.render_scale();
    if (scale >= 1) return '';
    const auto = designer.resolution() === 'auto';
    return ` · ${Math.round(100 * scale)} % resolution${auto ? ' (auto)' : ''}`;
  };

  /// The status (HTML) for the state `s` at `fps` frames per second.
  function html(s, fps) {
    const lines = [];
    let head = s.mode === 'walk' ? `Walking (${s.gait_name})` : MODE_WORDS[s.mode] || s.mode;
    if (s.paused) head += ', paused';
    lines.push(`${escapeHtml(head)} · sim time ${s.time.toFixed(2)} s`);
    const rtf = s.real_time_factor;
    const behind = !s.paused && s.mode !== 'damping' && rtf < 0.95 * s.speed;
    const now = performance.now();
    if (!behind) behindSince = null;
    else if (behindSince === null) behindSince = now;
    const slow = behind && now - behindSince >= SLOW_AFTER_MS;
    lines.push(`<span class="${slow ? 'warn' : ''}">Real-time factor ${rtf.toFixed(2)}×${s.speed < 1 ? ` (slow motion ${s.speed}×)` : ''}${slow ? ' — this browser cannot simulate in real time' : ''} · ${fps.toFixed(0)} fps${resolutionText()}</span>`);
    if (s.plan_solve_ms != null && s.mode !== 'damping') {
      lines.push(`Planner ≈ ${s.plan_solve_ms.toFixed(1)} ms per plan (re-plan tick ${s.plan_tick_ms.toFixed(1)} ms, plain tick ${s.tick_ms.toFixed(2)} ms)`);
    } else if (s.mode === 'walk') {
      lines.push('Planner: no plan yet');
    }
    if (s.mode === 'walk') {
      const mm = 1000 * s.plan_slack;
      lines.push(mm >= 0.5
        ? `<span class="${mm >= 10 ? 'bad' : 'warn'}">Slack used: the plan had to let the ZMP leave its support polygon by up to ${mm >= 10 ? `${(mm / 10).toFixed(1)} cm` : `${mm.toFixed(1)} mm`}${mm >= 10 ? ' — the gait is hard to balance at this speed' : ''}</span>`
        : `Slack used: ${mm > 1e-3 ? 'under half a millimetre' : 'none'}, the plan keeps the ZMP inside its support polygons`);
    }
    const limited = s.torque_limited_joints || [];
    if (s.mode === 'walk' && limited.length) {
      lines.push(`<span class="${limited.length >= 4 ? 'bad' : 'warn'}">At the torque limit: ${limited.map(escapeHtml).join(', ')} — the legs cannot push harder; slower, or a quicker cycle, asks less</span>`);
    }
    const said = verdictHtml();
    if (said) lines.push(said);
    if (s.plan_error) lines.push(`<span class="bad">This gait is infeasible: ${escapeHtml(s.plan_error)}. The robot keeps following its last feasible plan.</span>`);
    if (s.sim_error) lines.push(`<span class="bad">The simulation stopped: ${escapeHtml(s.sim_error)}. Press Reset.</span>`);
    if (s.body_on_ground && !s.fallen && s.mode === 'walk') lines.push('<span class="warn">A knee or the body touches the ground: the legs fold too far, or a landing is too hard</span>');
    if (s.fallen) lines.push(`<span class="bad">The robot has fallen (base below ${s.fall_height.toFixed(2)} m, or tilted over ${s.fall_tilt.toFixed(1)} rad)${s.mode === 'damping' ? ': the drives damp, as on the robot when the bridge stops' : ''}. Press Reset.</span>`);
    return lines.join('\n');
  }

  return { html };
}
