// Small canvas-2D plots over a sliding window of simulated time: ZMP margin
// inside the active support polygon, vertical foot forces, joint torques
// against their limits (worst joint per leg) and planner time per plan; and a
// top view of the CoM and ZMP paths (planned and measured) over the last
// seconds with the active support polygon, centred on the robot.

const WINDOW_S = 8;
const LEG_COLOURS = ['#d0452b', '#2b7bd0', '#2f9e44', '#a05ad0'];

const XY_WINDOW_S = 2;
const XY_SPAN_M = 0.9;

export function createPlots(canvas, xyCanvas) {
  // CPU-backed canvases (what `willReadFrequently` asks of Chromium): a few
  // hundred line segments five times a second draw quickly on the CPU, while
  // a GPU-backed 2D canvas costs the most where the browser's "GPU" is itself
  // emulated on the CPU. Headless Chromium with WebGPU (SwiftShader Vulkan):
  // 27-33 -> 41-47 fps at 960x640 for this change alone.
  const canvasOptions = { willReadFrequently: true };
  const ctx = canvas.getContext('2d', canvasOptions);
  const xy = xyCanvas ? xyCanvas.getContext('2d', canvasOptions) : null;
  let samples = [];
  let polygon = [];
  let centre = [0, 0];
  let lastPlans = -1;
  const plans = [];

  function push(s) {
    if (samples.length && s.time < samples[samples.length - 1].t - 1e-9) {
      samples = []; // reset
      plans.length = 0;
    }
    if (samples.length && s.time - samples[samples.length - 1].t < 0.01) return;
    const torque = [0, 1, 2, 3].map((leg) => {
      let r = 0;
      for (let k = 0; k < 3; k++) {
        const j = 3 * leg + k;
        const lim = s.torque_limits[j];
        if (lim > 0 && Number.isFinite(lim)) r = Math.max(r, Math.abs(s.joint_torques[j]) / lim);
      }
      return r;
    });
    samples.push({
      t: s.time,
      margin: s.zmp_margin ?? null,
      fz: s.foot_forces.map((f) => f[2]),
      torque,
      comRef: [s.com_reference[0], s.com_reference[1]],
      comMeas: [s.com_measured[0], s.com_measured[1]],
      zmpPlan: s.zmp_planned,
      zmpMeas: s.zmp_measured,
    });
    polygon = s.support_polygon || [];
    centre = [s.base_position[0], s.base_position[1]];
    if (s.plans !== lastPlans && s.plan_solve_ms != null) {
      plans.push({ t: s.time, ms: s.plan_solve_ms });
      lastPlans = s.plans;
    }
    const t0 = s.time - WINDOW_S;
    while (samples.length && samples[0].t < t0) samples.shift();
    while (plans.length && plans[0].t < t0) plans.shift();
  }

  function draw() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const W = canvas.clientWidth;
    const H = canvas.clientHeight;
    ctx.clearRect(0, 0, W, H);
    const tEnd = samples.length ? samples[samples.length - 1].t : 0;
    const tStart = tEnd - WINDOW_S;
    const rows = 4;
    const rh = H / rows;
    const x = (t) => 2 + ((t - tStart) / WINDOW_S) * (W - 4);
    const panel = (k, title, lo, hi, unit, series, zero) => {
      const y0 = k * rh + 13;
      const y1 = (k + 1) * rh - 3;
      const y = (v) => y1 - ((Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo)) * (y1 - y0);
      ctx.fillStyle = '#f1f4f8';
      ctx.fillRect(0, y0, W, y1 - y0);
      ctx.fillStyle = '#3a4455';
      ctx.font = '10px system-ui, sans-serif';
      ctx.fillText(`${title} (${unit}, ${lo}..${hi})`, 2, k * rh + 10);
      if (zero !== undefined) {
        ctx.strokeStyle = '#9aa4b4';
        ctx.setLineDash([3, 3]);
        ctx.beginPath();
        ctx.moveTo(0, y(zero));
        ctx.lineTo(W, y(zero));
        ctx.stroke();
        ctx.setLineDash([]);
      }
      for (const { colour, get, dots } of series) {
        ctx.strokeStyle = colour;
        ctx.fillStyle = colour;
        ctx.lineWidth = 1.2;
        if (dots) {
          for (const p of dots) ctx.fillRect(x(p.t) - 1.5, y(p.v) - 1.5, 3, 3);
          continue;
        }
        ctx.beginPath();
        let open = false;
        for (const s of samples) {
          const v = get(s);
          if (v == null || !Number.isFinite(v)) { open = false; continue; }
          if (open) ctx.lineTo(x(s.t), y(v)); else ctx.moveTo(x(s.t), y(v));
          open = true;
        }
        ctx.stroke();
      }
    };
    panel(0, 'ZMP margin in the support polygon', -5, 10, 'cm', [
      { colour: '#c2185b', get: (s) => (s.margin == null ? null : 100 * s.margin) },
    ], 0);
    panel(1, 'Foot normal force LF RF LH RH', 0, 400, 'N',
      LEG_COLOURS.map((c, leg) => ({ colour: c, get: (s) => s.fz[leg] })));
    panel(2, 'Largest joint torque / limit per leg', 0, 100, '%',
      LEG_COLOURS.map((c, leg) => ({ colour: c, get: (s) => 100 * s.torque[leg] })), 100);
    panel(3, 'Planner time per plan', 0, 20, 'ms', [
      { colour: '#37474f', dots: plans.map((p) => ({ t: p.t, v: p.ms })) },
    ]);
  }

  /// The top view: world x right, y up, centred on the base, XY_SPAN_M across.
  function drawTopView() {
    if (!xy) return;
    const dpr = window.devicePixelRatio || 1;
    const W = xyCanvas.clientWidth;
    const H = xyCanvas.clientHeight;
    const w = Math.max(1, Math.round(W * dpr));
    const h = Math.max(1, Math.round(H * dpr));
    if (xyCanvas.width !== w || xyCanvas.height !== h) {
      xyCanvas.width = w;
      xyCanvas.height = h;
    }
    xy.setTransform(dpr, 0, 0, dpr, 0, 0);
    xy.clearRect(0, 0, W, H);
    xy.fillStyle = '#f1f4f8';
    xy.fillRect(0, 12, W, H - 12);
    xy.fillStyle = '#3a4455';
    xy.font = '10px system-ui, sans-serif';
    xy.fillText(`CoM and ZMP, top view (${XY_SPAN_M} m across, last ${XY_WINDOW_S} s)`, 2, 10);
    const scale = Math.min(W, H - 12) / XY_SPAN_M;
    const px = (p) => [W / 2 + (p[0] - centre[0]) * scale, 12 + (H - 12) / 2 - (p[1] - centre[1]) * scale];
    if (polygon.length) {
      xy.strokeStyle = '#0d9940';
      xy.fillStyle = 'rgba(13, 153, 64, 0.12)';
      xy.lineWidth = 1.5;
      xy.beginPath();
      polygon.forEach((v, i) => (i ? xy.lineTo(...px(v)) : xy.moveTo(...px(v))));
      if (polygon.length > 2) xy.closePath();
      xy.fill();
      xy.stroke();
      if (polygon.length === 1) xy.fillRect(px(polygon[0])[0] - 3, px(polygon[0])[1] - 3, 6, 6);
    }
    const tEnd = samples.length ? samples[samples.length - 1].t : 0;
    const recent = samples.filter((s) => s.t >= tEnd - XY_WINDOW_S);
    const trail = (colour, get, dash) => {
      xy.strokeStyle = colour;
      xy.lineWidth = 1.4;
      xy.setLineDash(dash || []);
      xy.beginPath();
      let open = false;
      for (const s of recent) {
        const p = get(s);
        if (!p) { open = false; continue; }
        const [a, b] = px(p);
        if (open) xy.lineTo(a, b); else xy.moveTo(a, b);
        open = true;
      }
      xy.stroke();
      xy.setLineDash([]);
    };
    trail('#bf26b3', (s) => s.comRef, [4, 3]);
    trail('#bf26b3', (s) => s.comMeas);
    trail('#d91a1a', (s) => s.zmpPlan, [4, 3]);
    trail('#e0b000', (s) => s.zmpMeas);
    xy.font = '9px system-ui, sans-serif';
    const legend = [['#bf26b3', 'CoM'], ['#d91a1a', 'ZMP plan'], ['#e0b000', 'ZMP meas.'], ['#0d9940', 'support']];
    legend.forEach(([c, t], i) => {
      xy.fillStyle = c;
      xy.fillText(t, 4 + i * 62, H - 4);
    });
  }

  function drawAll() {
    draw();
    drawTopView();
  }

  /// The top view's current content, for tests: the trails' sample count and the polygon.
  const topView = () => ({
    samples: samples.filter((s) => s.t >= (samples.length ? samples[samples.length - 1].t : 0) - XY_WINDOW_S).length,
    polygon,
    com: samples.length ? samples[samples.length - 1].comMeas : null,
  });

  return { push, draw: drawAll, samples: () => samples.length, topView };
}
