import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { fmtApart, fmtNum, fmtSci, fmtInput, parseNum, fmtTime, fmtMetric, toCSV, fmtRange } from "../js/format.js";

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
  assert.equal(fmtRange({ min: 0, max: 1, exclusive_min: true, exclusive_max: true }), "> 0 and < 1");
  assert.equal(fmtRange({ min: 0, max: 1000 }, "s⁻¹"), "≥ 0 and ≤ 1000 s⁻¹");
});

import { fmtAllowed } from "../js/format.js";
test("fmtAllowed renders every bound kind of omr_core.errors.Allowed", () => {
  const b = (min, max, exclusive_min, exclusive_max) => ({ min, max, exclusive_min, exclusive_max });
  assert.equal(fmtAllowed(b(0, 1000, false, false), "1/s"), "allowed: ≥ 0 and ≤ 1000 1/s");
  assert.equal(fmtAllowed(b(0, 1, true, true)), "allowed: > 0 and < 1");
  assert.equal(fmtAllowed(b(0, 1, true, false)), "allowed: > 0 and ≤ 1");
  assert.equal(fmtAllowed(b(0, 1, false, true)), "allowed: ≥ 0 and < 1");
  assert.equal(fmtAllowed({ min: 1, exclusive_min: false }), "allowed: ≥ 1");
  assert.equal(fmtAllowed({ min: 1, exclusive_min: true }), "allowed: > 1");
  assert.equal(fmtAllowed({ max: 10000, exclusive_max: false }), "allowed: ≤ 10000");
  assert.equal(fmtAllowed({ max: 5, exclusive_max: true }), "allowed: < 5");
  assert.equal(fmtAllowed({ min: null, max: 3 }), "allowed: ≤ 3");
});

test("the documented Mt1 error of docs/protocol.md §1 renders as an open interval", () => {
  const doc = readFileSync(new URL("../../docs/protocol.md", import.meta.url), "utf8");
  const line = doc.split("\n").find((l) => l.includes('"allowed"') && l.includes('"(0, 0.5)"'));
  const allowed = JSON.parse(line.slice(line.indexOf("{")).replace(/}}$/, "}"));
  assert.equal(fmtAllowed(allowed), "allowed: > 0 and < 0.5");
});

test("fmtAllowed renders the other kinds", () => {
  assert.equal(fmtAllowed({ choices: ["A", "B"] }), "allowed: A, B");
  assert.equal(fmtAllowed({ choices: [true, false], text: "true or false" }), "allowed: true, false");
  assert.equal(fmtAllowed({ states: ["ready", "paused"] }), "allowed when: ready, paused");
  assert.equal(fmtAllowed({ max_bytes: 268435456 }), "at most 256 MB");
  assert.equal(fmtAllowed({ max_depth: 32 }), "at most 32 levels of nesting");
  assert.equal(fmtAllowed({ max_steps: 2e9 }), "at most 2e9 steps");
  assert.equal(fmtAllowed({ versions: [1] }), "supported versions: 1");
  assert.equal(fmtAllowed({ text: "1 to 40 characters" }), "allowed: 1 to 40 characters");
  assert.equal(fmtAllowed({}), "");
  assert.equal(fmtAllowed(null), "");
});

test("fmtApart writes two different numbers apart, with the fewest digits it takes", () => {
  assert.deepEqual(fmtApart(0.49996, 0.5), ["0.49996", "0.5"]); // fmtNum alone: "0.5" and "0.5"
  assert.deepEqual(fmtApart(0.3, 0.5), ["0.3", "0.5"]);
  assert.deepEqual(fmtApart(0.5, 0.5), ["0.5", "0.5"]);
  const [a, b] = fmtApart(0.5 - 1e-12, 0.5);
  assert.notEqual(a, b);
  assert.ok(Number(a) < Number(b), `${a} < ${b}`);
});
