import { test } from "node:test";
import assert from "node:assert/strict";
import { describe } from "../js/ui/log.js";

const name = (j) => ["SMC", "SOFNN"][j];

test("log lines say what changed, old → new", () => {
  assert.equal(describe({ kind: "set", lane: 0, path: "k1", old: 3, new: 5 }, name), "SMC: k1 3 → 5");
  assert.equal(describe({ kind: "set", lane: null, scope: "scenario", path: "dt", old: 1e-4, new: 2e-4, resets: true }, name), "scenario: dt 1e-4 → 2e-4 (reset)");
  assert.match(describe({ kind: "status", lane: 1, status: "diverged", reason: "ratio exceeded" }, name), /SOFNN: diverged — ratio exceeded/);
  assert.equal(describe({ kind: "error", message: "bad", field: "k1" }, name), "error: bad [k1]");
});

test("a change is logged under the panel's label, not its path", () => {
  const label = (e) => ({ "lane:Gamma_r": "Γr" })[`${e.scope}:${e.path}`] ?? e.path;
  assert.equal(describe({ kind: "set", scope: "lane", lane: 1, path: "Gamma_r", old: 1, new: 2 }, name, label), "SOFNN: Γr 1 → 2");
  assert.equal(describe({ kind: "set", scope: "lane", lane: 1, path: "k1", old: 1, new: 2 }, name, label), "SOFNN: k1 1 → 2");
});

test("break on event: the armed breaks and each pause are logged (they are not run events)", () => {
  assert.equal(describe({ kind: "breaks", rule_birth: true, divergence: false, replan: true }, name), "pause on: rule birth, re-plan");
  assert.equal(describe({ kind: "breaks", rule_birth: false, divergence: false, replan: false }, name), "pause on: nothing");
  const birth = { kind: "break", on: "rule_birth", event_step: 7, births: [{ lane: 1, wheel: 2 }, { lane: 1, wheel: 4 }] };
  assert.equal(describe(birth, name), "paused on a rule birth (SOFNN wheel 2, SOFNN wheel 4) in step 7");
  assert.equal(describe({ kind: "break", on: "divergence", event_step: 9, births: [] }, name), "paused on a divergence in step 9");
});

test("a restart is logged as one", () => {
  assert.equal(describe({ kind: "restart", scope: "lane", lane: 1, step: 80, t: 0.008 }, name), "SOFNN: restarted from its start state");
});
