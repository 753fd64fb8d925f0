import { test } from "node:test";
import assert from "node:assert/strict";
import { extentFrom, paddedRange, maskDown, downSpans, measureText, LOG_LINTHRESH } from "../js/chartview.js";
import { createRing } from "../js/ring.js";
import { laneColumns } from "../js/state.js";
import { windowMetrics } from "../js/winmetrics.js";
import { readFileSync } from "node:fs";

const catalogue = JSON.parse(readFileSync(new URL("./fixtures/metrics.json", import.meta.url)));

test("autoscale can leave the start transient out", () => {
  const t = [0, 1, 2, 3, 4];
  const a = [0.2, 0.05, 1e-4, -2e-4, 1e-4];
  const b = [NaN, 0.1, 3e-4, 1e-4, -1e-4];
  assert.deepEqual(extentFrom([t, a, b], [true, true, true]), [-2e-4, 0.2]);
  assert.deepEqual(extentFrom([t, a, b], [true, true, true], 2), [-2e-4, 3e-4]);
  assert.deepEqual(extentFrom([t, a, b], [true, true, false], 2), [-2e-4, 1e-4]);
  assert.deepEqual(extentFrom([t, a], [true, true], 10), [-2e-4, 0.2]); // nothing that late: everything
  assert.equal(extentFrom([[], []], [true, true]), null);
});

test("padded ranges never collapse; symmetric-log ranges pad in asinh and keep their sign", () => {
  const [lo, hi] = paddedRange(1, 1);
  assert.ok(lo < 1 && hi > 1);
  const [a, b] = paddedRange(-0.2, 4e-5, true);
  assert.ok(a < -0.2 && b > 4e-5);
  assert.ok(Math.asinh(b / LOG_LINTHRESH) - Math.asinh(4e-5 / LOG_LINTHRESH) >= 0.5 - 1e-9);
  assert.deepEqual(paddedRange(NaN, 1), [-1, 1]);
});

test("a diverged lane's line stops at its divergence", () => {
  const t = Float64Array.of(0, 1, 2, 3);
  const v = Float64Array.of(5, 6, 7, 7);
  assert.equal(maskDown(t, v, []), v);
  assert.deepEqual([...maskDown(t, v, [[1.5, Infinity]])], [5, 6, NaN, NaN]);
});

test("measurement text names Δt and Δvalue with the unit", () => {
  assert.equal(measureText({ t: 1, v: 0.002 }, { t: 3.5, v: -0.001 }, "e_x", "m"), "Δt = 2.5 s · Δe_x = −0.003 m");
});

test("window metrics: error to Pd beside the error to P_ref, and a window ending at a divergence", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const n = 101;
  const t = Array.from({ length: n }, (_, k) => k * 0.01);
  const c = (v) => Array(n).fill(v);
  // the lane tracks its re-plan exactly (e = 0) while sitting 0.3 m beside Pd(t)
  ring.push({ t, "L0.e_x": c(0), "L0.e_y": c(0), "L0.e_theta": c(0), "L0.X": c(1), "L0.Y": c(0), "L0.Xd": c(1), "L0.Yd": c(0.3) });
  const m = windowMetrics(catalogue, ring, 0, 0);
  assert.equal(m.rms_e_p, 0);
  assert.ok(Math.abs(m.rms_e_pd - 0.3) < 1e-12 && Math.abs(m.max_e_pd - 0.3) < 1e-12);
  const cut = windowMetrics(catalogue, ring, 0, 0, 0.5);
  assert.ok(Math.abs(cut.t1 - 0.5) < 1e-12);
});

test("a restarted lane's line stops where it diverged and starts again where it restarted", () => {
  const t = [0, 1, 2, 3, 4, 5];
  const v = [1, 2, 3, 3, 3, 7];
  const spans = downSpans({ status: "running", diverged_at: null, down: [[1, 4]] });
  assert.deepEqual(spans, [[1, 4]]);
  assert.deepEqual([...maskDown(t, v, spans)], [1, 2, NaN, NaN, 3, 7]);
  assert.deepEqual(downSpans({ status: "diverged", diverged_at: 4.5, down: [[1, 4]] }), [[1, 4], [4.5, Infinity]]);
  assert.deepEqual(downSpans({ status: "running" }), []);
});

test("marker labels take the first row with room, up to three rows, else none", async () => {
  const { labelRow, ROWS } = await import("../js/chartview.js");
  const rows = [];
  assert.equal(labelRow(rows, 0, 50, 6), 0);
  assert.equal(labelRow(rows, 20, 50, 6), 1); // overlaps the first: the next row
  assert.equal(labelRow(rows, 30, 50, 6), 2);
  assert.equal(labelRow(rows, 40, 50, 6), -1); // no room on any of the ROWS rows: no label
  assert.equal(rows.length, ROWS);
  assert.equal(labelRow(rows, 56, 10, 6), 0); // past the first label and its gap: row 0 again
});

test("symmetric-log ticks closer than a label's height are left unlabelled", async () => {
  const { spreadTicks } = await import("../js/chartview.js");
  const pos = { 1e-3: 10, 1e-4: 20, 1e-6: 50, 0: 60, [-1e-6]: 70, [-1e-3]: 110 };
  const u = { axes: [{}, { scale: "y" }], valToPos: (v) => pos[v] };
  assert.deepEqual(spreadTicks(u, [1e-3, 1e-4, 1e-6, 0, -1e-6, -1e-3], 1), [1e-3, null, 1e-6, null, -1e-6, -1e-3]); // 70 is 20 px past the last kept, 50
});
