import { test } from "node:test";
import assert from "node:assert/strict";
import { refPath, refSpan, bezierPoints, equalRanges, extend } from "../js/geometry.js";

const eq28 = { centre_x: 0, speed_x: 0, amp_x: 0.1, freq_x: 0.5, phase_x: 0, centre_y: 0, amp_y: 0.2, freq_y: 1, phase_y: 0 };

test("eq. (28): the reference starts at the origin and stays within the amplitudes", () => {
  const { x, y } = refPath(eq28, 0, 4 * Math.PI, 500);
  assert.equal(x[0], 0);
  assert.equal(y[0], 0);
  assert.ok(Math.max(...x) <= 0.1 + 1e-12 && Math.max(...y) <= 0.2 + 1e-12);
});

test("refSpan: one period for closed curves, the horizon for a line", () => {
  assert.ok(Math.abs(refSpan(eq28, 8 * Math.PI) - 4 * Math.PI * 1.02) < 1e-9);
  assert.equal(refSpan({ speed_x: 1, amp_y: 0.25, freq_y: 1 }, 10), 10);
});

test("eq. (19): the Bezier starts at P0 and ends at Pety", () => {
  const { x, y } = bezierPoints([0, 0], [1, 1], [2, 0], 11);
  assert.deepEqual([x[0], y[0]], [0, 0]);
  assert.deepEqual([x[10], y[10]], [2, 0]);
  assert.ok(Math.abs(y[5] - 0.5) < 1e-12);
});

test("equalRanges keeps one metre the same length on both axes", () => {
  const r = equalRanges(-0.1, 0.1, -0.2, 0.2, 400, 200);
  const sx = 400 / (r.x[1] - r.x[0]);
  const sy = 200 / (r.y[1] - r.y[0]);
  assert.ok(Math.abs(sx - sy) < 1e-9);
  assert.ok(r.x[0] <= -0.1 && r.y[1] >= 0.2);
});

test("extend skips non-finite points", () => {
  const e = extend({ x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity }, [1, NaN, 3], [2, 5, NaN]);
  assert.deepEqual(e, { x0: 1, x1: 1, y0: 2, y1: 2 });
});

