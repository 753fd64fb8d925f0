// XY paths (uPlot mode: 2, equal axes): the reference Pd, each lane's path and current position, each
// lane's Bezier re-plan with its control polygon (P0, Pvir, Pety) and mapping point, a saved run overlaid.

import uPlot from "../ui/uplot-tracked.js";
import { axis, theme, laneStroke, sizeOf, fmtTick } from "./common.js";
import { bezierPoints, equalRanges, extend } from "../geometry.js";
import { polylinePath, markers } from "./xyparts.js";

/** Path builder for unsorted x: polyline with NaN gaps, points closer than 0.6 px merged. */
const xyPath = polylinePath(0.6);

const EMPTY = [new Float64Array(0), new Float64Array(0)];

export function createXYChart(el, lanes, ctx) {
  const series = [{}];
  const slots = []; // how to fill each series' data
  const line = (label, stroke, width, dash, fill) => series.push({ label, stroke, width, dash, fill, paths: xyPath, points: { show: false }, facets: [{ scale: "x", auto: false }, { scale: "y", auto: false }] });
  const mark = (label, stroke, r, hollow) => series.push({ label, stroke, fill: hollow ? null : stroke, width: 2, paths: markers(r, hollow), points: { show: false }, facets: [{ scale: "x", auto: false }, { scale: "y", auto: false }] });

  const th = theme();
  line("reference Pd", th.ref, 1.5, [6, 4]);
  slots.push({ kind: "ref" });
  for (const lane of lanes) {
    if (lane.hidden) continue;
    const j = lane.index;
    const col = laneStroke(lane.colour);
    line(`${lane.name} plan`, col, 2, [3, 3]);
    slots.push({ kind: "plan", j });
    line(`${lane.name} control polygon`, col, 1, [1, 3]);
    slots.push({ kind: "poly", j });
    mark(`${lane.name} P0/Pvir/Pety/map`, col, 4, true);
    slots.push({ kind: "ctrl", j });
    line(lane.name, col, 2.2);
    slots.push({ kind: "path", j });
    mark(`${lane.name} now`, col, 5, false);
    slots.push({ kind: "now", j });
  }
  const ov = ctx.overlay();
  if (ov) {
    for (const lane of ov.lanes) {
      line(`${ov.name}: ${lane.name}`, th.idle, 1.5, [2, 2]);
      slots.push({ kind: "overlay", j: lane.index });
    }
  }

  const { width, height } = sizeOf(el);
  const opts = {
    mode: 2,
    width,
    height,
    legend: { show: false },
    cursor: { drag: { x: false, y: false, setScale: false }, points: { show: false } },
    scales: { x: { time: false, auto: false, range: (u) => ranges.x }, y: { auto: false, range: (u) => ranges.y } },
    axes: [
      axis({ size: 38, label: "X [m]", labelSize: 18, values: (u, v) => v.map(fmtTick) }),
      axis({ size: 60, label: "Y [m]", labelSize: 18, values: (u, v) => v.map(fmtTick) }),
    ],
    series,
  };
  let ranges = { x: [-1, 1], y: [-1, 1] };
  const u = new uPlot(opts, [null, ...slots.map(() => EMPTY)], el);
  let dirty = true;

  function reference() {
    const r = ctx.reference?.();
    return r ? [r.x, r.y] : EMPTY;
  }

  function planData(j, kind) {
    const list = ctx.plans(j) || [];
    const p = list[list.length - 1];
    if (!p) return EMPTY;
    if (kind === "plan") {
      const b = bezierPoints(p.p0, p.p_vir, p.p_ety);
      return [b.x, b.y];
    }
    if (kind === "poly") return [Float64Array.of(p.p0[0], p.p_vir[0], p.p_ety[0]), Float64Array.of(p.p0[1], p.p_vir[1], p.p_ety[1])];
    const pts = [p.p0, p.p_vir, p.p_ety, p.p_map];
    return [Float64Array.from(pts, (q) => q[0]), Float64Array.from(pts, (q) => q[1])];
  }

  function redraw() {
    if (!dirty) return false;
    dirty = false;
    const ring = ctx.ring();
    const o = ctx.overlay();
    const data = [null];
    const ext = { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity };
    for (const s of slots) {
      let d = EMPTY;
      if (s.kind === "ref") d = reference();
      else if (s.kind === "path" && ring) d = [ring.view(`L${s.j}.X`), ring.view(`L${s.j}.Y`)];
      else if (s.kind === "now" && ring && ring.length) d = [Float64Array.of(ring.last(`L${s.j}.X`)), Float64Array.of(ring.last(`L${s.j}.Y`))];
      else if (s.kind === "overlay" && o) d = [o.cols[`L${s.j}.X`] || [], o.cols[`L${s.j}.Y`] || []];
      else if (s.kind === "plan" || s.kind === "poly" || s.kind === "ctrl") d = planData(s.j, s.kind);
      if (s.kind !== "overlay") extend(ext, d[0], d[1]);
      data.push(d);
    }
    const bw = u.bbox.width || width;
    const bh = u.bbox.height || height;
    ranges = equalRanges(ext.x0, ext.x1, ext.y0, ext.y1, bw, bh);
    u.setData(data, false);
    u.batch(() => {
      u.setScale("x", { min: ranges.x[0], max: ranges.x[1] });
      u.setScale("y", { min: ranges.y[0], max: ranges.y[1] });
    });
    return true;
  }

  return {
    push() {
      dirty = true;
    },
    redraw,
    invalidate() {
      dirty = true;
    },
    resize() {
      u.setSize(sizeOf(el));
      dirty = true;
    },
    destroy() {
      u.destroy();
    },
    uplot: u,
  };
}
