import { test } from "node:test";
import assert from "node:assert/strict";
import { ratioLevel, marginAdvice, growthRate, alarmLimit, TERM_HELP, divergedLine, dominantTerm, blamedTerm } from "../js/ui/stability.js";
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
  const hot = marginAdvice({ level: "unstable", term: ["F̂ slope"], rate_limit: 300 });
  assert.match(hot, /faster than 300\/s/);
  assert.match(hot, /F̂ slope/);
  assert.ok(hot.includes(TERM_HELP["F̂ slope"]));
  assert.match(marginAdvice({ level: "warn", term: [], lastTerm: "adaptation", rate_limit: 300 }), /ρ̄ > 1.*adaptation/);
  for (const t of ["inner gain", "F slope", "F̂ slope", "adaptation", "outer loop"]) assert.match(TERM_HELP[t], /lower|raise/);
});

test("the growth rate ln ρ̄ / dt from ρ̄ and the server's alarm level e^(limit·dt)", () => {
  const dt = 1e-4;
  const alarm = Math.exp(300 * dt);
  assert.ok(Math.abs(growthRate(alarm, alarm, 300) - 300) < 1e-9);
  assert.ok(Math.abs(growthRate(1.1, alarm, 300) - Math.log(1.1) / dt) < 1e-6);
  assert.ok(growthRate(0.99, alarm, 300) < 0);
  assert.equal(growthRate(null, alarm, 300), Infinity); // a non-finite ρ̄ arrives as null
  assert.ok(Number.isNaN(growthRate(1.1, undefined, 300)));
});

test("the help text's limit is the server's per-step one, not a fixed rate", () => {
  // dt = 2.5e-3: 3 % per step (12/s); dt = 5e-5: 300/s, i.e. 1.5 % per step (omr_core.margin.step_limit)
  const coarse = alarmLimit({ alarm: Math.exp(0.03), rate_limit: 12 });
  assert.match(coarse, /3\.05 % per step/);
  assert.match(coarse, /12\/s at this dt/);
  assert.doesNotMatch(coarse, /300/);
  assert.match(alarmLimit({ alarm: Math.exp(0.015), rate_limit: 300 }), /1\.51 % per step.*300\/s/);
  assert.match(alarmLimit(null), /per-step limit/);
  assert.match(alarmLimit({ alarm: undefined, rate_limit: 300 }), /per-step limit/);
});

test("margin checks: replaced by hello, extended by frames, capped", () => {
  const { state: S, apply } = createState();
  const session = { lanes: [{ index: 0, name: "a" }], config: { lanes: [{}], scenario: {} }, status: "ready" };
  apply({ type: "hello", session, margins: [{ t: [0.1], rho: [0.99], rho_fast: [0.5], rho_bar: [0.995], term: ["inner gain"], alarm: 1.03 }] });
  assert.deepEqual(S.margins[0].rho, [0.99]);
  assert.equal(S.margins[0].alarm, 1.03);
  apply({ type: "frame", seq: 1, t: 0.2, step: 2000, status: "running", lanes: [{ index: 0, margin: { t: [0.2], rho: [1.01], rho_fast: [0.6], rho_bar: [1.2], term: ["F slope"], level: "unstable" } }] });
  assert.deepEqual(S.margins[0].t, [0.1, 0.2]);
  assert.deepEqual(S.margins[0].rho_bar, [0.995, 1.2]);
  assert.equal(S.lanes[0].margin.level, "unstable");
  const many = Array.from({ length: MARGIN_CAP + 10 }, (_, i) => i);
  apply({ type: "frame", seq: 2, t: 9, step: 9, status: "running", lanes: [{ index: 0, margin: { t: many, rho: many, rho_fast: many, rho_bar: many, term: many.map(() => "inner gain") } }] });
  assert.equal(S.margins[0].t.length, MARGIN_CAP);
  assert.equal(S.margins[0].t.at(-1), MARGIN_CAP + 9);
});

test("a diverged lane's line: when, and the margin's dominant term (its first warning's, else its latest check's)", () => {
  assert.equal(divergedLine(0.0019, "inner gain"), "diverged at 0.0019 s · dominant: inner gain");
  assert.equal(divergedLine(null, null), "diverged");
  assert.equal(dominantTerm({ alarm_term: "F slope", term: ["adaptation"], max_term: "outer loop" }), "F slope");
  assert.equal(dominantTerm({ alarm_term: null, term: ["adaptation"], max_term: "outer loop" }), "adaptation");
  assert.equal(dominantTerm({ alarm_term: null, term: [], max_term: "outer loop" }, undefined), "outer loop");
  assert.equal(dominantTerm({ alarm_term: null, term: [] }, "inner gain"), "inner gain");
  assert.equal(dominantTerm(undefined), null);
});

test("a diverged lane blames the term the server's reason blames: a ratio over its limit before the margin's", () => {
  const margin = { alarm_term: "adaptation", term: ["adaptation"] };
  const ratios = { inner: 8, inner_limit: 2, adaptation: 0.1, adaptation_limit: 1 };
  assert.equal(blamedTerm(ratios, margin, "adaptation"), "inner gain"); // H = 400: the inner ratio is 8
  assert.equal(blamedTerm({ ...ratios, inner: 2 }, margin), "inner gain"); // at the limit counts (>=)
  assert.equal(blamedTerm({ ...ratios, inner: 1, adaptation: 1.5 }, { alarm_term: "F slope" }), "adaptation");
  assert.equal(blamedTerm({ ...ratios, inner: 1 }, margin), "adaptation"); // both below: the margin's term
  assert.equal(blamedTerm({ ...ratios, inner: 1 }, { alarm_term: null, term: [] }, "F slope"), "F slope");
  assert.equal(blamedTerm(undefined, undefined, undefined), null);
});
