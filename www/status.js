// The status panel: the designer's status in words (the wasm module decides
// them and their thresholds: web/src/status.rs), shown line by line.

/// Shows `lines` (`[{ tone, text }]`, tone "plain", "warn" or "bad") in `box`.
export function showStatus(box, lines) {
  const nodes = [];
  lines.forEach((line, i) => {
    if (i) nodes.push('\n');
    const span = document.createElement('span');
    if (line.tone !== 'plain') span.className = line.tone;
    span.textContent = line.text;
    nodes.push(span);
  });
  box.replaceChildren(...nodes);
}
