// Pure logic of the Tune view (never touches `document`, tested by node --test): job specifications from
// the form, the grid of a sweep's rows, colour scales, the Pareto front of a study's trials.

import { modelFields } from "../disturbs.js";

/** The range of the factor on the chosen sensor-noise σ that a robustness job with noise draws from. */
export const NOISE_FACTOR = [0.5, 2];

/**
 * The σ fields a robustness job's noise takes (pose, heading, omega: the Noise model's bounds, units and
 * defaults from GET /api/tune/options `noise_sigma`); its seed is drawn per sample, so it is left out.
 * @param {object} schema the Noise model's JSON schema
 */
export function noiseFields(schema) {
  return modelFields(schema).filter((f) => f.name !== "seed");
}

/** An axis or range from the form: {name, low, high, steps?, log} → the spec's field shape. */
function range({ name, low, high, log }) {
  return { name, low: Number(low), high: Number(high), scale: log ? "log" : "linear" };
}

/**
 * The spec of a job from the form's values.
 * @param {{kind:string, lane:number, params:object[], metric:string, metric2?:string|null, limit?:number|null,
 *          trials?:number, samples?:number, seed?:number, noise?:Record<string, number>|null, metrics:string[]}} f
 *   noise (robustness): sensor noise in every sample, these σ (pose [m], heading [rad], omega [rad/s]) times a
 *   factor drawn from U(NOISE_FACTOR), with a noise seed per sample drawn from the seed; null: exact sensors
 */
export function specFromForm(f) {
  const metrics = [...new Set([f.metric, ...(f.metric2 ? [f.metric2] : []), ...f.metrics])];
  const params = f.params.filter((p) => p.name);
  if (f.kind === "sweep") {
    return { kind: "sweep", lane: f.lane, metrics, axes: params.map((p) => ({ ...range(p), steps: Math.round(Number(p.steps)) })) };
  }
  if (f.kind === "study") {
    const objectives = [{ metric: f.metric }, ...(f.metric2 ? [{ metric: f.metric2 }] : [])];
    const constraints = f.limit === null || f.limit === undefined || f.limit === "" ? [] : [{ metric: "peak_tau", limit: Number(f.limit) }];
    return {
      kind: "study", lane: f.lane, metrics, params: params.map(range), objectives, pareto: objectives.length > 1,
      constraints, n_trials: Math.round(Number(f.trials)), seed: Math.round(Number(f.seed ?? 0)),
    };
  }
  const noise = f.noise ? { noise: { sigma: { ...f.noise }, low: NOISE_FACTOR[0], high: NOISE_FACTOR[1] } } : {};
  return { kind: "robust", metrics, samples: Math.round(Number(f.samples)), seed: Math.round(Number(f.seed ?? 0)), ...noise };
}

/** Number of points (trials, samples) a spec asks for. */
export function pointsOf(spec) {
  if (spec.kind === "sweep") return spec.axes.reduce((n, a) => n * a.steps, 1);
  return spec.kind === "study" ? spec.n_trials : spec.samples;
}

/**
 * The cells of a 1-D or 2-D sweep for one metric.
 * Point index i·n1 + j holds value i of axis 0 (x) and j of axis 1 (y).
 * @returns {{nx:number, ny:number, x:number[], y:number[], value:Float64Array, status:string[], index:number[]}}
 */
export function sweepGrid(spec, rows, metric) {
  const nx = spec.axes[0].steps;
  const ny = spec.axes.length > 1 ? spec.axes[1].steps : 1;
  const value = new Float64Array(nx * ny).fill(NaN);
  const status = new Array(nx * ny).fill("pending");
  const x = new Array(nx).fill(NaN);
  const y = new Array(ny).fill(NaN);
  for (const r of rows) {
    const i = Math.floor(r.index / ny);
    const j = r.index % ny;
    if (i >= nx) continue;
    x[i] = r.params[spec.axes[0].name];
    if (ny > 1) y[j] = r.params[spec.axes[1].name];
    status[r.index] = r.status;
    const v = r.metrics[metric];
    value[r.index] = v === null || v === undefined ? NaN : v;
  }
  return { nx, ny, x, y, value, status, index: [...Array(nx * ny).keys()] };
}

/** Finite minimum and maximum of some numbers (NaN ignored); null when there is none. */
export function extent(values) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    if (Number.isFinite(v)) {
      lo = Math.min(lo, v);
      hi = Math.max(hi, v);
    }
  }
  return lo <= hi ? [lo, hi] : null;
}

const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]]; // viridis

/** A colour scale over [lo, hi] (log when both ends are positive and span more than a decade). */
export function colourScale(lo, hi) {
  const log = lo > 0 && hi / lo > 10;
  const f = (v) => (log ? Math.log(v) : v);
  const a = f(lo);
  const span = f(hi) - a || 1;
  return {
    log,
    colour(v) {
      const u = Math.min(1, Math.max(0, (f(v) - a) / span)) * (STOPS.length - 1);
      const k = Math.min(STOPS.length - 2, Math.floor(u));
      const t = u - k;
      const c = STOPS[k].map((s, n) => Math.round(s + t * (STOPS[k + 1][n] - s)));
      return `rgb(${c[0]}, ${c[1]}, ${c[2]})`;
    },
  };
}

/** Trial numbers of the non-dominated points among [{trial, values:[a, b, …]}] (both minimised). */
export function paretoFront(points) {
  const ok = points.filter((p) => Array.isArray(p.values) && p.values.every(Number.isFinite));
  const dominates = (a, b) => a.values.every((v, k) => v <= b.values[k]) && a.values.some((v, k) => v < b.values[k]);
  return ok.filter((p) => !ok.some((q) => dominates(q, p))).map((p) => p.trial);
}

/**
 * What the Tune plot draws for a job's rows: a heatmap (2-D sweep), a line (1-D sweep), the Pareto front
 * (a study with two objectives, front in red), or the objective or metric against trial or sample (best in red;
 * robustness samples in their lane's colour).
 * @param {object} spec the job's specification
 * @param {object[]} rows rows so far
 * @param {string} m the metric shown
 * @param {Map<string, string>} colours lane name → colour
 */
export function plotView(spec, rows, m, colours = new Map()) {
  if (spec.kind === "sweep" && spec.axes.length === 2) {
    return { type: "heatmap", grid: sweepGrid(spec, rows, m), xName: spec.axes[0].name, yName: spec.axes[1].name };
  }
  if (spec.kind === "sweep") {
    const pts = rows.map((r) => ({ x: r.params[spec.axes[0].name], y: r.metrics[m] ?? NaN, index: r.index, status: r.status }));
    return { type: "line", points: pts, xName: spec.axes[0].name, yName: m, logX: spec.axes[0].scale === "log" };
  }
  if (spec.kind === "study" && spec.pareto) {
    const front = new Set(paretoFront(rows));
    const pts = rows.filter((r) => r.values).map((r) => ({ x: r.values[0], y: r.values[1], index: r.index, highlight: front.has(r.trial) }));
    return { type: "scatter", points: pts, xName: spec.objectives[0].metric, yName: spec.objectives[1].metric };
  }
  const study = spec.kind === "study";
  const best = study ? bestOf(rows) : null;
  const pts = rows.map((r) => ({
    x: r.index, y: study ? (r.values ? r.values[0] : NaN) : r.metrics[m] ?? NaN, index: r.index, status: r.status,
    highlight: r.index === best, colour: study ? undefined : colours.get(r.lane),
  }));
  return { type: "scatter", points: pts, xName: study ? "trial" : "sample", yName: study ? "objective" : m };
}

function bestOf(rows) {
  let best = null;
  for (const r of rows) if (r.values && (best === null || r.values[0] < best.values[0])) best = r;
  return best ? best.index : null;
}
