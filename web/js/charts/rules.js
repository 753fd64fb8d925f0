// Rule counts R_i (solid) and firing counts FR_i (dashed) of the chosen wheel's network (Fig. 14).

import { createTimeChart } from "./timechart.js";
import { DASH } from "./common.js";

export function createRulesChart(el, lanes, ctx) {
  const i = ctx.wheel();
  const net = lanes.filter((l) => l.controller !== "smc");
  return createTimeChart(el, net, ctx, {
    unit: `rules, wheel ${i}`,
    name: `R${i}`,
    intY: true,
    yRange: (u, lo, hi) => [0, Math.max(4, Math.ceil((hi || 0) * 1.15))],
    lines: (lane) => [
      { col: `L${lane.index}.R${i}`, label: `${lane.name} R`, width: 2.5 },
      { col: `L${lane.index}.FR${i}`, label: `${lane.name} FR`, dash: DASH.dash, width: 1.5 },
    ],
  });
}
