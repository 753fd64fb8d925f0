// Wheel torque τ_i and sliding variable s_i = ω_d,i − ω_i of the chosen wheel, stacked (side by side in a
// short, wide pane).

import { createTimeChart, stackCharts, isAcross } from "./timechart.js";

export function createTorquesChart(el, lanes, ctx) {
  const i = ctx.wheel();
  const across = isAcross(el);
  const tau = createTimeChart(el, lanes, ctx, {
    legend: false,
    xAxis: across, // one time axis under a stack, one per chart side by side
    unit: `τ${i} [N·m]`,
    name: `τ${i}`,
    lines: (lane) => [{ col: `L${lane.index}.tau${i}`, label: lane.name }],
  });
  const s = createTimeChart(el, lanes, ctx, {
    unit: `s${i} [rad/s]`,
    name: `s${i}`,
    lines: (lane) => [{ col: `L${lane.index}.s${i}`, label: lane.name }],
  });
  return stackCharts(el, [tau, s], across);
}
