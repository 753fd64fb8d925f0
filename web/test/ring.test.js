import { test } from "node:test";
import assert from "node:assert/strict";
import { createRing } from "../js/ring.js";

test("ring keeps samples in order until full", () => {
  const r = createRing(["t", "a"], 5);
  r.push({ t: [0, 1, 2], a: [10, 11, 12] });
  assert.equal(r.length, 3);
  assert.deepEqual([...r.view("t")], [0, 1, 2]);
  assert.deepEqual([...r.view("a")], [10, 11, 12]);
});

test("ring wraps and views stay contiguous and zero-copy", () => {
  const r = createRing(["t"], 4);
  for (let i = 0; i < 10; i++) r.push({ t: [i] });
  assert.equal(r.length, 4);
  assert.equal(r.total, 10);
  const v = r.view("t");
  assert.deepEqual([...v], [6, 7, 8, 9]);
  assert.ok(v instanceof Float64Array);
  assert.equal(r.last("t"), 9);
});

test("a batch larger than the capacity keeps its tail", () => {
  const r = createRing(["t", "x"], 3);
  r.push({ t: [0, 1, 2, 3, 4, 5, 6], x: [0, 10, 20, 30, 40, 50, 60] });
  assert.deepEqual([...r.view("t")], [4, 5, 6]);
  assert.deepEqual([...r.view("x")], [40, 50, 60]);
});

test("missing and null columns become NaN (a gap, not a shift)", () => {
  const r = createRing(["t", "x", "y"], 4);
  r.push({ t: [0, 1], x: [1, null] });
  const y = r.view("y");
  assert.ok(Number.isNaN(y[0]) && Number.isNaN(y[1]));
  assert.ok(Number.isNaN(r.view("x")[1]));
});

test("memory is bounded: the view never exceeds the capacity", () => {
  const r = createRing(["t"], 100);
  for (let i = 0; i < 1000; i++) r.push({ t: Float64Array.from({ length: 7 }, (_, k) => i * 7 + k) });
  assert.equal(r.view("t").length, 100);
  const t = r.view("t");
  for (let i = 1; i < t.length; i++) assert.equal(t[i] - t[i - 1], 1);
});

test("windowStart finds the first sample inside the time window", () => {
  const r = createRing(["t"], 8);
  r.push({ t: [0, 0.5, 1, 1.5, 2, 2.5] });
  assert.equal(r.windowStart(1.2), 3);
  assert.equal(r.windowStart(-1), 0);
  assert.equal(r.windowStart(9), 6);
});

test("truncateAfter drops samples after a seek back, even when wrapped", () => {
  const r = createRing(["t"], 4);
  r.push({ t: [0, 1, 2, 3, 4, 5] });
  assert.equal(r.truncateAfter(3.5), 2);
  assert.deepEqual([...r.view("t")], [2, 3]);
  r.push({ t: [3.6, 3.7] });
  assert.deepEqual([...r.view("t")], [2, 3, 3.6, 3.7]);
});

test("columns added later are allocated on demand", () => {
  const r = createRing(["t"], 3);
  r.push({ t: [0, 1] });
  assert.equal(r.view("z").length, 2);
  assert.ok(r.names.includes("z"));
  r.clear();
  assert.equal(r.length, 0);
});
