// Path builders for mode-2 (x, y) uPlot series of the teach charts: a polyline broken at non-finite
// points, and markers.

/** Polyline through the series' (x, y) points, broken at NaN. */
export function polyline(u, i) {
  const [xs, ys] = u.data[i];
  const p = new Path2D();
  let pen = false;
  for (let k = 0; k < xs.length; k++) {
    if (!Number.isFinite(xs[k]) || !Number.isFinite(ys[k])) {
      pen = false;
      continue;
    }
    const px = u.valToPos(xs[k], "x", true);
    const py = u.valToPos(ys[k], "y", true);
    if (pen) p.lineTo(px, py);
    else p.moveTo(px, py);
    pen = true;
  }
  return { stroke: p, fill: null, clip: null, band: null, gaps: null, flags: 0 };
}

/** Discs of `radius` CSS px at the series' points. */
export function markers(radius) {
  return (u, i) => {
    const [xs, ys] = u.data[i];
    const p = new Path2D();
    const r = radius * devicePixelRatio;
    for (let k = 0; k < xs.length; k++) {
      if (!Number.isFinite(xs[k]) || !Number.isFinite(ys[k])) continue;
      const px = u.valToPos(xs[k], "x", true);
      const py = u.valToPos(ys[k], "y", true);
      p.moveTo(px + r, py);
      p.arc(px, py, r, 0, 2 * Math.PI);
    }
    return { stroke: p, fill: p, flags: 0 };
  };
}

export const FACETS = [{ scale: "x", auto: true }, { scale: "y", auto: true }];
