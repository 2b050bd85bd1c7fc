// The gait panel: the preset, the cycle, Undo / Redo and the timeline. Every
// edit is one typed call of the designer (the core's gait editor), which
// answers the panel's view of the gait: the panel shows it and keeps it.

import { $, errText, showError } from './dom.js';
import { keepGait } from './persistence.js';
import { createTimeline } from './timeline.js';

/// `onShown()` is called whenever the gait is shown again (it may have changed).
export function createGaitPanel(designer, presets, { onShown }) {
  const presetSel = $('preset');
  for (const p of [...presets, 'custom']) {
    const o = document.createElement('option');
    o.value = p;
    o.textContent = p === 'custom' ? 'custom (edited)' : p.replace(/_/g, ' ');
    if (p === 'custom') o.disabled = true;
    presetSel.appendChild(o);
  }

  /// Shows `view` (the designer's gait view; its current one by default).
  function show(view = designer.gait_view()) {
    timeline.show(view);
    presetSel.value = view.preset ?? 'custom';
    if (document.activeElement !== $('cycle')) $('cycle').value = String(view.cycle_s);
    $('undo').disabled = !view.can_undo;
    $('redo').disabled = !view.can_redo;
    onShown();
  }

  /// Runs the edit `call` (answering a gait view); a change is kept for the
  /// next visit. A refused edit changes nothing and says why as `refused`.
  function edit(call, refused = 'That edit was refused') {
    try {
      const view = call();
      if (view.changed) {
        showError('');
        keepGait(designer);
      }
      show(view);
      return true;
    } catch (err) {
      showError(`${refused}: ${errText(err)}`);
      console.warn(`quadcore: gait refused: ${errText(err)}`);
      show();
      return false;
    }
  }

  const timeline = createTimeline($('timeline'), {
    moveEdge: (leg, which, phase) => edit(() => designer.move_edge(leg, which, phase)),
    shiftStance: (leg, by) => edit(() => designer.shift_stance(leg, by)),
    begin: () => designer.begin_gesture(),
    end: () => edit(() => designer.end_gesture()),
  });

  const undo = () => edit(() => designer.undo());
  const redo = () => edit(() => designer.redo());
  $('undo').addEventListener('click', undo);
  $('redo').addEventListener('click', redo);
  presetSel.addEventListener('change', () => {
    if (presetSel.value !== 'custom') edit(() => designer.set_preset(presetSel.value));
  });
  $('cycle').addEventListener('change', () => edit(() => designer.set_cycle(Number($('cycle').value))));

  return {
    show,
    undo,
    redo,
    timeline,
    /// Uses the gait file `text` (one change); false, and a message naming
    /// `what` it is, when the core refuses it.
    useGaitFile: (text, what) => edit(() => designer.set_gait_json(text), `Could not use the gait (${what})`),
  };
}
