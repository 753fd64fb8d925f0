import { test } from "node:test";
import assert from "node:assert/strict";
import { replayVerdict, discardPrompt } from "../js/wording.js";

test("the replay verdict says 'does not reproduce' once", () => {
  const text = replayVerdict({ matches: false, reason: "does not reproduce: samples differ from the re-simulation", digest: "abcdef0123456789", expected: "0123456789abcdef" });
  assert.equal(text.match(/does not reproduce/g).length, 1);
  assert.equal(text, "Replay ✗ does not reproduce: samples differ from the re-simulation (digest got abcdef0123…, expected 0123456789…)");
  assert.equal(replayVerdict({ matches: true, reason: "reproduces: digest all match", digest: "abcdef0123456789" }).match(/reproduces/g).length, 1);
  assert.match(replayVerdict({ matches: false }), /^Replay ✗ does not reproduce \(/);
});

test("reset and preset loading ask by one rule: only when there is a run to lose", () => {
  assert.equal(discardPrompt({ t: 0, events: [] }, "Reset"), null);
  assert.match(discardPrompt({ t: 1.5, events: [] }, "Reset"), /^Reset\? .*t = 1\.50 s, 0 changes/);
  assert.match(discardPrompt({ t: 0, events: [{ kind: "set" }] }, "Load “x”"), /^Load “x”\? .*1 change\)/);
});
