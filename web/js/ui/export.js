// Export any chart: PNG from its canvas, SVG built from its data and scales (teach/svg.js), DOM-built.

import { chartsIn } from "./uplot-tracked.js";
import { chartSvg } from "../teach/svg.js";
import { saveBlob } from "./dom.js";

const SVGNS = "http://www.w3.org/2000/svg";
const colour = (u, i, v) => (typeof v === "function" ? v(u, i) : v);

/** The drawn charts inside `el` (hidden or zero-sized ones left out). */
export function drawnCharts(el) {
  return chartsIn(el).filter((u) => u.root.isConnected && u.ctx.canvas.width > 0 && u.root.offsetParent !== null);
}

/** One canvas of the charts of `el`, stacked under a title line (for PNG). */
export function chartsCanvas(el, title) {
  const list = drawnCharts(el);
  if (!list.length) return null;
  const cans = list.map((u) => u.ctx.canvas);
  const head = Math.round(28 * devicePixelRatio);
  const c = document.createElement("canvas");
  c.width = Math.max(...cans.map((x) => x.width));
  c.height = head + cans.reduce((a, x) => a + x.height, 0);
  const g = c.getContext("2d");
  g.fillStyle = "#ffffff";
  g.fillRect(0, 0, c.width, c.height);
  g.fillStyle = "#16181d";
  g.font = `${16 * devicePixelRatio}px system-ui, sans-serif`;
  g.fillText(title, 8 * devicePixelRatio, 20 * devicePixelRatio);
  let y = head;
  for (const x of cans) {
    g.drawImage(x, 0, y);
    y += x.height;
  }
  return c;
}

/** The SVG tree spec of one uPlot chart (log y scales drawn as log10 of the values). */
function specOf(u, title) {
  const logY = u.scales.y?.distr === 3;
  const f = (v) => (logY ? (v > 0 ? Math.log10(v) : NaN) : v);
  const series = [];
  u.series.forEach((s, i) => {
    if (i === 0 || s.show === false || !u.data[i]) return;
    const [xs, ys] = u.mode === 2 ? u.data[i] : [u.data[0], u.data[i]];
    series.push({ label: s.label ?? "", stroke: String(colour(u, i, s.stroke) || "#000"), width: s.width, dash: s.dash, xs, ys: Array.from(ys ?? [], f) });
  });
  const yl = u.axes[1]?.label || "";
  return { width: Math.round(u.width), height: Math.round(u.height), title, series,
    x: { min: u.scales.x.min, max: u.scales.x.max, label: u.axes[0]?.label || (u.mode === 2 ? "" : "t [s]") },
    y: { min: f(u.scales.y.min), max: f(u.scales.y.max), label: logY ? `log10 ${yl}` : yl } };
}

/**
 * One uPlot chart drawn anew as SVG at `size` (not a copy of its screen canvas): a time chart over [t0, its
 * last sample] with the y range fitted to the data there, an XY chart over its current scales.
 * @param {object} u the uPlot chart
 * @param {string} title
 * @param {{width:number, height:number}} size
 * @param {number} t0 start of the shown time [s]
 * @param {string} id unique within the document (its clip path's id)
 */
export function redrawnSvg(u, title, size, t0, id) {
  const spec = { ...specOf(u, title), ...size };
  if (u.mode !== 2) {
    const xs = u.data[0];
    let x0 = Infinity;
    let x1 = -Infinity;
    for (const x of xs) if (Number.isFinite(x) && x >= t0) (x0 = Math.min(x0, x)), (x1 = Math.max(x1, x));
    if (x1 > x0) {
      let lo = Infinity;
      let hi = -Infinity;
      for (const srs of spec.series) {
        for (let k = 0; k < xs.length; k++) {
          const y = srs.ys[k];
          if (xs[k] >= x0 && xs[k] <= x1 && Number.isFinite(y)) (lo = Math.min(lo, y)), (hi = Math.max(hi, y));
        }
      }
      const pad = hi > lo ? 0.05 * (hi - lo) : Math.abs(hi) * 0.05 || 1;
      spec.x = { ...spec.x, min: x0, max: x1 };
      if (hi >= lo) spec.y = { ...spec.y, min: lo - pad, max: hi + pad };
    }
  }
  const e = toDom(chartSvg(spec));
  for (const n of e.querySelectorAll("clipPath")) n.setAttribute("id", id);
  for (const n of e.querySelectorAll("[clip-path]")) n.setAttribute("clip-path", `url(#${id})`);
  return { svg: e, series: spec.series.map((srs) => ({ label: srs.label, stroke: srs.stroke })) };
}

/** DOM nodes (SVG namespace) of an element tree {tag, attrs, text?, children?}: text through textContent. */
export function toDom(node) {
  const e = document.createElementNS(SVGNS, node.tag);
  for (const [k, v] of Object.entries(node.attrs || {})) if (k !== "xmlns") e.setAttribute(k, String(v));
  if (node.text !== undefined) e.textContent = node.text;
  for (const c of node.children || []) e.append(toDom(c));
  return e;
}

/** An SVG document (text) of the charts of `el`, stacked. */
export function chartsSvg(el, title) {
  const list = drawnCharts(el);
  if (!list.length) return null;
  const root = document.createElementNS(SVGNS, "svg");
  let y = 0;
  let w = 0;
  list.forEach((u, k) => {
    const tree = chartSvg(specOf(u, k === 0 ? title : ""));
    tree.attrs.id = `chart${k}`;
    const e = toDom(tree);
    for (const n of e.querySelectorAll("clipPath")) n.setAttribute("id", `plot${k}`);
    for (const n of e.querySelectorAll("[clip-path]")) n.setAttribute("clip-path", `url(#plot${k})`);
    e.setAttribute("y", String(y));
    y += tree.attrs.height;
    w = Math.max(w, tree.attrs.width);
    root.append(e);
  });
  root.setAttribute("width", String(w));
  root.setAttribute("height", String(y));
  root.setAttribute("viewBox", `0 0 ${w} ${y}`);
  return new XMLSerializer().serializeToString(root);
}

/** Buttons "PNG" and "SVG" in a card's header, exporting the charts of `area()` under `name()`. */
export function addExportButtons(head, area, name) {
  const mk = (text, title, fn) => {
    const b = document.createElement("button");
    b.className = "small teach-export";
    b.textContent = text;
    b.title = title;
    b.onclick = fn;
    return b;
  };
  const file = () => `${name().replace(/[^\w-]+/g, "_")}`;
  head.append(
    mk("PNG", "Export the chart(s) shown here as PNG", () => {
      chartsCanvas(area(), name())?.toBlob((b) => saveBlob(b, `${file()}.png`), "image/png");
    }),
    mk("SVG", "Export the chart(s) shown here as SVG (built from the data)", () => {
      const text = chartsSvg(area(), name());
      if (text) saveBlob(new Blob([text], { type: "image/svg+xml" }), `${file()}.svg`);
    }),
  );
}
