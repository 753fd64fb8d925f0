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

test("a costly viewer frame waits until the viewer had at most its share of the main thread, at most MAX_GAP_MS", async () => {
  const { viewerGap, VIEW_SHARE, YIELD_SHARE, VIEW_FPS, YIELD_FPS, MAX_GAP_MS } = await import("../js/ui/scene.js");
  for (const [cap, share] of [[1000 / VIEW_FPS, VIEW_SHARE], [1000 / YIELD_FPS, YIELD_SHARE]]) {
    assert.equal(viewerGap(cap, 0, share), cap);
    assert.equal(viewerGap(cap, 2, share), cap); // a cheap frame: the cap holds
    for (const cost of [10, 60, 150, 300, 2000, 25000]) {
      const gap = viewerGap(cap, cost, share);
      assert.ok(gap >= cap && gap <= MAX_GAP_MS);
      if (gap < MAX_GAP_MS) assert.ok(cost / (cost + gap) <= share + 1e-12, `a ${cost} ms frame waits ${gap} ms`);
    }
  }
  assert.ok(viewerGap(250, 150, YIELD_SHARE) > viewerGap(50, 150, VIEW_SHARE)); // yielding waits longer
  assert.equal(viewerGap(250, 25000, YIELD_SHARE), MAX_GAP_MS); // the view still moves
});
