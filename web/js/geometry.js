// Bezier preview geometry and equal-axis ranges for the XY chart. Pure module: never touches `document`.
// The reference path Pd and its points (a plan's p_map and arc) come from the server as points (state.js
// `reference`, docs/protocol.md §5.2): no reference formula is evaluated in the page.

/** Quadratic Bezier of eq. (19) through p0, p_vir, p_ety: n points. */
export function bezierPoints(p0, pv, pe, n = 60) {
  const x = new Float64Array(n);
  const y = new Float64Array(n);
  for (let k = 0; k < n; k++) {
    const u = k / (n - 1);
    const a = (1 - u) * (1 - u);
    const b = 2 * (1 - u) * u;
    const c = u * u;
    x[k] = a * p0[0] + b * pv[0] + c * pe[0];
    y[k] = a * p0[1] + b * pv[1] + c * pe[1];
  }
  return { x, y };
}

/**
 * Equal-axis ranges: expand the extents [x0, x1] × [y0, y1] so that one metre has the same length on
 * both axes of a plot of pixel size w × h, with a margin fraction `pad`.
 */
export function equalRanges(x0, x1, y0, y1, w, h, pad = 0.06) {
  if (!(x1 >= x0) || !(y1 >= y0)) return { x: [-1, 1], y: [-1, 1] };
  let dx = Math.max(x1 - x0, 1e-6);
  let dy = Math.max(y1 - y0, 1e-6);
  dx *= 1 + 2 * pad;
  dy *= 1 + 2 * pad;
  const aspect = w / Math.max(h, 1);
  if (dx / dy < aspect) dx = dy * aspect;
  else dy = dx / aspect;
  const mx = (x0 + x1) / 2;
  const my = (y0 + y1) / 2;
  return { x: [mx - dx / 2, mx + dx / 2], y: [my - dy / 2, my + dy / 2] };
}

/** Extend extents {x0,x1,y0,y1} by the finite values of xs/ys. */
export function extend(ext, xs, ys) {
  const n = Math.min(xs.length, ys.length);
  for (let k = 0; k < n; k++) {
    const a = xs[k];
    const b = ys[k];
    if (!Number.isFinite(a) || !Number.isFinite(b)) continue;
    if (a < ext.x0) ext.x0 = a;
    if (a > ext.x1) ext.x1 = a;
    if (b < ext.y0) ext.y0 = b;
    if (b > ext.y1) ext.y1 = b;
  }
  return ext;
}
