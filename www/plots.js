// Small canvas-2D plots over a sliding window of simulated time: ZMP margin
// inside the active support polygon, vertical foot forces, joint torques
// against their limits (worst joint per leg) and planner time per plan.

const WINDOW_S = 8;
const LEG_COLOURS = ['#d0452b', '#2b7bd0', '#2f9e44', '#a05ad0'];

export function createPlots(canvas) {
  const ctx = canvas.getContext('2d');
  let samples = [];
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
    });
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

  return { push, draw, samples: () => samples.length };
}
