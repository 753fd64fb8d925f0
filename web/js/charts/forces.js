// Lumped uncertainty F_i (solid) against the network estimate F̂_i (dashed) for the chosen wheel (Fig. 13).

import { createTimeChart } from "./timechart.js";
import { DASH } from "./common.js";

export function createForcesChart(el, lanes, ctx) {
  const i = ctx.wheel();
  return createTimeChart(el, lanes, ctx, {
    unit: `F${i}, F̂${i} [N·m]`,
    lines: (lane) => [
      { col: `L${lane.index}.F${i}`, label: `${lane.name} F`, width: 1.5 },
      ...(lane.controller === "smc" ? [] : [{ col: `L${lane.index}.F_hat${i}`, label: `${lane.name} F̂`, dash: DASH.dash, width: 2.5 }]),
    ],
  });
}
