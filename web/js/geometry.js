// Reference path and Bezier preview geometry for the XY chart. Pure module: never touches `document`.

/**
 * Reference Pd(t) of the harmonic family (omr_core/trajectories.py):
 * x = c_x + v_x t + a_x sin(w_x t + φ_x), y = c_y + a_y sin(w_y t + φ_y).
 * @returns {{x: Float64Array, y: Float64Array}}
 */
export function refPath(traj, t0, t1, n = 1500) {
  const x = new Float64Array(n);
  const y = new Float64Array(n);
  const g = (k) => +(traj?.[k] ?? 0);
  const [cx, vx, ax, wx, px, cy, ay, wy, py] = ["centre_x", "speed_x", "amp_x", "freq_x", "phase_x", "centre_y", "amp_y", "freq_y", "phase_y"].map(g);
  for (let k = 0; k < n; k++) {
    const t = t0 + ((t1 - t0) * k) / (n - 1);
    x[k] = cx + vx * t + ax * Math.sin(wx * t + px);
    y[k] = cy + ay * Math.sin(wy * t + py);
  }
  return { x, y };
}

/** One point Pd(t) of the same family, [x, y]. */
export function refPoint(traj, t) {
  const g = (k) => +(traj?.[k] ?? 0);
  return [g("centre_x") + g("speed_x") * t + g("amp_x") * Math.sin(g("freq_x") * t + g("phase_x")),
    g("centre_y") + g("amp_y") * Math.sin(g("freq_y") * t + g("phase_y"))];
}

/** Time span worth drawing: one period of a closed curve, else the horizon (capped). */
export function refSpan(traj, horizon, cap = 30) {
  const w = [traj?.freq_x, traj?.freq_y].map((v) => Math.abs(+v || 0)).filter((v) => v > 0);
  const H = Math.min(+horizon || cap, cap);
  if (Math.abs(+traj?.speed_x || 0) > 0 || !w.length) return H;
  const period = (2 * Math.PI) / Math.min(...w);
  return Math.min(H, period * 1.02 > H ? H : period * 1.02);
}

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
