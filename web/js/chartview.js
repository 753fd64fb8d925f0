// The arithmetic behind the time charts' view: y ranges that can leave the start transient out, padded
// ranges on a linear or a symmetric-log (asinh) axis, masking a diverged lane where it was down, and the
// text of the measuring cursor. Pure module: never touches `document`.

import { fmtCompact } from "./metricrows.js";

/** The linear threshold of the symmetric-log error axis: below it the axis is linear [m or rad]. */
export const LOG_LINTHRESH = 1e-6;

/**
 * Min and max of the shown series over the samples with t ≥ tFrom (all samples when none is that late).
 * @param {ArrayLike<number>[]} data uPlot data: [t, y1, y2, …]
 * @param {boolean[]} shown per series (index 0 is t)
 * @returns {[number, number] | null}
 */
export function extentFrom(data, shown, tFrom = -Infinity) {
  const t = data[0];
  if (!t || !t.length) return null;
  let i0 = 0;
  if (Number.isFinite(tFrom) && t[t.length - 1] >= tFrom) while (i0 < t.length && !(t[i0] >= tFrom)) i0++;
  let lo = Infinity;
  let hi = -Infinity;
  for (let s = 1; s < data.length; s++) {
    if (!shown[s]) continue;
    const d = data[s];
    for (let i = i0; i < d.length; i++) {
      const v = d[i];
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
  }
  return lo <= hi ? [lo, hi] : null;
}

/** A padded range that never collapses to zero height; on a symmetric-log axis the padding is in asinh. */
export function paddedRange(lo, hi, log = false, lt = LOG_LINTHRESH) {
  if (!Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
  if (log) {
    const a = Math.asinh(lo / lt);
    const b = Math.asinh(hi / lt);
    const pad = Math.max((b - a) * 0.06, 0.5);
    return [lt * Math.sinh(a - pad), lt * Math.sinh(b + pad)];
  }
  if (lo === hi) {
    const d = Math.abs(lo) * 0.1 || 1e-6;
    return [lo - d, hi + d];
  }
  const pad = (hi - lo) * 0.06;
  return [lo - pad, hi + pad];
}

/**
 * The spans of a lane's samples that repeat a diverged state: each time it was down ([diverged at, restarted
 * at], from the server) and, while it is diverged, (diverged at, ∞).
 * @param {{status?:string, diverged_at?:number|null, down?:number[][]}} lane
 * @returns {number[][]}
 */
export function downSpans(lane) {
  const spans = [...(lane?.down || [])];
  if (lane?.status === "diverged" && Number.isFinite(lane.diverged_at)) spans.push([lane.diverged_at, Infinity]);
  return spans;
}

/** Whether time t is inside one of the spans (a, b), ends excluded: a is the last sane sample, b a fresh one. */
export function isDown(t, spans) {
  for (const [a, b] of spans) if (t > a && t < b) return true;
  return false;
}

/**
 * A copy of a lane's column with NaN where it was down (downSpans), so its line stops at a divergence
 * instead of running on flat, and starts again at a restart. Returns the column itself when it never was.
 */
export function maskDown(t, col, spans, scratch) {
  if (!spans.length) return col;
  const n = col.length;
  const out = scratch && scratch.length >= n ? scratch.subarray(0, n) : new Float64Array(n);
  for (let i = 0; i < n; i++) out[i] = isDown(t[i], spans) ? NaN : col[i];
  return out;
}

/** "Δt = 1.25 s · Δe_x = −3.1e−5 m" between two measured points {t, v}. */
export function measureText(a, b, name, unit) {
  const u = unit ? ` ${unit}` : "";
  return `Δt = ${fmtCompact(b.t - a.t, 4)} s · Δ${name} = ${fmtCompact(b.v - a.v)}${u}`;
}

const MIN_TICK_PX = 18; // [CSS px] the least gap between two labelled y ticks: a label's height

/** uPlot axis filter: ticks closer than MIN_TICK_PX to the last one kept are left out (symmetric-log splits
 *  bunch up around the linear band, where their labels piled on each other). */
export function spreadTicks(u, splits, axisIdx) {
  let last = -Infinity;
  return splits.map((v) => {
    const p = u.valToPos(v, u.axes[axisIdx].scale ?? "y");
    if (Math.abs(p - last) < MIN_TICK_PX) return null;
    last = p;
    return v;
  });
}

/** Where marker labels go: each on the first of ROWS rows with room for it, else none (the line still shows). */
export const ROWS = 3;
export function labelRow(rows, x, w, gap) {
  let r = rows.findIndex((right) => right + gap <= x);
  if (r < 0 && rows.length < ROWS) r = rows.push(-Infinity) - 1;
  if (r >= 0) rows[r] = x + w;
  return r;
}
