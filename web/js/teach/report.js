// Report helpers: JSON safe inside <script type="application/json">, the metrics tables of a report (units per
// row, ratios against a reference lane) and the comparison of a saved run's metrics with the live ones over
// the same window. Pure module: never touches `document`.

import { metricRows, fmtIn, fmtRatio, rowUnit } from "../metricrows.js";

/** JSON text that cannot close its <script> element nor start a comment: < > & U+2028 U+2029 escaped. */
export function scriptJson(value) {
  return JSON.stringify(value).replace(/[<>&\u2028\u2029]/g, (c) => `\\u${c.charCodeAt(0).toString(16).padStart(4, "0")}`);
}

/** The metrics a report and a comparison show: the metrics card's numeric rows (label, base unit), from the
 * metric catalogue (GET /api/schema `metrics`). */
export function reportRows(catalogue) {
  return metricRows(catalogue).filter((r) => !r.list && !r.pd && r.key !== "time_per_step_us");
}

/** "t ∈ [3, 25.13] s" for a window (ends to 4 significant digits). */
export function windowText(t0, t1) {
  const f = (v) => String(+Number(v).toPrecision(4));
  return `t ∈ [${f(t0)}, ${f(t1)}] s`;
}

/**
 * A report's metrics table: one row per metric with a value (its unit in the first cell, chosen from the
 * row's values), a column per lane, then "lane / reference" ratio columns (fmtRatio: "1/52" when 52× smaller).
 * @param {{name:string, metrics:object}[]} lanes
 * @param {object[]} catalogue the metric catalogue
 * @param {number} ref index of the reference lane (the first, e.g. SMC)
 * @returns {{head:string[], rows:string[][]}}
 */
export function metricsTable(lanes, catalogue, ref = 0) {
  const others = lanes.map((_, j) => j).filter((j) => j !== ref);
  const head = ["metric", ...lanes.map((l) => l.name), ...others.map((j) => `${lanes[j].name} / ${lanes[ref].name}`)];
  const rows = [];
  for (const r of reportRows(catalogue)) {
    const vals = lanes.map((l) => l.metrics?.[r.key]);
    if (!vals.some(Number.isFinite)) continue;
    const u = rowUnit(vals, r.unit);
    rows.push([u.label ? `${r.label} [${u.label}]` : r.label, ...vals.map((v) => fmtIn(v, u)), ...others.map((j) => fmtRatio(vals[j], vals[ref]))]);
  }
  return { head, rows };
}

/**
 * Rows of live against saved metrics per lane (matched by index), with the ratio live / saved and the unit
 * both are read in. Both sides must cover the same window (the caller's).
 * @param {{name:string, metrics:object}[]} live
 * @param {{name:string, metrics:object}[]} saved
 * @param {object[]} catalogue the metric catalogue (labels and units)
 * @param {string[]} [keys] the metrics compared (default: the report's)
 * @returns {{lane:string, saved:string, key:string, label:string, unit:{label:string, factor:number}, live:number, ref:number, ratio:number}[]}
 */
export function compareRows(live, saved, catalogue, keys = reportRows(catalogue).map((r) => r.key)) {
  const known = reportRows(catalogue);
  const rows = [];
  live.forEach((l, j) => {
    const s = saved[j];
    if (!s) return;
    for (const key of keys) {
      const a = l.metrics?.[key];
      const b = s.metrics?.[key];
      if (typeof a !== "number" || typeof b !== "number" || !Number.isFinite(a) || !Number.isFinite(b)) continue;
      const row = known.find((r) => r.key === key);
      const unit = rowUnit([a, b], row?.unit ?? "");
      rows.push({ lane: l.name, saved: s.name, key, label: row?.label ?? key, unit, live: a, ref: b, ratio: b !== 0 ? a / b : NaN });
    }
  });
  return rows;
}
