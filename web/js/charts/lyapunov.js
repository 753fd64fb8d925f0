// Lyapunov view of method.md §8 per lane: ½ sᵀMs (the measurable term of V, eq. (22)) and |s| against the
// band |F − F̂| / λmin(H) that eq. (27) implies, both on log scales over the charts' time window.

import uPlot from "../ui/uplot-tracked.js";
import { sizeOf, timeOpts, valueFmt, fmtTick } from "./common.js";
import { lyapunovColumns } from "../teach/lyapunov.js";

const positive = (a) => a.map((v) => (v > 0 ? v : NaN));

function logChart(el, series, ctx, unit) {
  const box = document.createElement("div");
  box.className = "chart";
  el.append(box);
  const opts = timeOpts({ title: "", unit, ...sizeOf(box, 26), series, ctx });
  opts.scales.y = { distr: 3, log: 10 };
  opts.axes[1].values = (u, v) => v.map((x) => (x === null || x === undefined ? "" : fmtTick(x))); // log ticks may be filtered to null
  return { u: new uPlot(opts, [[], ...series.map(() => [])], box), box };
}

/**
 * @param {HTMLElement} el
 * @param {object[]} lanes shown lanes
 * @param {object} ctx chart context (ring, now, window…) plus dynamics() → {M, lambda_min_H} or null
 */
export function createLyapunovChart(el, lanes, ctx) {
  const line = (label, stroke, dash) => ({ label, stroke, width: 2, dash, points: { show: false }, value: valueFmt });
  const a = logChart(el, lanes.map((l) => line(`${l.name} ½sᵀMs`, l.colour)), ctx, "½ sᵀMs [J]");
  const b = logChart(el, lanes.flatMap((l) => [line(`${l.name} |s|`, l.colour), line(`${l.name} band`, l.colour, [6, 4])]), ctx, "|s|, |F−F̂|/λmin(H) [rad/s]");
  let dirty = true;

  function redraw() {
    const ring = ctx.ring();
    const dyn = ctx.dynamics();
    if (!dirty || !ring || !dyn) return false;
    dirty = false;
    const w = ctx.window();
    const i0 = w ? Math.max(0, ring.windowStart(ctx.now() - w) - 1) : 0;
    const t = ring.view("t").subarray(i0);
    const dA = [t];
    const dB = [t];
    for (const l of lanes) {
      const r = lyapunovColumns((n) => ring.view(`L${l.index}.${n}`), dyn.M, dyn.lambda_min_H[l.index], i0);
      dA.push(positive(r.V));
      dB.push(positive(r.sNorm), positive(r.band));
    }
    a.u.setData(dA);
    b.u.setData(dB);
    return true;
  }
  const resize = () => {
    for (const c of [a, b]) c.u.setSize(sizeOf(c.box, 26));
    dirty = true;
  };
  requestAnimationFrame(resize);
  return {
    push: () => (dirty = true), redraw, resize, invalidate: () => (dirty = true),
    destroy: () => [a, b].forEach((c) => (c.u.destroy(), c.box.remove())),
  };
}
