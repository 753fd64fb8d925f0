// Tracking errors e_x, e_y, e_θ (body frame, eq. (15)) against time, all lanes overlaid; optionally on a
// symmetric-log axis (ctx.logErrors()), which shows a 0.2 m transient and a 40 µm steady error together.

import { createTimeChart, stackCharts, isAcross } from "./timechart.js";

const PARTS = [
  ["e_x", "e_x", "m"],
  ["e_y", "e_y", "m"],
  ["e_theta", "e_θ", "rad"],
];

export function createErrorsChart(el, lanes, ctx) {
  const log = !!ctx.logErrors?.();
  const across = isAcross(el);
  const charts = PARTS.map(([col, label, unit], k) =>
    createTimeChart(el, lanes, ctx, {
      legend: k === PARTS.length - 1,
      xAxis: across || k === PARTS.length - 1, // one time axis under a stack, one per chart side by side
      name: label,
      unit: `${label} [${unit}]`,
      log,
      lines: (lane) => [{ col: `L${lane.index}.${col}`, label: lane.name }],
    }),
  );
  return stackCharts(el, charts, across);
}
