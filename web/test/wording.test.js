import { test } from "node:test";
import assert from "node:assert/strict";
import { replayVerdict, discardPrompt, seekPrompt } from "../js/wording.js";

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

test("seeking back names the later changes it would re-apply", () => {
  const ev = [{ t: 1, path: "k1" }, { t: 5, path: "Gamma_r" }, { t: 6, path: "k2" }, { t: 7, path: "k3" }, { t: 8, path: "H" }];
  const label = (e) => (e.path === "Gamma_r" ? "Γr" : e.path);
  assert.equal(seekPrompt(ev, 9, label), null);
  assert.match(seekPrompt(ev, 7.5, label), /^Seeking to 7\.50 s: 1 change was recorded after it \(H at 8\.00 s\)\. Kept, they are re-applied/);
  const text = seekPrompt(ev, 2, label);
  assert.match(text, /4 changes were recorded after it \(Γr at 5\.00 s, k2 at 6\.00 s, k3 at 7\.00 s, and 1 more\)/);
});
