// What every module of the page shares: element look-up and the error line.

export const $ = (id) => document.getElementById(id);

export const errText = (err) => String(err && err.message ? err.message : err);

/// Shows `message` in the panel's error line ('' clears it).
export function showError(message) {
  const box = $('error');
  box.textContent = message;
  // The panel scrolls when the window is short: bring the message into sight.
  if (message) box.scrollIntoView({ block: 'nearest' });
}

/// The error line's text now.
export const errorText = () => $('error').textContent;
