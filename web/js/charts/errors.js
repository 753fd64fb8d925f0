// Tracking errors e_x, e_y, e_θ (body frame, eq. (15)) against time, all lanes overlaid.

import { createTimeChart, stackCharts } from "./timechart.js";

const PARTS = [
  ["e_x", "e_x", "m"],
  ["e_y", "e_y", "m"],
  ["e_theta", "e_θ", "rad"],
];

export function createErrorsChart(el, lanes, ctx) {
  const charts = PARTS.map(([col, label, unit], k) =>
    createTimeChart(el, lanes, ctx, {
      legend: k === PARTS.length - 1,
      unit: `${label} [${unit}]`,
      lines: (lane) => [{ col: `L${lane.index}.${col}`, label: lane.name }],
    }),
  );
  return stackCharts(el, charts);
}
