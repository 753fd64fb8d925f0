import { test } from "node:test";
import assert from "node:assert/strict";
import { fmtNum, fmtSci, fmtInput, parseNum, fmtTime, fmtMetric, toCSV, fmtRange } from "../js/format.js";

test("fmtNum is compact and handles non-finite values", () => {
  assert.equal(fmtNum(3), "3");
  assert.equal(fmtNum(0.123456), "0.1235");
  assert.equal(fmtNum(2e-4), "2e-4");
  assert.equal(fmtNum(NaN), "–");
  assert.equal(fmtNum(Infinity), "∞");
  assert.equal(fmtNum(-1.5), "−1.5");
});

test("fmtSci uses superscripts for decades", () => {
  assert.equal(fmtSci(2e-4), "2×10⁻⁴");
  assert.equal(fmtSci(1e-9), "10⁻⁹");
  assert.equal(fmtSci(20), "20");
});

test("inputs round-trip and parse tolerantly", () => {
  for (const v of [0, 3, 0.5, 2e-4, 1e-9, 12345678, -0.25]) assert.equal(parseNum(fmtInput(v)), v);
  assert.equal(parseNum("0,5"), 0.5);
  assert.equal(parseNum("\u22123"), -3);
  assert.equal(parseNum(" 1e-4 "), 1e-4);
  assert.ok(Number.isNaN(parseNum("abc")));
  assert.ok(Number.isNaN(parseNum("")));
  assert.ok(Number.isNaN(parseNum("1/0")));
});

test("fmtTime and fmtMetric", () => {
  assert.equal(fmtTime(1.234), "1.23 s");
  assert.equal(fmtTime(61.5), "1:01.5");
  assert.equal(fmtMetric(0.00123, "m"), "1.23 mm");
  assert.equal(fmtMetric(12, "N·m"), "12 N·m");
  assert.equal(fmtMetric(NaN, "m"), "–");
});

test("toCSV writes a header and blanks for missing values", () => {
  const csv = toCSV({ t: [0, 0.005], "L0.X": [0.1, NaN] });
  assert.equal(csv, "t,L0.X\n0,0.1\n0.005,\n");
});

test("fmtRange describes open and closed bounds", () => {
  assert.equal(fmtRange({ min: 0, max: 1, exclusiveMin: true, exclusiveMax: true }), "> 0 and < 1");
  assert.equal(fmtRange({ min: 0, max: 1000 }, "s⁻¹"), "≥ 0 and ≤ 1000 s⁻¹");
});

import { fmtAllowed } from "../js/format.js";
test("fmtAllowed covers every shape of docs/protocol.md §1", () => {
  assert.equal(fmtAllowed({ min: 0, max: 1000 }, "1/s"), "allowed: ≥ 0 and ≤ 1000 1/s");
  assert.equal(fmtAllowed({ min: 0, max: 1, exclusive: true }), "allowed: > 0 and < 1");
  assert.equal(fmtAllowed({ choices: ["A", "B"] }), "allowed: A, B");
  assert.equal(fmtAllowed({ less_than_field: "lanes[0].Mt" }), "must be less than lanes[0].Mt");
  assert.equal(fmtAllowed({ states: ["ready", "paused"] }), "allowed when: ready, paused");
  assert.equal(fmtAllowed({ max_bytes: 268435456 }), "at most 256 MB");
  assert.equal(fmtAllowed(null), "");
});
