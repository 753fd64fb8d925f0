// Membership functions μ_k(ω_i) = exp(−((ω_i − c_k)/σ_k)²) of one lane's network for the chosen wheel
// (eq. (10)), drawn live as rules appear; rules accessed this step highlighted, the current input ω_i
// marked, thresholds Mt (growth) and Mt1 (access) as dashed lines; at a rule birth (the break panel) the new
// rule dashed and the search window of Algorithm 1 shaded.

import uPlot from "../ui/uplot-tracked.js";
import { axis, theme, laneStroke, sizeOf, fmtTick } from "./common.js";

const N_CURVE = 90;
const BIRTH_INK = "#b3261e";

/** A rule birth (Alg. 1, the server's numbers): the search window x1 ± W shaded, the new rule dashed on top. */
function drawBirth(u, b) {
  const c = u.ctx;
  const { top, height: h } = u.bbox;
  const x0 = u.valToPos(b.access.lo, "x", true);
  const x1 = u.valToPos(b.access.hi, "x", true);
  c.globalAlpha = 0.1;
  c.fillStyle = theme().ink;
  c.fillRect(x0, top, x1 - x0, h);
  c.globalAlpha = 1;
  c.strokeStyle = BIRTH_INK;
  c.lineWidth = 3 * devicePixelRatio;
  c.setLineDash([8 * devicePixelRatio, 5 * devicePixelRatio]);
  c.beginPath();
  const { centre, width } = b.new;
  for (let q = 0; q <= N_CURVE; q++) {
    const x = centre - 3 * width + (6 * width * q) / N_CURVE;
    const px = u.valToPos(x, "x", true);
    const py = u.valToPos(Math.exp(-(((x - centre) / width) ** 2)), "y", true);
    if (q) c.lineTo(px, py);
    else c.moveTo(px, py);
  }
  c.stroke();
  c.setLineDash([]);
  c.fillStyle = BIRTH_INK;
  c.font = `${14 * devicePixelRatio}px system-ui, sans-serif`;
  c.fillText(`new rule #${b.new.id}`, u.valToPos(centre, "x", true) + 4, u.valToPos(1, "y", true) + 30 * devicePixelRatio);
}

/**
 * @param {HTMLElement} el
 * @param {object[]} lanes
 * @param {object} ctx chart accessors; with `birth()` returning a rule birth (the break panel), that birth is drawn
 */
export function createMembershipChart(el, lanes, ctx) {
  const chartEl = document.createElement("div");
  chartEl.className = "chart";
  el.appendChild(chartEl);
  let xr = [-10, 10];
  const legendPx = ctx.birth ? 0 : 26;
  const { width, height } = sizeOf(chartEl, legendPx);
  const draw = (u) => {
    const sel = ctx.membership();
    const lane = lanes.find((l) => l.index === sel.lane);
    const wheels = ctx.rules(sel.lane);
    const rb = wheels && wheels[sel.wheel - 1];
    const c = u.ctx;
    const { left, top, width: w, height: h } = u.bbox;
    c.save();
    c.setLineDash([]);
    c.beginPath();
    c.rect(left, top, w, h);
    c.clip();
    if (rb && rb.id.length) {
      const acc = new Set(ctx.access(sel.lane, sel.wheel) || []);
      const colour = laneStroke(lane?.colour || "#0072B2");
      const th = theme();
      for (let pass = 0; pass < 2; pass++) {
        for (let k = 0; k < rb.id.length; k++) {
          const fired = acc.has(rb.id[k]);
          if ((pass === 0) === fired) continue; // idle rules first, fired rules on top
          const ck = rb.centre[k];
          const sk = rb.width[k];
          c.beginPath();
          for (let q = 0; q <= N_CURVE; q++) {
            const x = ck - 3 * sk + (6 * sk * q) / N_CURVE;
            const px = u.valToPos(x, "x", true);
            const py = u.valToPos(Math.exp(-(((x - ck) / sk) ** 2)), "y", true);
            if (q) c.lineTo(px, py);
            else c.moveTo(px, py);
          }
          c.strokeStyle = fired ? colour : th.idle;
          c.lineWidth = (fired ? 3.5 : 1.2) * devicePixelRatio;
          c.globalAlpha = fired ? 1 : 0.8;
          c.stroke();
          if (fired) {
            c.fillStyle = colour;
            c.globalAlpha = 0.12;
            c.fill();
          }
        }
      }
    }
    const birth = ctx.birth?.();
    if (birth) drawBirth(u, birth);
    const omega = ctx.input(sel.lane, sel.wheel);
    if (Number.isFinite(omega)) {
      const px = u.valToPos(omega, "x", true);
      c.globalAlpha = 1;
      const ink = theme().ink;
      c.strokeStyle = ink;
      c.lineWidth = 2 * devicePixelRatio;
      c.setLineDash([]);
      c.beginPath();
      c.moveTo(px, top);
      c.lineTo(px, top + h);
      c.stroke();
      c.fillStyle = ink;
      c.font = `${14 * devicePixelRatio}px system-ui, sans-serif`;
      c.fillText(`ω${sel.wheel} = ${omega.toFixed(2)} rad/s`, Math.min(px + 4, left + w - 120 * devicePixelRatio), top + 14 * devicePixelRatio);
    }
    c.restore();
  };
  const opts = {
    width,
    height,
    legend: { show: !ctx.birth }, // the break panel says in words what the lines are
    cursor: { drag: { x: false, y: false }, points: { show: false } },
    scales: { x: { time: false, auto: false, range: () => xr }, y: { auto: false, range: () => [0, 1.05] } },
    axes: [
      axis({ size: 38, label: "ω [rad/s]", labelSize: 18, values: (u, v) => v.map(fmtTick) }),
      axis({ size: 48, label: "μ", labelSize: 18 }),
    ],
    series: [
      { label: "ω" },
      { label: "Mt (growth)", stroke: "#b3261e", dash: [6, 4], width: 1.5, points: { show: false } },
      { label: "Mt1 (access)", stroke: "#0b5cad", dash: [2, 3], width: 1.5, points: { show: false } },
    ],
    hooks: { draw: [draw] },
  };
  const u = new uPlot(opts, [[0, 1], [0, 0], [0, 0]], chartEl);
  let dirty = true;

  function redraw() {
    if (!dirty) return false;
    dirty = false;
    const sel = ctx.membership();
    const rb = ctx.rules(sel.lane)?.[sel.wheel - 1];
    const cfg = ctx.laneConfig(sel.lane) || {};
    let lo = Infinity;
    let hi = -Infinity;
    if (rb) {
      for (let k = 0; k < rb.id.length; k++) {
        lo = Math.min(lo, rb.centre[k] - 2 * rb.width[k]);
        hi = Math.max(hi, rb.centre[k] + 2 * rb.width[k]);
      }
    }
    const b = ctx.birth?.();
    if (b) [lo, hi] = [Math.min(lo, b.access.lo), Math.max(hi, b.access.hi)];
    const om = ctx.input(sel.lane, sel.wheel);
    if (Number.isFinite(om)) {
      lo = Math.min(lo, om - 1);
      hi = Math.max(hi, om + 1);
    }
    if (!(hi > lo)) [lo, hi] = [-10, 10];
    // Widen smoothly, shrink only when far off, so the axis does not jitter every frame.
    if (lo < xr[0] || hi > xr[1] || hi - lo < 0.4 * (xr[1] - xr[0])) xr = [lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)];
    const mt = +cfg.Mt || NaN;
    const mt1 = +cfg.Mt1 || NaN;
    u.setData([[xr[0], xr[1]], [mt, mt], [mt1, mt1]], false);
    u.setScale("x", { min: xr[0], max: xr[1] });
    const n = rb ? rb.id.length : 0;
    ctx.onInfo?.(n ? `${n} rules, ${(ctx.access(sel.lane, sel.wheel) || []).length} firing` : "no rules yet (SMC lanes have no network)");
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
      // the scale first: setSize draws at once, and the draw hook reads ctx live (a birth shown since the last
      // redraw was drawn over the previous birth's range until the next frame)
      dirty = true;
      redraw();
      u.setSize(sizeOf(chartEl, legendPx));
    },
    destroy() {
      u.destroy();
      chartEl.remove();
    },
  };
}
