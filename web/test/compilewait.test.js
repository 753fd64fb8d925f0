import { test } from "node:test";
import assert from "node:assert/strict";
import { compileWait } from "../js/wording.js";

const w = { stage: "kernel", what: "compiling the simulation kernel", step: 1, steps: 2, functions_done: 9,
  functions: 27, fraction: 0.4, elapsed_s: 3.2, remaining_s: 4.8 };

test("compileWait reports the server's measured progress, not a fixed guess", () => {
  const { pill, text } = compileWait(w, 4);
  assert.equal(pill, "compiling kernels 40 % · 4 s");
  assert.match(text, /compiling the simulation kernel \(step 1 of 2\)/);
  assert.match(text, /9 of 27 functions, 40 % of their code, 3 s so far, about 5 s left/);
  assert.doesNotMatch(text, /about 15 s/);
});

test("compileWait says when the time left is not known, and copes with an older server", () => {
  assert.match(compileWait({ ...w, functions_done: 0, fraction: 0, remaining_s: null }, 1).text, /time left not known yet/);
  assert.equal(compileWait(undefined, 2).pill, "starting… 2 s");
  assert.equal(compileWait({ stage: "not started" }, 0).pill, "starting… 0 s");
});
