// Gait timeline editor: one track per leg (LF RF LH RH) over the cycle, stance
// drawn as bars, the touchdown and liftoff edges as draggable sliders
// (role="slider", arrow keys move them by 0.01 of the cycle). Dragging a bar
// (or the arrow keys on it) shifts the leg's whole stance: its phase offset
// changes, its duty factor does not. The edits are the core's (its gait
// editor puts the edges on its grid of hundredths and keeps the history):
// this only turns pointer positions and keys into phases of the cycle.

export const LEGS = ['LF', 'RF', 'LH', 'RH'];
// What one arrow key moves, in the cycle: the editor's grid.
const STEP = 0.01;

/// Builds the timeline in `root`. `edit` holds what it asks of the gait, legs
/// by index (0..3, as LEGS): `moveEdge(leg, which, phase)` while an edge is
/// dragged or keyed ('touchdown' or 'liftoff'), `shiftStance(leg, by)` while a
/// bar is (during a drag `by` is from where the drag began), and `begin()` and
/// `end()` when a drag starts and ends (a whole drag is one change).
export function createTimeline(root, edit) {
  const rows = LEGS.map((leg) => {
    const row = document.createElement('div');
    row.className = 'leg';
    const label = document.createElement('span');
    label.textContent = leg;
    label.id = `leg-${leg}`;
    const track = document.createElement('div');
    track.className = 'track';
    track.setAttribute('role', 'group');
    track.setAttribute('aria-labelledby', label.id);
    track.dataset.leg = leg;
    const bars = [document.createElement('div'), document.createElement('div')];
    bars.forEach((b) => {
      b.className = 'stance';
      b.tabIndex = 0;
      b.setAttribute('role', 'slider');
      b.setAttribute('aria-label', `${leg} stance`);
      b.setAttribute('aria-valuemin', '0');
      b.setAttribute('aria-valuemax', '1');
      b.dataset.leg = leg;
      track.appendChild(b);
      bindBar(b, track, leg);
    });
    const handles = {};
    for (const which of ['touchdown', 'liftoff']) {
      const h = document.createElement('div');
      h.className = `handle ${which}`;
      h.tabIndex = 0;
      h.setAttribute('role', 'slider');
      h.setAttribute('aria-label', `${leg} ${which}`);
      h.setAttribute('aria-valuemin', '0');
      h.setAttribute('aria-valuemax', '1');
      h.dataset.leg = leg;
      h.dataset.which = which;
      track.appendChild(h);
      handles[which] = h;
      bindHandle(h, track, leg, which);
    }
    const cursor = document.createElement('div');
    cursor.className = 'cursor';
    track.appendChild(cursor);
    // Above the bars, so that they show, but letting every pointer through
    // to the edges and bars under them (www/index.html's .marks, .reason).
    const marks = document.createElement('div');
    marks.className = 'marks';
    track.appendChild(marks);
    row.append(label, track);
    root.appendChild(row);
    return { leg, track, bars, handles, cursor, marks };
  });

  let current = null;
  const arrowStep = (e) => ({ ArrowLeft: -STEP, ArrowDown: -STEP, ArrowRight: STEP, ArrowUp: STEP }[e.key]);
  const phaseOf = (track, e) => {
    const r = track.getBoundingClientRect();
    return (e.clientX - r.left) / Math.max(1, r.width);
  };

  /// Pointer drags of `el`: `move(e, start)` with the pointerdown event
  /// `start`, between `drag.begin()` and `drag.end()`.
  function bindDrag(el, move) {
    let start = null;
    el.addEventListener('pointerdown', (e) => {
      if (!current) return;
      if (!start) edit.begin();
      start = { clientX: e.clientX };
      el.setPointerCapture(e.pointerId);
      e.preventDefault();
      e.stopPropagation();
    });
    el.addEventListener('pointermove', (e) => {
      if (start) move(e, start);
    });
    const end = (e) => {
      if (!start) return;
      start = null;
      try { el.releasePointerCapture(e.pointerId); } catch { /* already released */ }
      edit.end();
    };
    el.addEventListener('pointerup', end);
    el.addEventListener('pointercancel', end);
  }

  /// The arrow keys on `el`: `step(d)` for a step `d` of the cycle.
  function bindKeys(el, step) {
    el.addEventListener('keydown', (e) => {
      const d = arrowStep(e);
      if (!current || d === undefined) return;
      e.preventDefault();
      e.stopPropagation();
      step(d);
    });
  }

  function bindHandle(h, track, leg, which) {
    const k = LEGS.indexOf(leg);
    bindDrag(h, (e) => edit.moveEdge(k, which, phaseOf(track, e)));
    bindKeys(h, (d) => edit.moveEdge(k, which, current.legs[leg][which] + d));
  }

  function bindBar(b, track, leg) {
    const k = LEGS.indexOf(leg);
    bindDrag(b, (e, start) => edit.shiftStance(k, phaseOf(track, e) - phaseOf(track, start)));
    bindKeys(b, (d) => edit.shiftStance(k, d));
  }

  /// Shows `gait` (the designer's gait view: name, cycle_s, legs by name).
  function show(gait) {
    current = gait;
    for (const r of rows) {
      const { touchdown: td, liftoff: lo } = gait.legs[r.leg];
      // Stance [td, lo), wrapping past 1 when lo < td.
      const spans = lo > td ? [[td, lo]] : [[td, 1], [0, lo]];
      r.bars.forEach((b, k) => {
        const s = spans[k];
        b.style.display = s && s[1] > s[0] ? '' : 'none';
        if (s) {
          b.style.left = `${100 * s[0]}%`;
          b.style.width = `${100 * (s[1] - s[0])}%`;
        }
        b.setAttribute('aria-valuenow', String(td));
        b.setAttribute('aria-valuetext', `stance from ${(100 * td).toFixed(0)} % to ${(100 * lo).toFixed(0)} % of the cycle`);
      });
      for (const which of ['touchdown', 'liftoff']) {
        const h = r.handles[which];
        const v = gait.legs[r.leg][which];
        h.style.left = `${100 * v}%`;
        h.setAttribute('aria-valuenow', String(v));
        h.setAttribute('aria-valuetext', `${which} at ${(100 * v).toFixed(0)} % of the cycle`);
      }
      r.track.dataset.stance = spans.map((s) => `${s[0]}-${s[1]}`).join(',');
      r.track.setAttribute('aria-description', `stance from ${(100 * td).toFixed(0)} % to ${(100 * lo).toFixed(0)} % of the cycle`);
    }
    root.dataset.gait = `${gait.name}:${gait.cycle_s}:` + LEGS.map((l) => `${gait.legs[l].touchdown}/${gait.legs[l].liftoff}`).join(',');
  }

  /// Moves the phase cursor (0..1).
  function setPhase(phase) {
    for (const r of rows) r.cursor.style.left = `${100 * phase}%`;
  }

  /// Marks where in the cycle the verdict's `reasons` apply (each
  /// `{ kind, leg, phase_from, phase_to, message }`, `leg` 0..3 or null for
  /// the whole body: then on every leg), so that a person sees which edge
  /// to move; no reasons clears them.
  function markReasons(reasons) {
    for (const r of rows) r.marks.replaceChildren();
    for (const reason of reasons) {
      const on = reason.leg == null ? rows : [rows[reason.leg]].filter(Boolean);
      const from = reason.phase_from;
      const to = reason.phase_to;
      // From the first to the last failing instant, wrapping past 1; one instant: a sliver.
      const spans = to >= from ? [[from, Math.max(to, from + STEP)]] : [[from, 1], [0, to]];
      for (const r of on) {
        for (const [a, b] of spans) {
          const m = document.createElement('div');
          m.className = `reason ${reason.kind}`;
          m.dataset.kind = reason.kind;
          m.style.left = `${100 * a}%`;
          m.style.width = `${100 * Math.min(1 - a, b - a)}%`;
          m.title = `${reason.kind}: ${reason.message}`;
          m.setAttribute('role', 'img');
          m.setAttribute('aria-label', `${r.leg}: ${reason.kind} from ${(100 * from).toFixed(0)} % to ${(100 * to).toFixed(0)} % of the cycle: ${reason.message}`);
          r.marks.appendChild(m);
        }
      }
    }
  }

  return { show, setPhase, markReasons, rows };
}
