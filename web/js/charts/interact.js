// Zoom, pan, reset and a measuring cursor for the time charts (a uPlot plugin):
// - drag: zoom in x (a wide, flat drag) or in a box (a tall one); every time chart follows the x zoom;
// - shift+drag (or the middle button): pan;
// - double-click: back to the live window and autoscale (also the "reset zoom" button);
// - click two points: Δt and Δvalue between them, drawn on the chart (a third click starts again, Esc clears).
// The zoom lives in ctx.zoom (x, shared) and in the chart's own `view.y`; the range functions read them,
// so streaming data never undoes a zoom.

import { measureText } from "../chartview.js";

const CLICK_PX = 4;

// Esc clears the measurements shown, wherever the focus is (a click on a plot does not focus it), and does only
// that: presenter mode (view.js, a later listener) is left by the next Esc. Capture: before any other listener.
const measured = new Map(); // uPlot → its view, while it shows a measurement
document.addEventListener("keydown", (e) => {
  if (e.key !== "Escape" || !measured.size) return;
  e.preventDefault();
  for (const [u, view] of measured) {
    view.pts = [];
    u.redraw(false);
  }
  measured.clear();
}, true);

/**
 * @param {object} ctx chart context: zoom {x}, zoomChanged(), theme()
 * @param {{y:(number[]|null), pts:object[]}} view this chart's y zoom and measured points
 * @param {{name:string, unit:string}} what the quantity, for the measurement text
 */
export function interactPlugin(ctx, view, what) {
  let down = null; // {x, y, pan, scales}
  const dpr = () => devicePixelRatio || 1;

  function zoomTo(u, sel) {
    const { width: W, height: H } = u.over.getBoundingClientRect();
    if (sel.width < CLICK_PX && sel.height < CLICK_PX) return;
    const fullH = sel.height >= H - 1 && sel.top <= 1;
    const fullW = sel.width >= W - 1 && sel.left <= 1;
    if (!fullW && sel.width >= CLICK_PX) ctx.zoom.x = [u.posToVal(sel.left, "x"), u.posToVal(sel.left + sel.width, "x")];
    if (!fullH && sel.height >= CLICK_PX) view.y = [u.posToVal(sel.top + sel.height, "y"), u.posToVal(sel.top, "y")];
    u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
    ctx.zoomChanged();
  }

  function pan(u, e) {
    const dx = e.clientX - down.x;
    const dy = e.clientY - down.y;
    const [x0, x1] = down.xs;
    const kx = (x1 - x0) / u.over.clientWidth;
    ctx.zoom.x = [x0 - dx * kx, x1 - dx * kx];
    if (down.ys && dy) {
      const v0 = u.posToVal(0, "y");
      const v1 = u.posToVal(dy, "y");
      view.y = [down.ys[0] + (v0 - v1), down.ys[1] + (v0 - v1)];
    }
    ctx.zoomChanged();
  }

  function measure(u, e) {
    const idx = u.cursor.idx;
    if (idx === null || idx === undefined) return;
    const top = u.cursor.top;
    let best = null;
    for (let s = 1; s < u.series.length; s++) {
      const v = u.data[s]?.[idx];
      if (!u.series[s].show || !Number.isFinite(v)) continue;
      const d = Math.abs(u.valToPos(v, "y") - top);
      if (!best || d < best.d) best = { d, v, s };
    }
    if (!best) return;
    const p = { t: u.data[0][idx], v: best.v, s: best.s };
    view.pts = view.pts.length >= 2 ? [p] : [...view.pts, p];
    u.redraw(false);
    e.stopPropagation();
  }

  function draw(u) {
    u.root.dataset.xRange = `${u.scales.x.min},${u.scales.x.max}`; // read by the browser tests
    if (!view.pts.length) {
      u.root.dataset.measure = "";
      measured.delete(u);
      return;
    }
    const c = u.ctx;
    const th = ctx.theme();
    const r = dpr();
    c.save();
    c.strokeStyle = th.ink;
    c.fillStyle = th.ink;
    c.lineWidth = 1.5 * r;
    c.setLineDash([]);
    const xy = view.pts.map((p) => [u.valToPos(p.t, "x", true), u.valToPos(p.v, "y", true)]);
    for (const [x, y] of xy) {
      c.beginPath();
      c.arc(x, y, 6 * r, 0, 2 * Math.PI);
      c.stroke();
    }
    if (xy.length === 2) {
      c.setLineDash([4 * r, 3 * r]);
      c.beginPath();
      c.moveTo(xy[0][0], xy[0][1]);
      c.lineTo(xy[1][0], xy[0][1]);
      c.lineTo(xy[1][0], xy[1][1]);
      c.stroke();
      const text = measureText(view.pts[0], view.pts[1], what.name, what.unit);
      c.font = `600 ${14 * r}px system-ui, sans-serif`;
      const w = c.measureText(text).width;
      const { left, top, width } = u.bbox;
      const x = Math.max(left + 4 * r, Math.min((xy[0][0] + xy[1][0]) / 2 - w / 2, left + width - w - 4 * r));
      c.fillStyle = th.card;
      c.globalAlpha = 0.9;
      c.fillRect(x - 4 * r, top + 2 * r, w + 8 * r, 20 * r);
      c.globalAlpha = 1;
      c.fillStyle = th.ink;
      c.textBaseline = "top";
      c.fillText(text, x, top + 5 * r);
    }
    c.restore();
    u.root.dataset.measure = xy.length === 2 ? measureText(view.pts[0], view.pts[1], what.name, what.unit) : "";
    measured.set(u, view);
  }

  function init(u) {
    const over = u.over;
    // Capture on the root so a pan never starts uPlot's own drag selection.
    u.root.addEventListener(
      "mousedown",
      (e) => {
        if (e.target !== over) return;
        const isPan = e.shiftKey || e.button === 1;
        down = { x: e.clientX, y: e.clientY, pan: isPan, xs: [u.scales.x.min, u.scales.x.max], ys: [u.scales.y.min, u.scales.y.max] };
        if (!isPan) return;
        e.preventDefault();
        e.stopPropagation();
        const move = (ev) => pan(u, ev);
        const up = () => {
          document.removeEventListener("mousemove", move);
          document.removeEventListener("mouseup", up);
        };
        document.addEventListener("mousemove", move);
        document.addEventListener("mouseup", up);
      },
      true,
    );
    over.addEventListener("click", (e) => {
      if (!down || down.pan || Math.hypot(e.clientX - down.x, e.clientY - down.y) > CLICK_PX) return;
      measure(u, e);
    });
    over.addEventListener("dblclick", () => ctx.resetZoom());
  }

  return { hooks: { init: [init], setSelect: [(u) => zoomTo(u, u.select)], draw: [draw], destroy: [(u) => measured.delete(u)] } };
}
