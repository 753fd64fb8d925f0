// The page's window metrics follow the server's catalogue: fixtures/metrics.json is omr_core.metrics.CATALOGUE,
// written by `npm test`'s pretest step (scripts/web_fixtures.py), so these tests follow the code.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { createRing } from "../js/ring.js";
import { laneColumns } from "../js/state.js";
import { windowMetrics, evaluated, refreshGap, REFRESH_MS, COST_SHARE } from "../js/winmetrics.js";

const catalogue = JSON.parse(readFileSync(new URL("./fixtures/metrics.json", import.meta.url)));

test("window metrics of constant errors: RMS = |e|, IAE = |e|·T, max = |e|", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const n = 201;
  const t = Array.from({ length: n }, (_, k) => k * 0.005);
  const c = (v) => Array(n).fill(v);
  ring.push({ t, "L0.e_x": c(0.003), "L0.e_y": c(0.004), "L0.e_theta": c(0.01), "L0.tau1": c(2), "L0.FR1": c(3), "L0.R1": c(5) });
  const m = windowMetrics(catalogue, ring, 0, 0.5);
  assert.ok(Math.abs(m.rms_e_p - 0.005) < 1e-12);
  assert.ok(Math.abs(m.rms_e_x - 0.003) < 1e-12);
  assert.ok(Math.abs(m.max_e_p - 0.005) < 1e-12);
  assert.ok(Math.abs(m.iae_e_p - 0.005 * 0.5) < 1e-9);
  assert.ok(Math.abs(m.ise_e_x - 0.003 ** 2 * 0.5) < 1e-12);
  assert.ok(Math.abs(m.itae_e_theta - 0.01 * (1 - 0.5 ** 2) / 2) < 2e-5); // ∫ t·0.01 dt over [0.5, 1], right ends
  assert.ok(Math.abs(m.effort - 4 * 0.5) < 1e-9);
  assert.equal(m.chattering, 0);
  assert.equal(m.peak_tau, 2);
  assert.equal(m.firing_peak[0], 3);
  assert.equal(m.rules[0], 5);
  assert.equal(m.t0, 0.5);
});

test("every entry of the catalogue is evaluated over the window but what measures the machine", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const t = Array.from({ length: 50 }, (_, k) => k * 0.01);
  const cols = Object.fromEntries(laneColumns(0).map((name, i) => [name, t.map((x) => Math.sin(i + 7 * x))]));
  ring.push({ t, ...cols });
  const m = windowMetrics(catalogue, ring, 0, 0);
  const names = evaluated(catalogue).map((e) => e.name);
  assert.deepEqual(names, catalogue.filter((e) => e.rule !== "machine").map((e) => e.name));
  for (const name of names) {
    const v = m[name];
    assert.ok(Array.isArray(v) ? v.length === 4 && v.every(Number.isFinite) : Number.isFinite(v), `${name}: ${v}`);
  }
  assert.equal(m.time_per_step_us, undefined); // the server's figure stands
});

test("the chattering follows the window like every other row", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const t = Array.from({ length: 101 }, (_, k) => k * 0.01);
  const tau = t.map((x) => (x < 0.3 ? 50 * Math.sin(60 * x) : 1)); // chatters until 0.3 s, then holds
  ring.push({ t, "L0.e_x": t.map(() => 0.001), "L0.e_y": t.map(() => 0), "L0.e_theta": t.map(() => 0), "L0.tau1": tau });
  const all = windowMetrics(catalogue, ring, 0, 0);
  const late = windowMetrics(catalogue, ring, 0, 0.5);
  const expected = tau.slice(1).reduce((a, v, k) => a + Math.abs(v - tau[k]), 0);
  assert.ok(Math.abs(all.chattering - expected) < 1e-9 && all.chattering > 100);
  assert.equal(late.chattering, 0);
});

test("too few samples give no metrics", () => {
  const ring = createRing(["t", ...laneColumns(0)], 10);
  ring.push({ t: [0] });
  assert.ok(Number.isNaN(windowMetrics(catalogue, ring, 0, 0).t0));
});

test("a restarted lane's time down is left out: the frozen samples of its divergence do not count", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const t = Array.from({ length: 101 }, (_, k) => k * 0.01); // 0 .. 1 s
  const ex = t.map((x) => (x > 0.2 && x < 0.7 ? 0.5 : 0.003)); // 0.5 m: the frozen state while down
  ring.push({ t, "L0.e_x": ex, "L0.e_y": t.map(() => 0), "L0.e_theta": t.map(() => 0) });
  const m = windowMetrics(catalogue, ring, 0, 0, Infinity, [[0.2, 0.7]]);
  assert.ok(Math.abs(m.rms_e_x - 0.003) < 1e-12 && Math.abs(m.max_e_p - 0.003) < 1e-12, JSON.stringify(m));
  assert.ok(windowMetrics(catalogue, ring, 0, 0).max_e_p === 0.5); // without the span: the frozen state is counted
});

test("the live table's window metrics take at most COST_SHARE of the main thread, every REFRESH_MS when cheap", () => {
  assert.equal(refreshGap(0), REFRESH_MS);
  assert.equal(refreshGap(REFRESH_MS * COST_SHARE), REFRESH_MS);
  for (const cost of [0.1, 3, 12.5, 40, 400, 4000]) {
    const gap = refreshGap(cost);
    assert.ok(gap >= REFRESH_MS);
    assert.ok(cost / (cost + gap) <= COST_SHARE + 1e-12, `a ${cost} ms pass waits ${gap} ms`);
  }
  assert.ok(refreshGap(400) > refreshGap(40)); // a slower pass waits longer
});
