// Shared uPlot option factories: sizing, colours from the page theme, the time-window x scale (or the
// zoom), y ranges (linear or symmetric-log, optionally leaving the start transient out), event markers and
// overlay alignment.

import { interactPlugin } from "./interact.js";
import { extentFrom, paddedRange, LOG_LINTHRESH, spreadTicks, labelRow } from "../chartview.js";

export const SYNC_KEY = "t";
export const FONT = '14px system-ui, "DejaVu Sans", sans-serif';

/** Chart colours from the page's CSS variables (light or dark theme, css/app.css). */
export function theme() {
  const css = getComputedStyle(document.documentElement);
  const v = (name, fallback) => css.getPropertyValue(name).trim() || fallback;
  return {
    axis: v("--chart-axis", "#3b4250"), grid: v("--chart-grid", "#e7eaef"), ticks: v("--chart-ticks", "#c9ced6"),
    ref: v("--chart-ref", "#6b7280"), ink: v("--ink", "#16181d"), card: v("--card", "#ffffff"), idle: v("--chart-idle", "#a3a9b3"),
    dark: v("--dark", "0") === "1",
  };
}

/** Axis options in the current theme. */
export function axis(extra = {}) {
  const th = theme();
  return { stroke: th.axis, font: FONT, labelFont: FONT, grid: { stroke: th.grid, width: 1 }, ticks: { stroke: th.ticks }, ...extra };
}

/** A lane's colour as drawn: pure black (the palette's last colour) would vanish on the dark theme. */
export function laneStroke(colour) {
  return theme().dark && /^#0{6}$/.test(String(colour)) ? "#e8e8e8" : colour;
}

/** Inner size of a chart element, leaving room for the legend. */
export function sizeOf(el, legend = 0) {
  const r = el.getBoundingClientRect();
  return { width: Math.max(120, Math.floor(r.width)), height: Math.max(60, Math.floor(r.height) - legend) };
}

/** Dash patterns per role so that lines differ by more than colour (colour-blind safety). */
export const DASH = { solid: [], dash: [8, 4], dot: [2, 3], long: [14, 5] };

/** Event-marker plugin: a vertical line per applied change, coloured by its lane (grey: scenario). */
export function markersPlugin(ctx) {
  return {
    hooks: {
      draw: [
        (u) => {
          const events = ctx.events();
          const drawn = [];
          if (!events.length) return void (u.root.dataset.markers = "");
          const { left, top, width, height } = u.bbox;
          const c = u.ctx;
          const x0 = u.scales.x.min;
          const x1 = u.scales.x.max;
          c.save();
          c.lineWidth = 1.5 * devicePixelRatio;
          c.setLineDash([5 * devicePixelRatio, 4 * devicePixelRatio]);
          c.font = `${14 * devicePixelRatio}px system-ui, sans-serif`;
          c.textBaseline = "top";
          const rows = []; // the right end of the last label on each row [canvas px]
          for (const e of events) {
            if (!(e.t >= x0 && e.t <= x1)) continue;
            const x = Math.round(u.valToPos(e.t, "x", true));
            const one = e.kind === "disturb" && e.lanes?.length === 1 ? e.lanes[0] : e.scope === "lane" ? e.lane : null;
            const col = one !== null ? laneStroke(ctx.laneColour(one)) : theme().ref;
            c.setLineDash(e.kind === "disturb" ? [] : [5 * devicePixelRatio, 4 * devicePixelRatio]); // a disturbance: solid
            c.strokeStyle = col;
            c.beginPath();
            c.moveTo(x, top);
            c.lineTo(x, top + height);
            c.stroke();
            c.fillStyle = col;
            const label = ctx.label?.(e) ?? e.path;
            const w = c.measureText(label).width;
            const lx = Math.max(left, Math.min(x + 3, left + width - w));
            const row = labelRow(rows, lx, w, 6 * devicePixelRatio);
            if (row < 0) continue; // no room: the line alone (its change is in the log)
            c.fillText(label, lx, top + 2 + row * 17 * devicePixelRatio);
            drawn.push(label);
          }
          c.restore();
          u.root.dataset.markers = drawn.join("|"); // what is drawn, for a look from the tests
        },
      ],
    },
  };
}

/** x scale pinned to the time window [t − W, t] (W = 0: everything retained), or to the zoom. */
export function windowRange(ctx) {
  return (u, dmin, dmax) => {
    if (ctx.zoom?.x) return ctx.zoom.x;
    const H = ctx.horizon?.() || Infinity;
    const w = Math.min(ctx.window() || Infinity, H);
    const tNow = ctx.now();
    if (!ctx.window() || !Number.isFinite(w)) return [Math.min(dmin ?? 0, tNow), Math.max(tNow, (dmin ?? 0) + 1e-3)];
    if (!(tNow > 0)) return [0, w];
    return [Math.max(0, tNow - w), Math.max(tNow, w)];
  };
}

/**
 * Values of an overlay column at the live sample times (nearest sample, NaN outside the overlay).
 * `ot` must be ascending. Returns a Float64Array of t.length.
 */
export function alignOverlay(t, ot, ov, out) {
  const n = t.length;
  const res = out && out.length >= n ? out.subarray(0, n) : new Float64Array(n);
  const m = ot ? ot.length : 0;
  let j = 0;
  for (let i = 0; i < n; i++) {
    const ti = t[i];
    while (j + 1 < m && ot[j + 1] <= ti) j++;
    if (!m || ti < ot[0] || ti > ot[m - 1]) {
      res[i] = NaN;
      continue;
    }
    const k = j + 1 < m && ot[j + 1] - ti < ti - ot[j] ? j + 1 : j;
    res[i] = ov[k] ?? NaN;
  }
  return res;
}

/**
 * The y range of a time chart: the box zoom if any, else `fixed` (a physics-bounded range), else autoscale
 * over the shown series, from ctx.yFrom() on when the page leaves the start transient out.
 */
export function yRangeOf(ctx, view, { log = false, fixed = null } = {}) {
  return (u, dmin, dmax) => {
    if (view.y) return view.y;
    const from = ctx.yFrom?.();
    const ext = Number.isFinite(from) ? extentFrom(u.data, u.series.map((s) => s.show), from) : [dmin, dmax];
    if (fixed) return fixed(u, ext?.[0] ?? dmin, ext?.[1] ?? dmax);
    return paddedRange(ext?.[0] ?? NaN, ext?.[1] ?? NaN, log);
  };
}

/** A time chart's own view state: its box zoom (null: none) and measured points. */
export function newView() {
  return { y: null, pts: [] };
}

/**
 * Base options of a time chart. `view` holds the chart's y zoom and measured points; `log` puts the y axis
 * on a symmetric-log (asinh) scale, linear below LOG_LINTHRESH; `intY` gives integer ticks (counts).
 */
export function timeOpts({ title, unit, name, width, height, series, ctx, view = newView(), yRange = null, legend = true, log = false, intY = false, xAxis = true }) {
  const y = { range: yRangeOf(ctx, view, { log, fixed: yRange }) };
  if (log) Object.assign(y, { distr: 4, log: 10, asinh: LOG_LINTHRESH });
  const yAxis = axis({ size: 72, space: 30, label: unit, labelSize: 18, values: (u, v) => v.map(fmtTick), ...(log ? { filter: spreadTicks } : {}) });
  if (intY) Object.assign(yAxis, { incrs: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000], values: (u, v) => v.map((x) => String(Math.round(x))) });
  return {
    title,
    width,
    height,
    pxAlign: 0,
    legend: { show: legend, live: true },
    cursor: {
      sync: { key: SYNC_KEY, setSeries: false, filters: { pub: (type) => type === "mousemove", sub: () => true } },
      drag: { x: true, y: true, uni: 40, setScale: false },
      points: { size: 7 },
    },
    scales: { x: { time: false, range: windowRange(ctx) }, y },
    axes: [xAxis ? axis({ size: 38, values: (u, v) => v.map((x) => `${+x.toFixed(2)}`) }) : axis({ size: 4, values: (u, v) => v.map(() => "") }), yAxis],
    series: [{ label: "t [s]", value: (u, v) => (v === null || v === undefined ? "–" : v.toFixed(3)) }, ...series],
    plugins: [markersPlugin(ctx), interactPlugin(ctx, view, { name: name || unit, unit: unitOf(unit) })],
  };
}

/** "e_x [m]" → "m". */
function unitOf(label) {
  return /\[([^\]]+)\]/.exec(label || "")?.[1] || "";
}

export function fmtTick(v) {
  if (v === null || v === undefined) return ""; // a tick the axis leaves unlabelled (log axes)
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-3) return v.toExponential(1).replace(".0e", "e").replace("e+", "e");
  return `${+v.toPrecision(3)}`;
}

export function valueFmt(u, v) {
  return v === null || v === undefined || Number.isNaN(v) ? "–" : fmtTick(v);
}
