// Path builders for mode-2 (x, y) uPlot series (the XY chart and the teach charts): a polyline broken at
// non-finite points, and markers.

/**
 * Polyline path builder through the series' (x, y) points, broken at NaN. With `merge` > 0, a point closer
 * than `merge` px (|dx| + |dy|) to the last drawn one is skipped, except the series' last point.
 */
export function polylinePath(merge = 0) {
  return (u, i) => {
    const [xs, ys] = u.data[i];
    const p = new Path2D();
    let pen = false;
    let lx = NaN;
    let ly = NaN;
    for (let k = 0; k < xs.length; k++) {
      if (!Number.isFinite(xs[k]) || !Number.isFinite(ys[k])) {
        pen = false;
        continue;
      }
      const px = u.valToPos(xs[k], "x", true);
      const py = u.valToPos(ys[k], "y", true);
      if (!pen) {
        p.moveTo(px, py);
        pen = true;
      } else if (merge <= 0 || Math.abs(px - lx) + Math.abs(py - ly) > merge || k === xs.length - 1) {
        p.lineTo(px, py);
      } else continue;
      lx = px;
      ly = py;
    }
    return { stroke: p, fill: null, clip: null, band: null, gaps: null, flags: 0 };
  };
}

/** Polyline through every point of the series, broken at NaN. */
export const polyline = polylinePath();

/** Discs (rings when `hollow`) of `radius` CSS px at the series' points. */
export function markers(radius, hollow = false) {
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
    return hollow ? { stroke: p, fill: null, flags: 0 } : { stroke: p, fill: p, flags: 0 };
  };
}

export const FACETS = [{ scale: "x", auto: true }, { scale: "y", auto: true }];
