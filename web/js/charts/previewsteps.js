// One preview plan drawn step by step (teach/previewsteps.js): Pd, the robot's path, P0, then the mapping
// point, the entry arc and point, the virtual point with the control polygon, and the Bezier curve.

import uPlot from "../ui/uplot-tracked.js";
import { axis, sizeOf, fmtTick } from "./common.js";
import { polyline, markers } from "./xyparts.js";
import { equalRanges } from "../geometry.js";

const AXES = { x: 40 + 10, y: 56 + 10 }; // axis sizes below and left, plus uPlot's padding [px]
const FIXED = [{ scale: "x", auto: false }, { scale: "y", auto: false }];
const E = [new Float64Array(0), new Float64Array(0)];
const two = (a, b) => (a && b ? [Float64Array.of(a[0], b[0]), Float64Array.of(a[1], b[1])] : E);

/** Labels beside the named points (canvas text, from the plan's numbers only); [text, point, dx, dy, align]. */
function labelsPlugin(get) {
  return { hooks: { draw: [(u) => {
    const c = u.ctx;
    const r = devicePixelRatio;
    c.save();
    c.font = `${14 * r}px system-ui, sans-serif`;
    c.fillStyle = "#16181d";
    for (const [text, p, dx, dy, align] of get()) {
      if (!p) continue;
      c.textAlign = align;
      c.fillText(text, u.valToPos(p[0], "x", true) + dx * r, u.valToPos(p[1], "y", true) + dy * r);
    }
    c.restore();
  }] } };
}

/**
 * @param {HTMLElement} el
 * @returns {{show(view:{ref, path, p0, all, step}|null):void, resize():void, destroy():void, uplot:object}}
 *   view.step is an element of previewSteps(); ref and path are [xs, ys]
 */
export function createPreviewStepsChart(el) {
  let view = null;
  let ranges = { x: [-1, 1], y: [-1, 1] };
  const s = (label, stroke, width, dash, paths = polyline) => ({ label, stroke, fill: paths === polyline ? null : stroke, width, dash, paths, points: { show: false }, facets: FIXED });
  const series = [{}, s("Pd", "#6b7280", 1.5, [6, 4]), s("robot path", "#9aa0a8", 1.5), s("P0 → Pd(t_map)", "#0072b2", 1.5, [2, 3]),
    s("entry arc D_e", "#009e73", 5), s("control polygon", "#cc79a7", 1.5, [4, 3]), s("Bezier (19)", "#d55e00", 3),
    s("points", "#16181d", 2, undefined, markers(5))];
  const box = document.createElement("div");
  box.className = "chart";
  el.append(box);
  const labels = () => {
    const d = view?.step.draw || {};
    return [["P0", view?.p0, 10, 5, "left"], ["Pd(t_map)", d.map, -10, -8, "right"], ["P_ety", d.ety, 10, 18, "left"], ["P_vir", d.vir, 0, -12, "center"]];
  };
  const opts = {
    mode: 2, ...sizeOf(box), legend: { show: false },
    cursor: { drag: { x: false, y: false, setScale: false }, points: { show: false } },
    scales: { x: { time: false, auto: false, range: () => ranges.x }, y: { auto: false, range: () => ranges.y } },
    axes: [axis({ size: 40, label: "X [m]", labelSize: 18, values: (u, v) => v.map(fmtTick) }),
      axis({ size: 56, label: "Y [m]", labelSize: 18, values: (u, v) => v.map(fmtTick) })],
    series, plugins: [labelsPlugin(labels)],
  };
  const u = new uPlot(opts, [null, ...series.slice(1).map(() => E)], box);

  function fit() {
    const pts = (view?.all || []).filter(Boolean);
    if (!pts.length) return;
    const xs = pts.map((p) => p[0]);
    const ys = pts.map((p) => p[1]);
    const pad = 0.15 * Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 0.1);
    const { width, height } = sizeOf(box); // the plot area is this less the axes (uPlot's bbox updates later)
    ranges = equalRanges(Math.min(...xs) - pad, Math.max(...xs) + pad, Math.min(...ys) - pad, Math.max(...ys) + pad, width - AXES.y, height - AXES.x);
  }

  function show(v) {
    view = v;
    if (!v) {
      u.setData([null, ...series.slice(1).map(() => E)]);
      return;
    }
    const d = v.step.draw;
    const pts = [v.p0, d.map, d.ety, d.vir].filter(Boolean);
    fit();
    u.setData([null, v.ref, v.path, two(v.p0, d.map), d.arc ? [d.arc.x, d.arc.y] : E,
      d.vir ? [Float64Array.of(v.p0[0], d.vir[0], d.ety[0]), Float64Array.of(v.p0[1], d.vir[1], d.ety[1])] : E,
      d.curve ? [d.curve.x, d.curve.y] : E, [Float64Array.from(pts, (p) => p[0]), Float64Array.from(pts, (p) => p[1])]]);
  }
  return {
    show,
    resize: () => {
      u.setSize(sizeOf(box));
      show(view);
    },
    destroy: () => (u.destroy(), box.remove()),
    uplot: u,
  };
}
