// Parallel coordinates of a job's rows (optuna-dashboard's view): one vertical axis per parameter and one for
// the metric, each finished row a polyline coloured by its metric (the heatmap's viridis scale), the best in
// red. Built as an element tree {tag, attrs, text?, children?} like teach/svg.js, so ui code turns it into DOM
// nodes with textContent (never markup). Pure module: never touches `document`.

import { colourScale, extent, logParams, paramNames } from "./model.js";

const M = { l: 16, r: 16, t: 34, b: 40 };
const FONT = 14;

function fmt(v) {
  if (!Number.isFinite(v)) return "–";
  const a = Math.abs(v);
  return a !== 0 && (a < 1e-2 || a >= 1e4) ? v.toExponential(2) : String(+v.toPrecision(3));
}

/**
 * @param {object} spec the job's specification
 * @param {object[]} rows rows so far (only finished rows with a finite metric are drawn)
 * @param {string} metric the metric of the last axis and the colour
 * @param {{width:number, height:number, unit?:{label:string, factor:number}, max?:number}} size, the metric's
 *   unit and the most rows drawn (the best ones by the metric; the caption says how many of how many)
 * @returns {{tag:string, attrs:object, children:object[]}|null} null when no row can be drawn
 */
export function parallelTree(spec, rows, metric, { width, height, unit = { label: "", factor: 1 }, max = 500 }) {
  const names = paramNames(spec);
  const logs = logParams(spec);
  const finished = rows.filter((r) => Number.isFinite(r.metrics?.[metric]) && names.every((n) => Number.isFinite(r.params[n])));
  if (!finished.length || !names.length) return null;
  const ok = finished.length > max ? [...finished].sort((a, b) => a.metrics[metric] - b.metrics[metric]).slice(0, max) : finished;
  const axes = [...names.map((n) => ({ name: n, get: (r) => r.params[n], log: logs.has(n) })),
    { name: unit.label ? `${metric} [${unit.label}]` : metric, get: (r) => r.metrics[metric] / unit.factor, log: false }];
  for (const a of axes) {
    a.range = extent(ok.map(a.get));
    a.log = a.log && a.range[0] > 0;
  }
  const pw = width - M.l - M.r;
  const ph = height - M.t - M.b;
  const X = (k) => M.l + (axes.length === 1 ? pw / 2 : (k / (axes.length - 1)) * pw);
  const Y = (a, v) => {
    const f = (x) => (a.log ? Math.log(x) : x);
    const [lo, hi] = a.range;
    const u = hi > lo ? (f(v) - f(lo)) / (f(hi) - f(lo)) : 0.5;
    return M.t + ph - u * ph;
  };
  const mr = extent(ok.map((r) => r.metrics[metric]));
  const scale = colourScale(mr[0], mr[1]);
  const best = ok.reduce((b, r) => (r.metrics[metric] < b.metrics[metric] ? r : b), ok[0]);
  const withUnit = (v) => `${fmt(v / unit.factor)}${unit.label ? ` ${unit.label}` : ""}`;
  const line = (r, stroke, w) => ({
    tag: "polyline",
    attrs: { points: axes.map((a, k) => `${X(k).toFixed(1)},${Y(a, a.get(r)).toFixed(1)}`).join(" "), fill: "none", stroke, "stroke-width": w, "stroke-opacity": 0.8 },
    children: [{ tag: "title", attrs: {}, text: `${spec.kind === "study" ? "trial" : "point"} ${r.index}: ${metric} = ${withUnit(r.metrics[metric])}` }],
  });
  const text = (x, y, t, anchor = "middle") => ({ tag: "text", attrs: { x, y, "text-anchor": anchor, "font-size": FONT, fill: "currentColor" }, text: String(t) });
  const kids = ok.filter((r) => r !== best).map((r) => line(r, scale.colour(r.metrics[metric]), 1.2));
  kids.push(line(best, "#b3261e", 2.5));
  axes.forEach((a, k) => {
    const x = X(k);
    const anchor = k === 0 ? "start" : k === axes.length - 1 ? "end" : "middle";
    kids.push(
      { tag: "line", attrs: { x1: x, x2: x, y1: M.t, y2: M.t + ph, stroke: "currentColor", "stroke-width": 1 } },
      text(x, M.t - 18, a.name, anchor),
      text(x, M.t - 3, fmt(a.range[1]), anchor),
      text(x, M.t + ph + 16, fmt(a.range[0]), anchor),
    );
  });
  const shown = ok.length < finished.length ? `the ${ok.length} best of ${finished.length} rows` : `${ok.length} rows`;
  kids.push(text(M.l, height - 4, `${shown}; red: the best (${withUnit(best.metrics[metric])})`, "start"));
  return { tag: "svg", attrs: { width, height, viewBox: `0 0 ${width} ${height}`, role: "img", "aria-label": `Parallel coordinates of ${metric}` }, children: kids };
}
