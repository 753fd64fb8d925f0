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

test("the viewer holds while the page trails the run, and draws at its cap or its yield rate otherwise", async () => {
  const { frameGap, LATE_S, HOLD_MS, VIEW_FPS, YIELD_FPS } = await import("../js/ui/scene.js");
  assert.equal(frameGap(0, false), 1000 / VIEW_FPS);
  assert.equal(frameGap(0, true), 1000 / YIELD_FPS);
  assert.equal(frameGap(LATE_S + 0.01, false), HOLD_MS);
  assert.equal(frameGap(LATE_S + 0.01, true), HOLD_MS);
  assert.ok(HOLD_MS > 1000 / YIELD_FPS && YIELD_FPS < VIEW_FPS);
});

test("lateness: a frame's age beyond the least age seen, only while the run plays", async () => {
  const { createLateness } = await import("../js/ui/scene.js");
  const l = createLateness();
  assert.equal(l.late(100, true), 0); // no frame yet
  const offset = -3600.25; // the page's clock an hour and a quarter second behind the server's (another host)
  l.seen(1000.0, 1000.0 + offset + 0.01); // 10 ms on the way
  l.seen(1000.1, 1000.1 + offset + 0.01);
  assert.ok(Math.abs(l.late(1000.1 + offset + 0.01, true)) < 1e-9);
  l.seen(1000.2, 1000.2 + offset + 0.71); // handled 0.7 s later than the best: the page trails by 0.7 s
  assert.ok(Math.abs(l.late(1000.2 + offset + 0.71, true) - 0.7) < 1e-9);
  assert.ok(Math.abs(l.late(1000.2 + offset + 1.21, true) - 1.2) < 1e-9); // no newer frame yet: later still
  assert.equal(l.late(1000.2 + offset + 1.21, false), 0); // paused: nothing to keep up with
  l.seen(Number.NaN, 0); // a frame without a stamp changes nothing
  assert.ok(Math.abs(l.late(1000.2 + offset + 0.71, true) - 0.7) < 1e-9);
});

test("a held viewer applies only the last of the queued poses and updates of each node", async () => {
  const { dropSuperseded } = await import("../js/ui/scene.js");
  const pos = (name, x) => ({ type: "SetPositionMessage", name, position: [x, 0, 0] });
  const upd = (name, updates) => ({ type: "SceneNodeUpdateMessage", name, updates });
  const queue = [pos("/a", 1), upd("/t", { points: 1 }), pos("/b", 1), pos("/a", 2), upd("/t", { points: 2 }),
    upd("/t", { colors: 1 }), { type: "GetRenderRequestMessage" }, pos("/a", 3)];
  assert.equal(dropSuperseded(queue), 2); // /a at 1 and /t's first points; /a at 2 is what a render capture shows
  assert.deepEqual(queue, [pos("/b", 1), pos("/a", 2), upd("/t", { points: 2 }), upd("/t", { colors: 1 }),
    { type: "GetRenderRequestMessage" }, pos("/a", 3)]);
  // a node that is also added or removed in the queue keeps every message, in order
  const added = [pos("/c", 1), { type: "RemoveSceneNodeMessage", name: "/c" }, pos("/c", 2)];
  assert.equal(dropSuperseded(added), 0);
  assert.equal(added.length, 3);
  assert.equal(dropSuperseded(undefined), 0);
});
