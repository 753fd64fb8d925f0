// Tracking metrics of one lane over a time window, from the decimated samples in the ring (rectangle rule
// at the sample interval). Pure module: never touches `document`. The server's metrics are exact at full
// rate but cover the run so far; these follow the window the page chose.
//
// Two position errors: e_p against the reference the lane tracks (P_ref: its own Bezier re-plan when preview
// is on, method.md §7.5), and e_p,d against the original reference Pd(t) at the same time, |Pd − P| from the
// X, Y, Xd, Yd samples. Without preview both are the same; with preview the second includes the phase shift
// the plan introduced.

import { isDown } from "./chartview.js";

/**
 * @param {object} ring columnar ring (ring.js) with t and L{j}.* columns
 * @param {number} j lane index
 * @param {number} tMin window start [s] (samples with t >= tMin)
 * @param {number} [tMax] window end [s] (samples with t <= tMax; a diverged lane stops at its divergence)
 * @param {number[][]} [down] spans (a, b) the lane was down (chartview.js downSpans): their samples repeat a
 *   diverged state and are left out
 * @returns {object} rms_e_x, rms_e_y, rms_e_theta, rms_e_p, iae_e_p, max_e_p, rms_e_pd, max_e_pd, effort,
 *   firing_peak, rules, t0, t1
 */
export function windowMetrics(ring, j, tMin, tMax = Infinity, down = []) {
  const i0 = ring.windowStart(tMin);
  const t = ring.view("t");
  const out = { t0: NaN, t1: NaN };
  if (t.length - i0 < 2) return out;
  const col = (name) => ring.view(`L${j}.${name}`);
  const [ex, ey, eth, X, Y, Xd, Yd] = ["e_x", "e_y", "e_theta", "X", "Y", "Xd", "Yd"].map(col);
  const tau = [1, 2, 3, 4].map((i) => col(`tau${i}`));
  const FR = [1, 2, 3, 4].map((i) => col(`FR${i}`));
  const R = [1, 2, 3, 4].map((i) => col(`R${i}`));
  let sx = 0, sy = 0, sth = 0, iae = 0, mx = 0, eff = 0, dur = 0, sd = 0, mxd = 0, durd = 0;
  let last = i0;
  const peak = [0, 0, 0, 0];
  for (let k = i0 + 1; k < t.length && t[k] <= tMax; k++) {
    const dt = t[k] - t[k - 1];
    if (!(dt > 0) || (down.length && isDown(t[k], down))) continue;
    last = k;
    const a = ex[k], b = ey[k], c = eth[k];
    const pd = Math.hypot(Xd[k] - X[k], Yd[k] - Y[k]);
    if (Number.isFinite(pd)) {
      sd += pd * pd * dt;
      if (pd > mxd) mxd = pd;
      durd += dt;
    }
    if (!Number.isFinite(a) || !Number.isFinite(b) || !Number.isFinite(c)) continue;
    const p = Math.hypot(a, b);
    sx += a * a * dt;
    sy += b * b * dt;
    sth += c * c * dt;
    iae += p * dt;
    if (p > mx) mx = p;
    for (let i = 0; i < 4; i++) {
      const ti = tau[i][k];
      if (Number.isFinite(ti)) eff += ti * ti * dt;
      if (FR[i][k] > peak[i]) peak[i] = FR[i][k];
    }
    dur += dt;
  }
  if (!(dur > 0)) return out;
  return {
    t0: t[i0], t1: t[last],
    rms_e_x: Math.sqrt(sx / dur), rms_e_y: Math.sqrt(sy / dur), rms_e_theta: Math.sqrt(sth / dur),
    rms_e_p: Math.sqrt((sx + sy) / dur), iae_e_p: iae, max_e_p: mx, effort: eff,
    rms_e_pd: durd > 0 ? Math.sqrt(sd / durd) : NaN, max_e_pd: durd > 0 ? mxd : NaN,
    firing_peak: peak, rules: R.map((r) => r[last]),
  };
}
