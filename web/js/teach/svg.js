// A chart as SVG: an element tree {tag, attrs, text?, children?} built from the chart's data and scales.
// Pure module: ui/report.js turns the tree into DOM nodes (createElementNS, textContent), never markup.

/** About n round tick values covering [lo, hi]. */
export function niceTicks(lo, hi, n = 5) {
  if (!(hi > lo) || !Number.isFinite(lo) || !Number.isFinite(hi)) return [];
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) ?? 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toPrecision(12));
  return out;
}

/** Polyline point lists, split at non-finite values. */
export function segments(xs, ys, X, Y) {
  const out = [];
  let cur = [];
  for (let k = 0; k < Math.min(xs.length, ys.length); k++) {
    const x = X(xs[k]);
    const y = Y(ys[k]);
    if (Number.isFinite(x) && Number.isFinite(y)) cur.push(`${x.toFixed(1)},${y.toFixed(1)}`);
    else if (cur.length) {
      out.push(cur.join(" "));
      cur = [];
    }
  }
  if (cur.length) out.push(cur.join(" "));
  return out;
}

/**
 * @param {{width:number, height:number, title?:string, x:{min:number,max:number,label?:string},
 *   y:{min:number,max:number,label?:string}, series:{label:string, stroke:string, width?:number,
 *   dash?:number[], xs:ArrayLike<number>, ys:ArrayLike<number>}[]}} spec
 */
export function chartSvg(spec) {
  const { width: W, height: H } = spec;
  const m = { l: 64, r: 12, t: spec.title ? 28 : 12, b: 40 };
  const pw = W - m.l - m.r;
  const ph = H - m.t - m.b;
  const X = (v) => m.l + ((v - spec.x.min) / (spec.x.max - spec.x.min)) * pw;
  const Y = (v) => m.t + ph - ((v - spec.y.min) / (spec.y.max - spec.y.min)) * ph;
  const txt = (x, y, text, anchor = "middle") => ({ tag: "text", attrs: { x, y, "text-anchor": anchor, "font-size": 14, fill: "#222" }, text: String(text) });
  const kids = [{ tag: "rect", attrs: { x: 0, y: 0, width: W, height: H, fill: "#ffffff" } },
    { tag: "rect", attrs: { x: m.l, y: m.t, width: pw, height: ph, fill: "none", stroke: "#888" } }];
  if (spec.title) kids.push(txt(W / 2, 18, spec.title));
  for (const v of niceTicks(spec.x.min, spec.x.max)) {
    kids.push({ tag: "line", attrs: { x1: X(v), x2: X(v), y1: m.t, y2: m.t + ph, stroke: "#e5e7eb" } }, txt(X(v), m.t + ph + 16, +v.toPrecision(4)));
  }
  for (const v of niceTicks(spec.y.min, spec.y.max)) {
    kids.push({ tag: "line", attrs: { x1: m.l, x2: m.l + pw, y1: Y(v), y2: Y(v), stroke: "#e5e7eb" } }, txt(m.l - 6, Y(v) + 5, +v.toPrecision(4), "end"));
  }
  if (spec.x.label) kids.push(txt(m.l + pw / 2, H - 6, spec.x.label));
  if (spec.y.label) kids.push({ ...txt(14, m.t + ph / 2, spec.y.label), attrs: { ...txt(0, 0, "").attrs, x: 14, y: m.t + ph / 2, transform: `rotate(-90 14 ${m.t + ph / 2})` } });
  const clip = { tag: "g", attrs: { "clip-path": "url(#plot)" }, children: [] };
  for (const s of spec.series) {
    const g = { tag: "g", attrs: { fill: "none", stroke: s.stroke, "stroke-width": s.width ?? 1.5, ...(s.dash?.length ? { "stroke-dasharray": s.dash.join(" ") } : {}) }, children: [] };
    g.children.push({ tag: "title", attrs: {}, text: s.label });
    for (const p of segments(s.xs, s.ys, X, Y)) g.children.push({ tag: "polyline", attrs: { points: p } });
    clip.children.push(g);
  }
  const defs = { tag: "defs", attrs: {}, children: [{ tag: "clipPath", attrs: { id: "plot" }, children: [{ tag: "rect", attrs: { x: m.l, y: m.t, width: pw, height: ph } }] }] };
  return { tag: "svg", attrs: { xmlns: "http://www.w3.org/2000/svg", width: W, height: H, viewBox: `0 0 ${W} ${H}` }, children: [defs, ...kids, clip] };
}
