// Generic streaming time chart: one uPlot over the ring's time window (or the zoom), lanes overlaid in
// their colours, a diverged lane's lines stopped where it diverged, a saved run overlaid in grey, event
// markers, shared cursor (uPlot.sync("t")), zoom / pan / measure (interact.js).

import uPlot from "../ui/uplot-tracked.js";
import { sizeOf, timeOpts, alignOverlay, valueFmt, laneStroke, theme, newView } from "./common.js";
import { maskDown } from "../chartview.js";

/**
 * @param {HTMLElement} el container
 * @param {object[]} lanes lanes {index, name, colour, hidden}
 * @param {object} ctx data accessors (see main.js)
 * @param {{title:string, unit:string, lines:(lane:object)=>object[], log?:boolean, intY?:boolean}} spec
 *   lines(lane) → [{col, label, dash, width}] with col the ring column name (e.g. "L0.e_x")
 */
export function createTimeChart(el, lanes, ctx, spec) {
  const cols = [];
  const series = [];
  for (const lane of lanes) {
    for (const ln of spec.lines(lane)) {
      cols.push({ col: ln.col, overlay: false, lane: lane.index });
      const colour = laneStroke(lane.colour);
      series.push({
        label: ln.label,
        stroke: ln.alpha ? withAlpha(colour, ln.alpha) : colour,
        width: ln.width ?? 2,
        dash: ln.dash,
        show: !lane.hidden,
        spanGaps: false,
        points: { show: false },
        value: valueFmt,
      });
    }
  }
  const ov = ctx.overlay();
  if (ov) {
    for (const lane of ov.lanes) {
      for (const ln of spec.lines(lane)) {
        if (!ov.cols[ln.col]) continue;
        cols.push({ col: ln.col, overlay: true });
        series.push({ label: `${ov.name} (${ln.label})`, stroke: theme().idle, width: 1.5, dash: [3, 3], points: { show: false }, value: valueFmt });
      }
    }
  }
  const chartEl = document.createElement("div");
  chartEl.className = "chart";
  el.appendChild(chartEl);
  const legend = spec.legend !== false;
  const { width, height } = sizeOf(chartEl, legend ? 26 : 0);
  const view = newView(); // this chart's box zoom and measured points
  const opts = timeOpts({ title: "", unit: spec.unit, name: spec.name, width, height, series, ctx, view, yRange: spec.yRange, legend, log: spec.log, intY: spec.intY, xAxis: spec.xAxis !== false });
  const u = new uPlot(opts, [[], ...series.map(() => [])], chartEl);
  u.root.dataset.log = spec.log ? "1" : "";
  const legendH = () => (legend ? u.root.querySelector(".u-legend")?.offsetHeight || 26 : 0);
  const scratch = cols.map(() => null);
  if (legend && legendH() > 30) u.setSize(sizeOf(chartEl, legendH()));
  let dirty = true;

  function redraw() {
    if (!dirty) return false;
    dirty = false;
    const ring = ctx.ring();
    if (!ring) return false;
    const w = ctx.window();
    const z = ctx.zoom?.x;
    const from = z ? z[0] : w ? ctx.now() - w : -Infinity;
    const i0 = Number.isFinite(from) ? Math.max(0, ring.windowStart(from) - 1) : 0;
    const t = ring.view("t").subarray(i0);
    const data = [t];
    const o = ctx.overlay();
    cols.forEach((c, k) => {
      if (!c.overlay) {
        const v = ring.view(c.col).subarray(i0);
        const spans = ctx.downSpans(c.lane);
        data.push(spans.length ? (scratch[k] = maskDown(t, v, spans, scratch[k])) : v);
      } else {
        scratch[k] = alignOverlay(t, o?.cols.t, o?.cols[c.col] || [], scratch[k]);
        data.push(scratch[k]);
      }
    });
    u.setData(data);
    return true;
  }

  function resize() {
    const s = sizeOf(chartEl, legendH());
    u.setSize(s);
    dirty = true;
  }

  return {
    push() {
      dirty = true;
    },
    redraw,
    resize,
    invalidate() {
      dirty = true;
    },
    zoomed: () => !!view.y,
    unzoom() {
      view.y = null;
      view.pts = [];
      dirty = true;
    },
    destroy() {
      u.destroy();
      chartEl.remove();
    },
    uplot: u,
  };
}

/** "#rrggbb" + alpha → "rgba(r, g, b, a)". */
export function withAlpha(hex, a) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(String(hex));
  if (!m) return hex;
  return `rgba(${parseInt(m[1], 16)}, ${parseInt(m[2], 16)}, ${parseInt(m[3], 16)}, ${a})`;
}

/** Whether a stack sets its charts side by side (the CSS grid of a short, wide pane): each needs a time axis. */
export function isAcross(el) {
  return getComputedStyle(el).display === "grid";
}

/**
 * Several time charts stacked in one element, sharing the chart interface. Built for the stack's direction
 * (`across`: side by side); its resize answers "rebuild" when the direction changed since (chartset.js).
 */
export function stackCharts(el, charts, across = false) {
  // Each chart was sized when it was alone in the stack: size them again now that all share it.
  charts.forEach((c) => c.resize());
  return {
    push: (f) => charts.forEach((c) => c.push(f)),
    redraw: () => charts.map((c) => c.redraw()).some(Boolean),
    resize: () => (isAcross(el) !== across ? "rebuild" : charts.forEach((c) => c.resize())),
    invalidate: () => charts.forEach((c) => c.invalidate()),
    unzoom: () => charts.forEach((c) => c.unzoom?.()),
    zoomed: () => charts.some((c) => c.zoomed?.()),
    destroy: () => charts.forEach((c) => c.destroy()),
  };
}
