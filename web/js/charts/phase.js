// Phase portrait of the sliding variable: s_i against ṡ_i (by differencing samples) for the chosen wheel,
// one trace per lane over the charts' time window, its latest point marked: reaching, then the bounded set.

import uPlot from "../ui/uplot-tracked.js";
import { axis, sizeOf, fmtTick } from "./common.js";
import { polyline, markers, FACETS } from "./xyparts.js";
import { differentiate } from "../teach/lyapunov.js";

export function createPhaseChart(el, lanes, ctx) {
  const series = [{}];
  for (const l of lanes) {
    series.push({ label: l.name, stroke: l.colour, width: 1.5, paths: polyline, points: { show: false }, facets: FACETS });
    series.push({ label: `${l.name} now`, stroke: l.colour, fill: l.colour, paths: markers(5), points: { show: false }, facets: FACETS });
  }
  const box = document.createElement("div");
  box.className = "chart";
  el.append(box);
  const wheel = () => ctx.wheel();
  const opts = {
    mode: 2, ...sizeOf(box), legend: { show: false },
    cursor: { drag: { x: false, y: false, setScale: false }, points: { show: false } },
    scales: { x: { time: false }, y: {} },
    axes: [
      axis({ size: 40, label: `s${wheel()} [rad/s]`, labelSize: 18, values: (u, v) => v.map(fmtTick) }),
      axis({ size: 64, label: `ṡ${wheel()} [rad/s²]`, labelSize: 18, values: (u, v) => v.map(fmtTick) }),
    ],
    series,
  };
  const empty = [new Float64Array(0), new Float64Array(0)];
  const u = new uPlot(opts, [null, ...series.slice(1).map(() => empty)], box);
  let dirty = true;

  function redraw() {
    const ring = ctx.ring();
    if (!dirty || !ring) return false;
    dirty = false;
    const w = ctx.window();
    const i0 = w ? Math.max(0, ring.windowStart(ctx.now() - w) - 1) : 0;
    const t = ring.view("t").subarray(i0);
    const data = [null];
    for (const l of lanes) {
      const s = ring.view(`L${l.index}.s${wheel()}`).subarray(i0);
      const ds = differentiate(t, s);
      const n = s.length;
      data.push([s, ds], n ? [s.subarray(n - 1), ds.subarray(n - 1)] : empty);
    }
    u.setData(data);
    return true;
  }
  return {
    push: () => (dirty = true), redraw,
    resize: () => {
      u.setSize(sizeOf(box));
      dirty = true;
    },
    invalidate: () => (dirty = true),
    destroy: () => (u.destroy(), box.remove()),
  };
}
