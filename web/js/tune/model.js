// Pure logic of the Tune view (never touches `document`, tested by node --test): job specifications from
// the form, the grid of a sweep's rows, colour scales, the Pareto front of a study's trials.

import { modelFields } from "../disturbs.js";
import { rowUnit } from "../metricrows.js";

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

/** The form's metrics window: t0 [s], t1 [s] ("" or null: the horizon), band [m] of the settling time. */
function windowOf(w) {
  const t1 = w?.t1 === "" || w?.t1 === null || w?.t1 === undefined ? null : Number(w.t1);
  return { t0: Number(w?.t0 ?? 0), t1, band: Number(w?.band ?? 1e-3) };
}

/**
 * The spec of a job from the form's values.
 * @param {{kind:string, lane:number, params:object[], metric:string, metric2?:string|null,
 *          requirements?:{metric:string, limit:number|string}[], window:{t0:number|string, t1?:number|string|null,
 *          band?:number|string}, trials?:number, samples?:number, seed?:number, noise?:Record<string, number>|null,
 *          metrics:string[]}} f
 *   window: the metrics window every point is scored over (the job records it); requirements (studies): signal
 *   requirements metric ≤ limit (overshoot, settling time, max |e_p| after t0, peak τ), rows without a limit
 *   left out; noise (robustness): sensor noise in every sample, these σ (pose [m], heading [rad], omega
 *   [rad/s]) times a factor drawn from U(NOISE_FACTOR), with a noise seed per sample drawn from the seed;
 *   null: exact sensors
 */
export function specFromForm(f) {
  const reqs = (f.requirements || []).filter((r) => r.metric && r.limit !== "" && r.limit !== null && r.limit !== undefined);
  const metrics = [...new Set([f.metric, ...(f.metric2 ? [f.metric2] : []), ...reqs.map((r) => r.metric), ...f.metrics])];
  const params = f.params.filter((p) => p.name);
  const window = windowOf(f.window);
  if (f.kind === "sweep") {
    return { kind: "sweep", lane: f.lane, metrics, window, axes: params.map((p) => ({ ...range(p), steps: Math.round(Number(p.steps)) })) };
  }
  if (f.kind === "study") {
    const objectives = [{ metric: f.metric }, ...(f.metric2 ? [{ metric: f.metric2 }] : [])];
    const constraints = reqs.map((r) => ({ metric: r.metric, limit: Number(r.limit) }));
    return {
      kind: "study", lane: f.lane, metrics, window, params: params.map(range), objectives, pareto: objectives.length > 1,
      constraints, n_trials: Math.round(Number(f.trials)), seed: Math.round(Number(f.seed ?? 0)),
    };
  }
  const noise = f.noise ? { noise: { sigma: { ...f.noise }, low: NOISE_FACTOR[0], high: NOISE_FACTOR[1] } } : {};
  return { kind: "robust", metrics, window, samples: Math.round(Number(f.samples)), seed: Math.round(Number(f.seed ?? 0)), ...noise };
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
 * What the Tune plot draws for a job's rows: a heatmap (2-D sweep, with its colour bar in `unit`), a line
 * (1-D sweep), the Pareto front (a study with two objectives, front in red), or the objective or metric
 * against trial or sample (best in red, a study's best-so-far line; robustness samples in their lane's
 * colour). Plotted metric values are in `unit` (its label on the axis).
 * @param {object} spec the job's specification
 * @param {object[]} rows rows so far
 * @param {string} m the metric shown
 * @param {Map<string, string>} colours lane name → colour
 * @param {{label:string, factor:number}} [unit] the unit the metric is shown in (value / factor)
 */
export function plotView(spec, rows, m, colours = new Map(), unit = { label: "", factor: 1 }) {
  const named = (name) => (unit.label ? `${name} [${unit.label}]` : name);
  const inUnit = (v) => (v === null || v === undefined ? NaN : v / unit.factor);
  if (spec.kind === "sweep" && spec.axes.length === 2) {
    return { type: "heatmap", grid: sweepGrid(spec, rows, m), xName: spec.axes[0].name, yName: spec.axes[1].name, unit };
  }
  if (spec.kind === "sweep") {
    const pts = rows.map((r) => ({ x: r.params[spec.axes[0].name], y: inUnit(r.metrics[m]), index: r.index, status: r.status }));
    return { type: "line", points: pts, xName: spec.axes[0].name, yName: named(m), logX: spec.axes[0].scale === "log" };
  }
  if (spec.kind === "study" && spec.pareto) {
    const front = new Set(paretoFront(rows));
    const pts = rows.filter((r) => r.values).map((r) => ({ x: r.values[0], y: r.values[1], index: r.index, highlight: front.has(r.trial) }));
    return { type: "scatter", points: pts, xName: spec.objectives[0].metric, yName: spec.objectives[1].metric };
  }
  const study = spec.kind === "study";
  const best = study ? bestOf(rows) : null;
  // a study's objective is the metric itself (in its unit) when it is one metric of weight 1
  const plain = study && spec.objectives.length === 1 && (spec.objectives[0].weight ?? 1) === 1;
  const pts = rows.map((r) => ({
    x: r.index, y: study ? (r.values ? (plain ? inUnit(r.values[0]) : r.values[0]) : NaN) : inUnit(r.metrics[m]), index: r.index, status: r.status,
    highlight: r.index === best, colour: study ? undefined : colours.get(r.lane),
  }));
  const yName = study ? (plain ? named(spec.objectives[0].metric) : "objective") : named(m);
  return { type: "scatter", points: pts, xName: study ? "trial" : "sample", yName, best: study };
}

function bestOf(rows) {
  let best = null;
  for (const r of rows) if (r.values && (best === null || r.values[0] < best.values[0])) best = r;
  return best ? best.index : null;
}

/** Parameter names of a job's spec, in its order (a sweep's axes, a study's ranges, a robustness job's draws). */
export function paramNames(spec) {
  if (spec.kind === "sweep") return spec.axes.map((a) => a.name);
  if (spec.kind === "study") return spec.params.map((p) => p.name);
  return (spec.draws || []).map((d) => d.name);
}

/** Parameters searched on a log scale. */
export function logParams(spec) {
  const ranges = spec.kind === "sweep" ? spec.axes : spec.kind === "study" ? spec.params : [];
  return new Set(ranges.filter((r) => r.scale === "log").map((r) => r.name));
}

/** The running best (smallest y) of points in x order, as a step line [{x, y}] (non-finite y skipped). */
export function bestSoFar(points) {
  const out = [];
  let best = Infinity;
  for (const p of [...points].sort((a, b) => a.x - b.x)) {
    if (Number.isFinite(p.y) && p.y < best) best = p.y;
    if (Number.isFinite(best)) out.push({ x: p.x, y: best });
  }
  return out;
}

/**
 * The trial table: one column per parameter and metric (and a study's objective), rows sorted by a column
 * (missing numbers last whichever the direction).
 * @param {object} spec the job's specification
 * @param {object[]} rows rows so far
 * @param {{key:string, dir:number}} sort column key and 1 (ascending) or -1
 * @returns {{columns:{key:string, label:string, metric?:string}[], rows:object[], value:(row:object, key:string)=>number|string}}
 */
export function trialTable(spec, rows, sort = { key: "index", dir: 1 }) {
  const metrics = spec.metrics || [];
  const columns = [
    { key: "index", label: spec.kind === "study" ? "trial" : spec.kind === "robust" ? "sample" : "point" },
    ...(spec.kind === "robust" ? [{ key: "lane", label: "lane" }] : []),
    { key: "status", label: "status" },
    ...paramNames(spec).map((n) => ({ key: `p:${n}`, label: n })),
    ...(spec.kind === "study" ? [{ key: "value", label: "objective" }] : []),
    ...metrics.map((m) => ({ key: `m:${m}`, label: m, metric: m })),
  ];
  const value = (r, key) => {
    if (key === "index" || key === "lane" || key === "status") return r[key];
    if (key === "value") return r.values ? r.values[0] : NaN;
    const v = key.startsWith("p:") ? r.params[key.slice(2)] : r.metrics[key.slice(2)];
    return v === null || v === undefined ? NaN : v;
  };
  const missing = (v) => typeof v === "number" && !Number.isFinite(v);
  const sorted = [...rows].sort((a, b) => {
    const x = value(a, sort.key);
    const y = value(b, sort.key);
    if (missing(x) || missing(y)) return missing(x) - missing(y);
    return x < y ? -sort.dir : x > y ? sort.dir : a.index - b.index; // ties in index order
  });
  return { columns, rows: sorted, value };
}

/**
 * The unit a metric's values are shown in: prefixed from the largest (metricrows.js rowUnit: "m" → "mm" for
 * 0.06 mm), a ratio ("1") in per cent.
 * @param {number[]} values the values shown together (one colour bar, axis or column)
 * @param {string} base the metric's unit (GET /api/tune/options metric_units)
 */
export function unitFor(values, base = "") {
  if (base === "1") return { label: "%", factor: 0.01 };
  return rowUnit(values, base);
}
