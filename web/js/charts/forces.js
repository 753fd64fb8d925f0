// Lumped uncertainty F_i against the network estimate F̂_i for the chosen wheel (Fig. 13): F as a wide
// pale band in the lane's colour, F̂ as a thin line of the same colour, so "F̂ inside the band" reads as
// a good approximation even where the two overlap.

import { createTimeChart } from "./timechart.js";

export function createForcesChart(el, lanes, ctx) {
  const i = ctx.wheel();
  return createTimeChart(el, lanes, ctx, {
    unit: `F${i}, F̂${i} [N·m]`,
    name: `F${i}`,
    lines: (lane) => [
      { col: `L${lane.index}.F${i}`, label: `${lane.name} F`, width: 6, alpha: 0.3 },
      ...(lane.controller === "smc" ? [] : [{ col: `L${lane.index}.F_hat${i}`, label: `${lane.name} F̂`, width: 1.5 }]),
    ],
  });
}
