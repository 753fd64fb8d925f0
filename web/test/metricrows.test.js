import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { fmtCompact, rowUnit, fmtIn, fmtRatio, fmtList, modeWindow, metricRows } from "../js/metricrows.js";

const catalogue = JSON.parse(readFileSync(new URL("./fixtures/metrics.json", import.meta.url)));

test("compact numbers: 3 significant digits, exponent beyond [1e-3, 1e4), unicode minus", () => {
  assert.equal(fmtCompact(0.24701), "0.247");
  assert.equal(fmtCompact(144.1), "144");
  assert.equal(fmtCompact(1.26e11), "1.26e11");
  assert.equal(fmtCompact(-4.2e-5), "−4.2e−5");
  assert.equal(fmtCompact(0), "0");
  assert.equal(fmtCompact(NaN), "–");
  assert.ok(fmtCompact(123456789.123).length <= 8);
});

test("one unit per row: the largest value of the row is ≥ 1 in it", () => {
  const u = rowUnit([0.144, 0.000247], "m");
  assert.equal(u.label, "mm");
  assert.equal(fmtIn(0.144, u), "144");
  assert.equal(fmtIn(0.000247, u), "0.247");
  assert.equal(rowUnit([3.9e-3, 8e-5], "m").label, "mm");
  assert.equal(rowUnit([4e-7, 1e-7], "m").label, "µm");
  assert.equal(rowUnit([1.5, 0.01], "m").label, "m");
  assert.equal(rowUnit([NaN, NaN], "rad").label, "rad");
  assert.deepEqual(rowUnit([5940, 6170], "N²·m²·s"), { label: "N²·m²·s", factor: 1 });
});

test("ratios read as n-fold: larger 'k×', smaller '1/k'", () => {
  assert.equal(fmtRatio(0.0777, 3.94), "1/51");
  assert.equal(fmtRatio(3.94, 0.0777), "51×");
  assert.equal(fmtRatio(6170, 5940), "1.04×");
  assert.equal(fmtRatio(0.25, 144), "1/576");
  assert.equal(fmtRatio(1.002, 1), "1×");
  assert.equal(fmtRatio(1, 0), "–");
  assert.equal(fmtRatio(NaN, 1), "–");
  assert.equal(fmtRatio(1, 1000), "1/1000");
});

test("counts are integers; windows of each mode", () => {
  assert.equal(fmtList([2, 5.0, 2, 5]), "2 5 2 5");
  assert.equal(fmtList(undefined), "–");
  assert.deepEqual(modeWindow("transient", 10, { transient: 3 }), { tMin: 3 });
  assert.deepEqual(modeWindow("half", 10), { tMin: 5 });
  assert.deepEqual(modeWindow("window", 12, { window: 10 }), { tMin: 2 });
  assert.deepEqual(modeWindow("run", 12), { tMin: 0 });
  // the Pd rows say what they measure
  const rows = metricRows(catalogue);
  const pd = rows.filter((r) => r.pd);
  assert.ok(pd.length === 2 && pd.every((r) => r.label.endsWith("to Pd")));
});

test("the table's rows are the catalogue's page entries, in their order, headline first", () => {
  const rows = metricRows(catalogue);
  const shown = catalogue.filter((m) => m.page !== null).sort((a, b) => a.page - b.page);
  assert.deepEqual(rows.map((r) => r.key), shown.map((m) => m.name));
  assert.equal(rows[0].key, "rms_e_p");
  assert.deepEqual(rows.filter((r) => r.list).map((r) => r.key), ["rules", "firing_peak"]);
  assert.ok(rows.every((r) => typeof r.unit === "string" && r.label && r.note));
});
