// Shared uPlot option factories: sizing, the time-window x scale, event markers and overlay alignment.

export const SYNC_KEY = "t";
export const FONT = '13px system-ui, "DejaVu Sans", sans-serif';
export const GRID = { stroke: "#e7eaef", width: 1 };
export const AXIS = { stroke: "#3b4250", font: FONT, labelFont: FONT, grid: GRID, ticks: { stroke: "#c9ced6" } };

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
          if (!events.length) return;
          const { left, top, width, height } = u.bbox;
          const c = u.ctx;
          const x0 = u.scales.x.min;
          const x1 = u.scales.x.max;
          c.save();
          c.lineWidth = 1.5 * devicePixelRatio;
          c.setLineDash([5 * devicePixelRatio, 4 * devicePixelRatio]);
          c.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
          c.textBaseline = "top";
          for (const e of events) {
            if (!(e.t >= x0 && e.t <= x1)) continue;
            const x = Math.round(u.valToPos(e.t, "x", true));
            const col = e.scope === "lane" ? ctx.laneColour(e.lane) : "#6b7280";
            c.strokeStyle = col;
            c.beginPath();
            c.moveTo(x, top);
            c.lineTo(x, top + height);
            c.stroke();
            c.fillStyle = col;
            c.fillText(ctx.label?.(e) ?? e.path, Math.min(x + 3, left + width - 40 * devicePixelRatio), top + 2);
          }
          c.restore();
        },
      ],
    },
  };
}

/** x scale pinned to the time window [t − W, t] (W = 0: everything retained). */
export function windowRange(ctx) {
  return (u, dmin, dmax) => {
    const H = ctx.horizon?.() || Infinity;
    const w = Math.min(ctx.window() || Infinity, H);
    const tNow = ctx.now();
    if (!ctx.window() || !Number.isFinite(w)) return [Math.min(dmin ?? 0, tNow), Math.max(tNow, (dmin ?? 0) + 1e-3)];
    if (!(tNow > 0)) return [0, w];
    return [Math.max(0, tNow - w), Math.max(tNow, w)];
  };
}

/** Symmetric-ish auto y range with padding; never collapses to zero height. */
export function padRange(u, dmin, dmax) {
  if (dmin === null || dmax === null || !Number.isFinite(dmin) || !Number.isFinite(dmax)) return [-1, 1];
  if (dmin === dmax) {
    const d = Math.abs(dmin) * 0.1 || 1e-6;
    return [dmin - d, dmax + d];
  }
  const pad = (dmax - dmin) * 0.06;
  return [dmin - pad, dmax + pad];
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

/** Base options of a time chart. */
export function timeOpts({ title, unit, width, height, series, ctx, yRange = padRange, legend = true }) {
  return {
    title,
    width,
    height,
    pxAlign: 0,
    legend: { show: legend, live: true },
    cursor: { sync: { key: SYNC_KEY, setSeries: false }, drag: { x: false, y: false }, points: { size: 6 } },
    scales: { x: { time: false, range: windowRange(ctx) }, y: { range: yRange } },
    axes: [
      { ...AXIS, size: 34, values: (u, v) => v.map((x) => `${+x.toFixed(2)}`) },
      { ...AXIS, size: 64, space: 12, label: unit, labelSize: 16, values: (u, v) => v.map(fmtTick) },
    ],
    series: [{ label: "t [s]", value: (u, v) => (v === null || v === undefined ? "–" : v.toFixed(3)) }, ...series],
    plugins: [markersPlugin(ctx)],
  };
}

export function fmtTick(v) {
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-3) return v.toExponential(1).replace("e+", "e");
  return `${+v.toPrecision(3)}`;
}

export function valueFmt(u, v) {
  return v === null || v === undefined || Number.isNaN(v) ? "–" : fmtTick(v);
}
