// What outlives a reload or a closed tab (localStorage): the gait being
// designed and a robot loaded from a file. A kept text that no longer loads is
// set aside under a key of its own, never lost, and the page says so.

import { errText } from './dom.js';

export const KEPT = {
  gait: 'quadcore.gait.v1',
  urdf: 'quadcore.urdf.v1',
  refusedGait: 'quadcore.refused-gait.v1',
  refusedUrdf: 'quadcore.refused-urdf.v1',
};

export const kept = {
  get(key) {
    try { return window.localStorage.getItem(key); } catch { return null; }
  },
  /// Stores `text` (null removes it); false where the browser refuses (storage off, full).
  set(key, text) {
    try {
      if (text === null) window.localStorage.removeItem(key);
      else window.localStorage.setItem(key, text);
      return true;
    } catch (err) {
      console.warn(`quadcore: could not keep ${key} for the next visit: ${errText(err)}`);
      return false;
    }
  },
};

/// Keeps the gait being designed for the next visit.
export const keepGait = (designer) => kept.set(KEPT.gait, designer.gait_json());

/// Keeps the robot's URDF text for the next visit (null: the default robot).
export const keepUrdf = (text) => kept.set(KEPT.urdf, text);

/// Loads the robot the last visit kept; `onRobot()` once it is in use. The
/// notes to show (about one that could not be loaded).
export function restoreRobot(designer, onRobot) {
  const urdf = kept.get(KEPT.urdf);
  if (!urdf) return [];
  try {
    designer.load_urdf(urdf);
    onRobot();
    return [];
  } catch (err) {
    kept.set(KEPT.refusedUrdf, urdf);
    kept.set(KEPT.urdf, null);
    return [`The robot kept from your last visit could not be loaded (${errText(err)}); it is set aside in localStorage '${KEPT.refusedUrdf}', and the default robot is used.`];
  }
}

/// Opens the gait the last visit kept (where it left off: no change to
/// undo). The notes to show (about one that could not be used).
export function restoreGait(designer) {
  const gait = kept.get(KEPT.gait);
  if (!gait) return [];
  try {
    designer.open_gait_json(gait);
    return [];
  } catch (err) {
    kept.set(KEPT.refusedGait, gait);
    kept.set(KEPT.gait, null);
    return [`Could not use the gait (kept from your last visit): ${errText(err).replace(/\.?$/, '.')} It is set aside in localStorage '${KEPT.refusedGait}', and the page starts with its default gait.`];
  }
}
