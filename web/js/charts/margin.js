// History of the stability margin (method.md §10) per lane, from the server's low-rate checks (state.margins),
// on a log scale: the one-step ρ solid, the envelope ρ̄ over F's phase dashed (the alarm reads it), with ρ = 1
// and the alarm level e^(rate_limit·dt) that the server sends drawn.

import uPlot from "../ui/uplot-tracked.js";
import { sizeOf, timeOpts, valueFmt, fmtTick, DASH } from "./common.js";
import { withAlpha } from "./timechart.js";

/** Draw horizontal lines at ρ = 1 and at the alarm level of ρ̄ (from the server, once known). */
function levelsPlugin(alarm) {
  // the ρ = 1 label sits under its line at the left, the alarm's over its line at the right: 1 and e^(300·dt)
  // are a few pixels apart on the log axis
  const line = (u, y, colour, label, below) => {
    const c = u.ctx;
    const { left, width } = u.bbox;
    const py = Math.round(u.valToPos(y, "y", true));
    c.save();
    c.strokeStyle = colour;
    c.fillStyle = colour;
    c.lineWidth = 1.5 * devicePixelRatio;
    c.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
    c.beginPath();
    c.moveTo(left, py);
    c.lineTo(left + width, py);
    c.stroke();
    c.font = `${14 * devicePixelRatio}px system-ui, sans-serif`;
    c.textBaseline = below ? "top" : "bottom";
    c.textAlign = below ? "left" : "right";
    const x = below ? left + 40 * devicePixelRatio : left + width - 8 * devicePixelRatio;
    c.fillText(label, x, py + (below ? 3 : -3) * devicePixelRatio);
    c.restore();
  };
  const draw = (u) => {
    line(u, 1, "#b54708", "ρ = 1", true);
    const a = alarm();
    if (Number.isFinite(a)) line(u, a, "#b42318", `alarm ρ̄ = ${a.toFixed(4)}`);
  };
  return { hooks: { draw: [draw] } };
}

/** Columns for uPlot: the longest lane's check times; other lanes (a prefix: checks at the same steps) padded. */
export function marginData(margins, lanes) {
  const longest = lanes.reduce((best, l) => ((margins[l.index]?.t.length ?? 0) > (margins[best]?.t.length ?? 0) ? l.index : best), lanes[0]?.index ?? 0);
  const t = margins[longest]?.t ?? [];
  const data = [t];
  for (const l of lanes) {
    const m = margins[l.index] ?? { rho: [], rho_bar: [] };
    for (const col of [m.rho, m.rho_bar]) {
      const out = new Array(t.length);
      for (let i = 0; i < t.length; i++) out[i] = i < col.length && col[i] !== null && col[i] > 0 ? col[i] : null;
      data.push(out);
    }
  }
  return data;
}

export function createMarginChart(el, lanes, ctx) {
  const series = [];
  for (const l of lanes) {
    series.push({ label: `${l.name} ρ`, stroke: l.colour, width: 2.5, points: { show: false }, value: valueFmt, spanGaps: false });
    series.push({ label: `${l.name} ρ̄`, stroke: withAlpha(l.colour, 0.7), width: 2, dash: DASH.dash, points: { show: false }, value: valueFmt, spanGaps: false });
  }
  const chartEl = document.createElement("div");
  chartEl.className = "chart";
  el.appendChild(chartEl);
  const { width, height } = sizeOf(chartEl, 26);
  const opts = timeOpts({
    title: "", unit: "ρ, envelope ρ̄", width, height, series, ctx,
    yRange: (u, lo, hi) => [Math.min(0.3, lo || 0.3), Math.max(1.5, (hi || 1) * 1.3)],
  });
  opts.scales.y.distr = 3; // log: ρ near 1 and a runaway ρ of 100 both readable
  opts.axes[1].values = (u, v) => v.map((x) => (x === null || x === undefined ? "" : fmtTick(x))); // log axes leave some ticks unlabelled
  const alarm = () => lanes.map((l) => ctx.margins()[l.index]?.alarm).find(Number.isFinite);
  opts.plugins = [...opts.plugins, levelsPlugin(alarm)];
  const u = new uPlot(opts, [[], ...series.map(() => [])], chartEl);
  let dirty = true;
  return {
    push() {
      dirty = true;
    },
    redraw() {
      if (!dirty) return false;
      dirty = false;
      u.setData(marginData(ctx.margins(), lanes));
      return true;
    },
    resize() {
      u.setSize(sizeOf(chartEl, u.root.querySelector(".u-legend")?.offsetHeight || 26));
      dirty = true;
    },
    invalidate() {
      dirty = true;
    },
    destroy() {
      u.destroy();
      chartEl.remove();
    },
    uplot: u,
  };
}
