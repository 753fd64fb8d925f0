// Tracking metrics of one lane over a time window, from the decimated samples in the ring (rectangle rule
// at the sample interval, each sample weighting the interval before it). Pure module: never touches
// `document`. The metrics and their definitions are the server's catalogue (GET /api/schema `metrics`,
// omr_core/metrics.py): this module applies each entry's window `rule` to its `signal` and knows no metric by
// name. The server's figures are exact at full rate but cover the run so far; these follow the window the
// page chose.
//
// Two position errors: e_p against the reference the lane tracks (P_ref: its own Bezier re-plan when preview
// is on, method.md §7.5), and e_pd against the original reference Pd(t) at the same time, |Pd − P| from the
// X, Y, Xd, Yd samples. Without preview both are the same; with preview the second includes the phase shift
// the plan introduced.

import { isDown } from "./chartview.js";

const WHEELS = [1, 2, 3, 4];
export const REFRESH_MS = 250;
export const COST_SHARE = 0.05;

/**
 * The wait [ms] before the live table computes its window metrics again, after a computation that took
 * `costMs`: every REFRESH_MS, and no more than COST_SHARE of the page's main thread (the window from t0 grows
 * with the run, and a busy machine slows every pass: the table then refreshes less often rather than holding
 * back the frames and charts, issue 23).
 */
export function refreshGap(costMs) {
  return Math.max(REFRESH_MS, costMs / COST_SHARE);
}

/**
 * The signals at sample k: a number, or four (one per wheel). Every signal of omr_core.metrics.Signal but the
 * kernel's (`machine` rule: the server's figure stands).
 * @param {(name: string) => ArrayLike<number>} col a lane's column by name
 */
function signals(col) {
  const [ex, ey, eth, X, Y, Xd, Yd] = ["e_x", "e_y", "e_theta", "X", "Y", "Xd", "Yd"].map(col);
  const wheels = (name) => WHEELS.map((i) => col(`${name}${i}`));
  const [tau, R, FR] = ["tau", "R", "FR"].map(wheels);
  return {
    e_x: (k) => ex[k],
    e_y: (k) => ey[k],
    e_theta: (k) => eth[k],
    e_p: (k) => Math.hypot(ex[k], ey[k]),
    e_pd: (k) => Math.hypot(Xd[k] - X[k], Yd[k] - Y[k]),
    tau: (k) => tau.map((c) => c[k]),
    R: (k) => R.map((c) => c[k]),
    FR: (k) => FR.map((c) => c[k]),
  };
}

const sum = (xs, f) => xs.reduce((a, x) => (Number.isFinite(x) ? a + f(x) : a), 0);

/**
 * Window rules (omr_core.metrics.Rule): `add(state, x, dt, t, prev)` folds one sample in, `end(state)` gives
 * the value. A per-wheel signal folds to one number (ise, variation, max of τ) or stays per wheel (max of FR,
 * last of R) as the server's does.
 */
const RULES = {
  rms: { add: (s, x, dt) => { s.a += x * x * dt; s.d += dt; }, end: (s) => Math.sqrt(s.a / s.d) },
  ise: { add: (s, x, dt) => { s.a += (Array.isArray(x) ? sum(x, (v) => v * v) : x * x) * dt; }, end: (s) => s.a },
  iae: { add: (s, x, dt) => { s.a += Math.abs(x) * dt; }, end: (s) => s.a },
  itae: { add: (s, x, dt, t) => { s.a += t * Math.abs(x) * dt; }, end: (s) => s.a },
  variation: {
    add: (s, x, dt, t, prev) => { s.a += sum(x.map((v, i) => v - prev[i]), Math.abs); },
    end: (s) => s.a,
  },
  max: {
    add: (s, x) => {
      if (!Array.isArray(x)) s.a = Math.max(s.a, Math.abs(x));
      else if (s.perWheel) s.w = s.w.map((m, i) => (x[i] > m ? x[i] : m));
      else s.a = Math.max(s.a, ...x.filter(Number.isFinite).map(Math.abs));
    },
    end: (s) => (s.perWheel ? s.w : s.a),
  },
  last: { add: (s, x) => { s.v = x; }, end: (s) => s.v },
};

/** Whether a rule keeps one value per wheel (the rule counts, the firing counts). */
const perWheel = (m) => m.signal === "R" || m.signal === "FR";

/** The entries of the catalogue this module evaluates (all but what measures the machine). */
export const evaluated = (catalogue) => catalogue.filter((m) => RULES[m.rule]);

/**
 * @param {object[]} catalogue the metric catalogue (GET /api/schema `metrics`)
 * @param {object} ring columnar ring (ring.js) with t and L{j}.* columns
 * @param {number} j lane index
 * @param {number} tMin window start [s] (samples with t >= tMin)
 * @param {number} [tMax] window end [s] (samples with t <= tMax; a diverged lane stops at its divergence)
 * @param {number[][]} [down] spans (a, b) the lane was down (chartview.js downSpans): their samples repeat a
 *   diverged state and are left out
 * @returns {object} t0, t1 and every evaluated metric by name (NaN for a signal without finite samples)
 */
export function windowMetrics(catalogue, ring, j, tMin, tMax = Infinity, down = []) {
  const i0 = ring.windowStart(tMin);
  const t = ring.view("t");
  const out = { t0: NaN, t1: NaN };
  if (t.length - i0 < 2) return out;
  const sig = signals((name) => ring.view(`L${j}.${name}`));
  const acc = evaluated(catalogue).map((m) => ({ m, s: { a: 0, d: 0, v: undefined, perWheel: perWheel(m), w: [0, 0, 0, 0] }, n: 0 }));
  let last = i0;
  for (let k = i0 + 1; k < t.length && t[k] <= tMax; k++) {
    const dt = t[k] - t[k - 1];
    if (!(dt > 0) || (down.length && isDown(t[k], down))) continue;
    last = k;
    for (const a of acc) {
      const x = sig[a.m.signal](k);
      const finite = Array.isArray(x) ? x.some(Number.isFinite) : Number.isFinite(x);
      if (!finite) continue;
      RULES[a.m.rule].add(a.s, x, dt, t[k], a.m.rule === "variation" ? sig[a.m.signal](k - 1) : undefined);
      a.n++;
    }
  }
  if (last === i0) return out;
  out.t0 = t[i0];
  out.t1 = t[last];
  for (const a of acc) out[a.m.name] = a.n ? RULES[a.m.rule].end(a.s) : NaN;
  return out;
}
