import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync, readdirSync } from "node:fs";
import * as geometry from "../js/geometry.js";
import { bezierPoints, equalRanges, extend } from "../js/geometry.js";

test("the page evaluates no reference formula: Pd comes from the server as points", () => {
  for (const name of ["refPath", "refPoint", "refSpan"]) assert.equal(geometry[name], undefined, name);
  const dir = new URL("../js/", import.meta.url);
  const files = readdirSync(dir, { recursive: true }).filter((f) => f.endsWith(".js"));
  for (const f of files) {
    const src = readFileSync(new URL(f, dir), "utf8");
    assert.ok(!/freq_x|amp_x|centre_x/.test(src), `${f} reads the trajectory's parameters`);
  }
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

