import { test } from "node:test";
import assert from "node:assert/strict";
import { nextScale, SCALES } from "../js/ui/scene.js";

test("render scale steps down when the scene is slow and back up when it is fast", () => {
  assert.equal(nextScale(1, 16), 1.25);
  assert.equal(nextScale(1, 8), 1.5);
  assert.equal(nextScale(1, 2), 2.5);
  assert.equal(nextScale(1.25, 30), 1.25);
  assert.equal(nextScale(1.5, 55), 1.25);
  assert.equal(nextScale(SCALES[SCALES.length - 1], 5), SCALES[SCALES.length - 1]);
  assert.equal(nextScale(1, 60), 1);
});

test("the viewer yields while the page's frames are slow, until they are twice as fast again", async () => {
  const { yields, BEHIND_MS } = await import("../js/ui/scene.js");
  assert.equal(yields(1000 / 60, false), false);
  assert.equal(yields(BEHIND_MS + 1, false), true);
  assert.equal(yields(BEHIND_MS - 5, true), true); // hysteresis: no flip-flop around the bar
  assert.equal(yields(BEHIND_MS / 2 - 1, true), false);
  assert.equal(yields(BEHIND_MS - 5, false), false);
});
