import { test } from "node:test";
import assert from "node:assert/strict";
import { inertiaMatrix, invert, symEigenvalues, lambdaMax, stabilityRatios, level, INNER } from "../js/stability.js";

const robot = { R: 0.05, lx: 0.2, ly: 0.15, m: 10, Iz: 0.3, Iw: 0.005, mu: 0.05 };
const close = (a, b, tol = 1e-9) => assert.ok(Math.abs(a - b) <= tol * Math.max(1, Math.abs(b)), `${a} vs ${b}`);

test("M has eigenvalues Iw, Iw+4Υ, Iw+2Ξ (twice) (method.md §3)", () => {
  const Xi = (10 * 0.05 ** 2) / 8;
  const Ups = (0.3 * 0.05 ** 2) / (16 * 0.35 ** 2);
  const ev = symEigenvalues(inertiaMatrix(robot));
  const want = [0.005, 0.005 + 4 * Ups, 0.005 + 2 * Xi, 0.005 + 2 * Xi].sort((a, b) => a - b);
  ev.forEach((v, i) => close(v, want[i]));
});

test("invert gives the identity", () => {
  const M = inertiaMatrix(robot);
  const Mi = invert(M);
  for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
    const s = M[i].reduce((acc, v, k) => acc + v * Mi[k][j], 0);
    close(s, i === j ? 1 : 0, 1e-9);
  }
});

test("uniform H: dt·λmax(M⁻¹H) = dt·h/Iw (0.4 at the defaults)", () => {
  close(1e-4 * lambdaMax(robot, 20), 0.4);
  close(1e-4 * lambdaMax(robot, [20, 20, 20, 20]), 0.4);
});

test("non-uniform H uses the generalised eigenvalue", () => {
  const l = lambdaMax(robot, [20, 40, 20, 40]);
  assert.ok(l > 20 / 0.005 && l <= 40 / 0.005 + 1e-6);
});

test("both ratios with thresholds; SMC has no adaptation ratio", () => {
  const r = stabilityRatios({ dt: 1e-4, robot }, { controller: "sofnn_smc", H: 20, Gamma_r: 2e-4 });
  close(r.inner.value, 0.4);
  close(r.adapt.value, 0.025);
  assert.equal(r.inner.level, "ok");
  const s = stabilityRatios({ dt: 1e-4, robot }, { controller: "smc", H: 20, Gamma_r: 2e-4 });
  assert.equal(s.adapt, null);
  const hot = stabilityRatios({ dt: 1e-4, robot }, { controller: "sofnn_smc", H: 20, Gamma_r: 5e-6 });
  assert.equal(hot.adapt.level, "unstable");
});

test("level classifies against warn and limit", () => {
  assert.equal(level(0.4, INNER), "ok");
  assert.equal(level(1, INNER), "warn");
  assert.equal(level(2, INNER), "unstable");
  assert.equal(level(NaN, INNER), "unstable");
});
