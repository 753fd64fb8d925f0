// One canvas for the Tune view: a sweep's heatmap (diverged cells hatched, refused ones crossed, never
// coloured as numbers) with its colour bar, a 1-D sweep's line, a study's trials with the best-so-far line,
// or its Pareto front. `hit(x, y)` gives the row index under the pointer, so a hover reads it out and a
// click opens that point. Canvas text is 14 px.

import { bestSoFar, colourScale, extent } from "./model.js";
import { niceTicks } from "../teach/svg.js";

const FONT = 14;
const PAD = { l: 58, r: 14, t: 12, b: 40 };
const BAR = { gap: 10, w: 14, label: 62 }; // the heatmap's colour bar: gap, width, room for its tick labels
const MARK = { diverged: "#b3261e", invalid: "#5b6270", pending: "#eef0f3" };

function fmt(v) {
  if (!Number.isFinite(v)) return "–";
  const a = Math.abs(v);
  return a !== 0 && (a < 1e-2 || a >= 1e4) ? v.toExponential(1) : String(+v.toPrecision(3));
}

/** Powers of ten (and 2×, 5× when there are few) within [lo, hi], for a log colour bar. */
function logTicks(lo, hi) {
  const out = [];
  for (let e = Math.floor(Math.log10(lo)); e <= Math.ceil(Math.log10(hi)); e++) {
    for (const m of hi / lo < 100 ? [1, 2, 5] : [1]) {
      const v = m * 10 ** e;
      if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) out.push(v);
    }
  }
  return out;
}

/** @param {HTMLCanvasElement} canvas */
export function createTunePlot(canvas) {
  const ctx = canvas.getContext("2d");
  let hits = []; // [{x0, y0, x1, y1, index}] in CSS pixels
  let size = { w: 0, h: 0 };

  function frame(extra = 0) {
    const dpr = window.devicePixelRatio || 1;
    size = { w: canvas.clientWidth || 340, h: canvas.clientHeight || 260 };
    canvas.width = Math.round(size.w * dpr);
    canvas.height = Math.round(size.h * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, size.w, size.h);
    ctx.font = `${FONT}px system-ui, sans-serif`;
    ctx.fillStyle = "#16181d";
    hits = [];
    return { x0: PAD.l, y0: PAD.t, w: size.w - PAD.l - PAD.r - extra, h: size.h - PAD.t - PAD.b };
  }

  function labels(box, xName, yName, xr, yr) {
    ctx.fillStyle = "#5b6270";
    ctx.textAlign = "center";
    ctx.fillText(xName, box.x0 + box.w / 2, size.h - 4);
    if (xr) {
      ctx.fillText(fmt(xr[0]), box.x0, box.y0 + box.h + 16);
      ctx.fillText(fmt(xr[1]), box.x0 + box.w, box.y0 + box.h + 16);
    }
    ctx.save();
    ctx.translate(14, box.y0 + box.h / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.fillText(yName, 0, 0);
    ctx.restore();
    if (yr) {
      ctx.textAlign = "right";
      ctx.fillText(fmt(yr[1]), box.x0 - 4, box.y0 + 11);
      ctx.fillText(fmt(yr[0]), box.x0 - 4, box.y0 + box.h);
    }
  }

  /** The colour bar right of the heatmap: the scale's colours bottom (low) to top (high), ticks in `unit`. */
  function colourBar(box, range, scale, unit) {
    const x = box.x0 + box.w + BAR.gap;
    const f = (u) => (scale.log ? range[0] * (range[1] / range[0]) ** u : range[0] + u * (range[1] - range[0]));
    for (let k = 0; k < box.h; k++) {
      ctx.fillStyle = scale.colour(f(1 - (k + 0.5) / box.h));
      ctx.fillRect(x, box.y0 + k, BAR.w, 1.5);
    }
    ctx.strokeStyle = "#5b6270";
    ctx.strokeRect(x, box.y0, BAR.w, box.h);
    const lo = range[0] / unit.factor;
    const hi = range[1] / unit.factor;
    const ticks = scale.log ? logTicks(lo, hi) : niceTicks(lo, hi, 4);
    const at = (v) => (scale.log ? Math.log(v / lo) / Math.log(hi / lo) : (v - lo) / (hi - lo || 1));
    ctx.fillStyle = "#16181d";
    ctx.textAlign = "left";
    for (const t of ticks) {
      const y = box.y0 + box.h - at(t) * box.h;
      ctx.fillRect(x + BAR.w, y - 0.5, 4, 1);
      ctx.fillText(fmt(t), x + BAR.w + 6, y + 5);
    }
    if (unit.label) ctx.fillText(unit.label, x + BAR.w + 6, box.y0 + box.h + 16);
  }

  function heatmap(v) {
    const box = frame(BAR.gap + BAR.w + BAR.label);
    const g = v.grid;
    const range = extent(g.value);
    const scale = range ? colourScale(range[0], range[1]) : null;
    const cw = box.w / g.nx;
    const ch = box.h / g.ny;
    for (let i = 0; i < g.nx; i++) {
      for (let j = 0; j < g.ny; j++) {
        const k = i * g.ny + j;
        const x0 = box.x0 + i * cw;
        const y0 = box.y0 + (g.ny - 1 - j) * ch;
        const val = g.value[k];
        const failed = g.status[k] === "diverged" || g.status[k] === "invalid";
        ctx.fillStyle = Number.isFinite(val) && scale ? scale.colour(val) : failed ? "#fff" : MARK.pending;
        ctx.fillRect(x0, y0, cw + 0.5, ch + 0.5);
        if (failed) cross(x0, y0, cw, ch, MARK[g.status[k]]);
        hits.push({ x0, y0, x1: x0 + cw, y1: y0 + ch, index: k });
      }
    }
    labels(box, v.xName, v.yName, extent(g.x), extent(g.y));
    if (range) colourBar(box, range, scale, v.unit || { label: "", factor: 1 });
    return range ? { range, log: scale.log } : null;
  }

  function cross(x0, y0, w, h, colour) {
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(x0 + w * 0.2, y0 + h * 0.2);
    ctx.lineTo(x0 + w * 0.8, y0 + h * 0.8);
    ctx.moveTo(x0 + w * 0.8, y0 + h * 0.2);
    ctx.lineTo(x0 + w * 0.2, y0 + h * 0.8);
    ctx.stroke();
  }

  /** Points [{x, y, index, status?, highlight?, colour?}]: a line (sorted by x) or a scatter. */
  function points(v) {
    const box = frame();
    const xr = extent(v.points.map((p) => p.x));
    const yr = extent(v.points.map((p) => p.y));
    const logX = !!v.logX && xr && xr[0] > 0;
    const fx = (x) => (logX ? Math.log(x) : x);
    const sx = (x) => (xr && xr[1] > xr[0] ? box.x0 + ((fx(x) - fx(xr[0])) / (fx(xr[1]) - fx(xr[0]))) * box.w : box.x0 + box.w / 2);
    const sy = (y) => (yr && yr[1] > yr[0] ? box.y0 + box.h - ((y - yr[0]) / (yr[1] - yr[0])) * box.h : box.y0 + box.h / 2);
    ctx.strokeStyle = "#d5d9e0";
    ctx.strokeRect(box.x0, box.y0, box.w, box.h);
    const pts = [...v.points].sort((a, b) => a.x - b.x);
    if (v.best) {
      // the best so far: a step line through the running minimum
      ctx.strokeStyle = "#b3261e";
      ctx.lineWidth = 2;
      ctx.beginPath();
      bestSoFar(pts).forEach((p, k, all) => {
        if (k === 0) ctx.moveTo(sx(p.x), sy(p.y));
        else {
          ctx.lineTo(sx(p.x), sy(all[k - 1].y));
          ctx.lineTo(sx(p.x), sy(p.y));
        }
      });
      ctx.stroke();
      ctx.lineWidth = 1;
    }
    if (v.type === "line") {
      ctx.strokeStyle = "#0b5cad";
      ctx.beginPath();
      let on = false;
      for (const p of pts) {
        if (!Number.isFinite(p.y)) {
          on = false;
          continue;
        }
        on ? ctx.lineTo(sx(p.x), sy(p.y)) : ctx.moveTo(sx(p.x), sy(p.y));
        on = true;
      }
      ctx.stroke();
    }
    for (const p of pts) {
      const px = sx(p.x);
      if (!Number.isFinite(p.y)) {
        if (p.status === "diverged" || p.status === "invalid") cross(px - 5, box.y0 + box.h - 12, 10, 10, MARK[p.status]);
        hits.push({ x0: px - 5, y0: box.y0, x1: px + 5, y1: box.y0 + box.h, index: p.index });
        continue;
      }
      const py = sy(p.y);
      ctx.fillStyle = p.highlight ? "#b3261e" : p.colour || "#0b5cad";
      ctx.beginPath();
      ctx.arc(px, py, p.highlight ? 4.5 : 3, 0, 2 * Math.PI);
      ctx.fill();
      hits.push({ x0: px - 5, y0: py - 5, x1: px + 5, y1: py + 5, index: p.index });
    }
    labels(box, v.xName, v.yName, xr, yr);
    return null;
  }

  return {
    /** Draw a view; returns the heatmap's colour range ({range, log}) or null. */
    draw(view) {
      return view.type === "heatmap" ? heatmap(view) : points(view);
    },
    /** Row index under the CSS-pixel position (x, y) of the canvas, or null. */
    hit(x, y) {
      const h = hits.find((b) => x >= b.x0 && x <= b.x1 && y >= b.y0 && y <= b.y1);
      return h ? h.index : null;
    },
  };
}
