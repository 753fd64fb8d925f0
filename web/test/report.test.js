import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { compareRows, metricsTable, windowText, reportRows } from "../js/teach/report.js";

const catalogue = JSON.parse(readFileSync(new URL("./fixtures/metrics.json", import.meta.url))); // the server's, by npm test's pretest

// Fig. 8 over t ≥ 3 s (figures of the shape the page measures): SMC 3.1 mm, SOFNN-SMC 61 µm
const lanes = [
  { name: "SMC", metrics: { rms_e_p: 3.1e-3, max_e_p: 5e-3, rms_e_theta: 2e-3, effort: 120 } },
  { name: "SOFNN-SMC", metrics: { rms_e_p: 6.1e-5, max_e_p: 1.5e-4, rms_e_theta: 1e-3, effort: 118 } },
];

test("the report's metrics table: a unit per row, a ratio column against the first lane", () => {
  const t = metricsTable(lanes, catalogue);
  assert.deepEqual(t.head, ["metric", "SMC", "SOFNN-SMC", "SOFNN-SMC / SMC"]);
  const rms = t.rows.find((r) => r[0].startsWith("RMS e_p"));
  assert.deepEqual(rms, ["RMS e_p [mm]", "3.1", "0.061", "1/51"]);
  assert.deepEqual(t.rows.find((r) => r[0].startsWith("RMS e_θ")), ["RMS e_θ [mrad]", "2", "1", "1/2"]);
  assert.deepEqual(t.rows.find((r) => r[0].startsWith("effort")), ["effort ∫Στ² [N²·m²·s]", "120", "118", "1/1.02"]);
  assert.equal(t.rows.length, 4, "rows without any number are left out");
  assert.ok(reportRows(catalogue).every((r) => !r.list));
});

test("compare rows read both sides in one unit, ratio live / saved", () => {
  const rows = compareRows(lanes, [{ name: "SMC", metrics: { rms_e_p: 6.2e-3, max_e_p: NaN } }], catalogue);
  assert.equal(rows.length, 1);
  assert.deepEqual(rows[0].unit, { label: "mm", factor: 1e-3 });
  assert.equal(rows[0].label, "RMS e_p");
  assert.equal(rows[0].ratio, 0.5);
  assert.equal(windowText(3, 25.132741), "t ∈ [3, 25.13] s");
});
