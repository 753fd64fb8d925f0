import { test } from "node:test";
import assert from "node:assert/strict";
import { ratioLevel, marginAdvice, TERM_HELP } from "../js/ui/stability.js";
import { createState, MARGIN_CAP } from "../js/state.js";

test("ratio levels against the server's warn and limit", () => {
  assert.equal(ratioLevel(0.4, 1, 2), "ok");
  assert.equal(ratioLevel(1.2, 1, 2), "warn");
  assert.equal(ratioLevel(2, 1, 2), "unstable");
  assert.equal(ratioLevel(NaN, 1, 2), "unstable");
});

test("the advice names the dominant term, and what to change once it warns", () => {
  assert.equal(marginAdvice(null), "no check yet");
  assert.equal(marginAdvice({ level: "ok", term: ["inner gain"] }), "dominant term: inner gain");
  const hot = marginAdvice({ level: "unstable", term: ["F̂ slope"], warn: 0.95 });
  assert.match(hot, /ρ > 1/);
  assert.match(hot, /F̂ slope/);
  assert.ok(hot.includes(TERM_HELP["F̂ slope"]));
  assert.match(marginAdvice({ level: "warn", term: [], lastTerm: "adaptation", warn: 0.95 }), /above 0\.95.*adaptation/);
  for (const t of ["inner gain", "F slope", "F̂ slope", "adaptation", "outer loop"]) assert.match(TERM_HELP[t], /lower|raise/);
});

test("margin checks: replaced by hello, extended by frames, capped", () => {
  const { state: S, apply } = createState();
  const session = { lanes: [{ index: 0, name: "a" }], config: { lanes: [{}], scenario: {} }, status: "ready" };
  apply({ type: "hello", session, margins: [{ t: [0.1], rho: [0.99], rho_fast: [0.5], term: ["inner gain"] }] });
  assert.deepEqual(S.margins[0].rho, [0.99]);
  apply({ type: "frame", seq: 1, t: 0.2, step: 2000, status: "running", lanes: [{ index: 0, margin: { t: [0.2], rho: [1.01], rho_fast: [0.6], term: ["F slope"], level: "unstable" } }] });
  assert.deepEqual(S.margins[0].t, [0.1, 0.2]);
  assert.equal(S.lanes[0].margin.level, "unstable");
  const many = Array.from({ length: MARGIN_CAP + 10 }, (_, i) => i);
  apply({ type: "frame", seq: 2, t: 9, step: 9, status: "running", lanes: [{ index: 0, margin: { t: many, rho: many, rho_fast: many, term: many.map(() => "inner gain") } }] });
  assert.equal(S.margins[0].t.length, MARGIN_CAP);
  assert.equal(S.margins[0].t.at(-1), MARGIN_CAP + 9);
});
