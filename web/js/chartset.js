// All charts of the page: built for the current lanes, redrawn in one batch per animation frame (at most
// one setData per chart), hidden tabs skipped, chart work measured as performance measures "chart-batch".

import uPlot from "./ui/uplot-tracked.js";
import { SYNC_KEY, theme } from "./charts/common.js";
import { createXYChart } from "./charts/xy.js";
import { createErrorsChart } from "./charts/errors.js";
import { createRulesChart } from "./charts/rules.js";
import { createForcesChart } from "./charts/forces.js";
import { createTorquesChart } from "./charts/torques.js";
import { createMembershipChart } from "./charts/membership.js";
import { createMarginChart } from "./charts/margin.js";
import { downSpans } from "./chartview.js";

const MIN_INTERVAL_MS = 60;
const PANES = {
  errors: ["chart-errors", createErrorsChart],
  rules: ["chart-rules", createRulesChart],
  forces: ["chart-forces", createForcesChart],
  torques: ["chart-torques", createTorquesChart],
  membership: ["chart-mf", createMembershipChart],
  margin: ["chart-margin", createMarginChart],
};

/**
 * The accessors the charts read: the session state `S` (state.js), the overlay, the chart toolbar (wheel,
 * time window, membership lane) and the view options `view` (logErrors(), yFrom(): autoscale from this
 * time on, NaN for the whole window). `zoom.x` is the shared x zoom (null: the live window).
 */
export function chartContext(S, overlay, view = {}) {
  const $ = (id) => document.getElementById(id);
  const cfg = () => S.session?.config;
  return {
    zoom: { x: null }, zoomChanged: () => {}, resetZoom: () => {}, theme,
    logErrors: () => !!view.logErrors?.(), yFrom: () => view.yFrom?.() ?? NaN,
    downSpans: (j) => downSpans(S.lanes[j]),
    ring: () => S.ring, now: () => S.t, horizon: () => S.session?.horizon, window: () => +$("window").value,
    events: () => S.events, laneColour: (j) => S.lanes[j]?.colour || "#555", overlay, config: cfg,
    plans: (j) => S.plans[j], reference: () => S.reference, rules: (j) => S.rules[j], laneConfig: (j) => cfg()?.lanes?.[j],
    access: (j, w) => S.lanes[j]?.access?.[w - 1]?.ids, input: (j, w) => S.lanes[j]?.access?.[w - 1]?.omega,
    margins: () => S.margins,
    wheel: () => +$("wheel").value, membership: () => ({ lane: +$("mf-lane").value || 0, wheel: +$("wheel").value }),
    onInfo: (t) => ($("mf-info").textContent = t),
  };
}

/**
 * @param {object} ctx chart data accessors (ring, now, window, events, overlay, config, plans, rules, …)
 * @param {{visible:(name:string)=>boolean, onZoom?:(zoomed:boolean)=>void}} view which panes are on screen;
 *   told when the charts are zoomed or back on the live window
 */
export function createChartSet(ctx, view) {
  let charts = {};
  let scheduled = false;
  let drawnOnce = false;
  let measures = 0;
  let lastDraw = -Infinity;
  const firstDraw = [];
  uPlot.sync(SYNC_KEY);
  ctx.zoomChanged = () => {
    for (const c of Object.values(charts)) c.invalidate();
    view.onZoom?.(isZoomed());
    schedule();
  };
  ctx.resetZoom = () => {
    ctx.zoom.x = null;
    for (const c of Object.values(charts)) c.unzoom?.();
    ctx.zoomChanged();
  };
  const owner = new Map(); // observed element → chart name
  const toResize = new Set();
  const ro = new ResizeObserver((entries) => {
    for (const e of entries) if (e.contentRect.height > 0 && owner.has(e.target)) toResize.add(owner.get(e.target));
    if (toResize.size) requestAnimationFrame(flushResize);
  });
  let shownLanes = [];
  /** Resize one chart; a stack whose direction changed (chart-stack CSS) is built again for it. */
  function resizeOne(name) {
    if (charts[name]?.resize() === "rebuild") rebuild(name, shownLanes);
  }
  function flushResize() {
    for (const name of toResize) resizeOne(name);
    toResize.clear();
    schedule();
  }
  function observe(el, name) {
    if (!owner.has(el)) ro.observe(el);
    owner.set(el, name);
  }

  function build(lanes) {
    destroy();
    shownLanes = lanes;
    const shown = lanes.filter((l) => !l.hidden);
    const xyEl = document.getElementById("chart-xy");
    charts.xy = createXYChart(xyEl, lanes, ctx);
    observe(xyEl, "xy");
    for (const [name, [id, make]] of Object.entries(PANES)) {
      const el = document.getElementById(id);
      el.replaceChildren();
      charts[name] = make(el, shown, ctx);
      observe(el, name);
    }
    requestAnimationFrame(() => resize()); // the layout may have moved while the charts were built
    schedule();
  }

  function rebuild(name, lanes) {
    const [id, make] = PANES[name];
    charts[name]?.destroy();
    const el = document.getElementById(id);
    el.replaceChildren();
    charts[name] = make(el, lanes.filter((l) => !l.hidden), ctx);
    schedule();
  }

  function destroy() {
    for (const c of Object.values(charts)) c.destroy();
    charts = {};
  }

  /** Whether any time chart shows a zoom instead of the live window. */
  function isZoomed() {
    return !!ctx.zoom.x || Object.values(charts).some((c) => c.zoomed?.());
  }

  function frame() {
    scheduled = false;
    const t0 = performance.now();
    if (t0 - lastDraw < MIN_INTERVAL_MS) {
      // Leave the main thread to the 3D scene in between: charts refresh at ≤ 1000/MIN_INTERVAL_MS Hz.
      scheduled = true;
      setTimeout(() => requestAnimationFrame(frame), MIN_INTERVAL_MS - (t0 - lastDraw));
      return;
    }
    lastDraw = t0;
    let did = false;
    for (const [name, c] of Object.entries(charts)) {
      if (name !== "xy" && !view.visible(name)) continue;
      did = c.redraw() || did;
    }
    const t1 = performance.now();
    if (did) {
      performance.measure("chart-batch", { start: t0, end: t1 });
      if (++measures > 2000) {
        performance.clearMeasures("chart-batch");
        measures = 0;
      }
      if (!drawnOnce && ctx.ring()?.length) {
        drawnOnce = true;
        performance.mark("first-frame-drawn");
        document.body.dataset.firstFrame = "1";
        for (const cb of firstDraw.splice(0)) setTimeout(cb, 0);
      }
    }
  }

  function schedule() {
    if (scheduled) return;
    scheduled = true;
    requestAnimationFrame(frame);
  }

  /** New data arrived: mark every chart dirty and draw on the next animation frame. */
  function push(f) {
    for (const c of Object.values(charts)) c.push(f);
    schedule();
  }

  function resize() {
    for (const name of Object.keys(charts)) if (name === "xy" || view.visible(name)) resizeOne(name);
    schedule();
  }

  function invalidate(name) {
    charts[name]?.invalidate();
    resizeOne(name);
    schedule();
  }

  /** Lane legend of the XY chart (colour + name, hidden lanes left out). */
  function legend(el, lanes) {
    el.replaceChildren();
    for (const l of lanes.filter((x) => !x.hidden)) {
      const s = document.createElement("span");
      s.className = "lg-lane";
      s.style.setProperty("--lane", l.colour); // a swatch (app.css): the name stays in the ink colour, readable
      s.title = l.name; // a long name is cut with an ellipsis: every lane keeps a place in the legend
      s.textContent = l.name;
      el.append(s);
    }
    const pd = document.createElement("span");
    pd.style.color = theme().ref;
    pd.textContent = "╌ Pd";
    el.append(pd);
  }

  /** Run cb once the first chart frame with data is drawn (at once if it already was). */
  function afterFirstDraw(cb) {
    if (drawnOnce) cb();
    else firstDraw.push(cb);
  }

  return { build, rebuild, push, resize, invalidate, destroy, schedule, afterFirstDraw, legend, resetZoom: ctx.resetZoom, charts: () => charts };
}
