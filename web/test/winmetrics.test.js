import { test } from "node:test";
import assert from "node:assert/strict";
import { createRing } from "../js/ring.js";
import { laneColumns } from "../js/state.js";
import { windowMetrics } from "../js/winmetrics.js";

test("window metrics of constant errors: RMS = |e|, IAE = |e|·T, max = |e|", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const n = 201;
  const t = Array.from({ length: n }, (_, k) => k * 0.005);
  const c = (v) => Array(n).fill(v);
  ring.push({ t, "L0.e_x": c(0.003), "L0.e_y": c(0.004), "L0.e_theta": c(0.01), "L0.tau1": c(2), "L0.FR1": c(3), "L0.R1": c(5) });
  const m = windowMetrics(ring, 0, 0.5);
  assert.ok(Math.abs(m.rms_e_p - 0.005) < 1e-12);
  assert.ok(Math.abs(m.rms_e_x - 0.003) < 1e-12);
  assert.ok(Math.abs(m.max_e_p - 0.005) < 1e-12);
  assert.ok(Math.abs(m.iae_e_p - 0.005 * 0.5) < 1e-9);
  assert.ok(Math.abs(m.effort - 4 * 0.5) < 1e-9);
  assert.equal(m.firing_peak[0], 3);
  assert.equal(m.rules[0], 5);
  assert.equal(m.t0, 0.5);
});

test("too few samples give no metrics", () => {
  const ring = createRing(["t", ...laneColumns(0)], 10);
  ring.push({ t: [0] });
  assert.ok(Number.isNaN(windowMetrics(ring, 0, 0).t0));
});

test("a restarted lane's time down is left out: the frozen samples of its divergence do not count", () => {
  const ring = createRing(["t", ...laneColumns(0)], 1000);
  const t = Array.from({ length: 101 }, (_, k) => k * 0.01); // 0 .. 1 s
  const ex = t.map((x) => (x > 0.2 && x < 0.7 ? 0.5 : 0.003)); // 0.5 m: the frozen state while down
  ring.push({ t, "L0.e_x": ex, "L0.e_y": t.map(() => 0), "L0.e_theta": t.map(() => 0) });
  const m = windowMetrics(ring, 0, 0, Infinity, [[0.2, 0.7]]);
  assert.ok(Math.abs(m.rms_e_x - 0.003) < 1e-12 && Math.abs(m.max_e_p - 0.003) < 1e-12, JSON.stringify(m));
  assert.ok(windowMetrics(ring, 0, 0).max_e_p === 0.5); // without the span: the frozen state is counted
});
