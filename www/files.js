// Files and links: the gait saved to and loaded from a file, the share link
// (written and read by the core's codec, the one `quadctl --link` reads), and
// a robot loaded from a URDF file or back to the default one.

import { $, errText, showError } from './dom.js';
import { keepUrdf } from './persistence.js';

/// `gaitPanel` uses gait files; `command` is the velocity command's sliders;
/// `onRobot()` is called once another robot is in use.
export function bindFiles(designer, { gaitPanel, command, onRobot }) {
  $('save-gait').addEventListener('click', () => {
    const text = designer.gait_json();
    const name = (designer.gait_view().name || 'gait').replace(/[^A-Za-z0-9_-]+/g, '_');
    const url = URL.createObjectURL(new Blob([text], { type: 'application/json' }));
    const a = document.createElement('a');
    a.href = url;
    a.download = `${name}.gait.json`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
  });

  $('gait-file').addEventListener('change', async (e) => {
    const file = e.target.files && e.target.files[0];
    if (!file) return;
    try {
      gaitPanel.useGaitFile(await file.text(), file.name);
    } finally {
      e.target.value = '';
    }
  });

  const shareUrl = () => {
    const [vx, vy, wz] = command.sliders();
    return designer.share_url(window.location.href, vx, vy, wz);
  };
  $('share').addEventListener('click', async () => {
    const url = shareUrl();
    $('share-url').value = url;
    $('share-url').select();
    try { await navigator.clipboard.writeText(url); } catch { /* clipboard not allowed: the text box has it */ }
  });

  $('urdf-file').addEventListener('change', async (e) => {
    const file = e.target.files && e.target.files[0];
    if (!file) return;
    try {
      const text = await file.text();
      designer.load_urdf(text);
      showError('');
      onRobot();
      keepUrdf(text);
    } catch (err) {
      const message = `Could not load ${file.name}: ${errText(err)} (the robot stays as it was)`;
      showError(message);
      console.warn(message);
    } finally {
      e.target.value = '';
    }
  });

  $('default-robot').addEventListener('click', () => {
    try {
      designer.load_default_robot();
      showError('');
      onRobot();
      keepUrdf(null);
    } catch (err) {
      showError(errText(err));
    }
  });

  return { shareUrl };
}

/// Opens the share link the page was opened with, if it is one: its gait
/// (shown, not kept: the person's own stays kept for their next visit) and its
/// command. A broken link changes nothing: `note` says why. `gait`: whether
/// the link brought a gait.
export function openLink(designer, command) {
  if (!window.location.search) return { gait: false, note: null };
  try {
    const opened = designer.open_share_link(window.location.href);
    command.setSliders(opened.command);
    return { gait: opened.gait, note: null };
  } catch (err) {
    console.warn(`quadcore: link refused: ${errText(err)}`);
    return { gait: false, note: `The link could not be used, so nothing of it is: ${errText(err).replace(/\.?$/, '.')}` };
  }
}
