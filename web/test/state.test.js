import { test } from "node:test";
import assert from "node:assert/strict";
import { createState, setPath, laneColumns } from "../js/state.js";

const session = {
  id: "abc", status: "ready", step: 0, t: 0, horizon: 25.13, speed: 1,
  lanes: [{ index: 0, name: "SMC", controller: "smc", colour: "#0072B2", hidden: false, status: "ready" },
    { index: 1, name: "SOFNN-SMC", controller: "sofnn_smc", colour: "#D55E00", hidden: false, status: "ready" }],
  config: { scenario: { dt: 1e-4, robot: { m: 10 } }, lanes: [{ k1: 3, H: [20, 20, 20, 20] }, { k1: 3, H: [20, 20, 20, 20] }] },
};
const hello = (extra = {}) => ({ type: "hello", v: 1, role: "control", session, columns: ["t"], events: [], plans: [[], []], rules: [], history: { t: [0, 0.005], "L0.X": [0.1, 0.1001] }, ...extra });

test("hello builds the ring from the history and the lanes", () => {
  const { state, apply } = createState({ cap: 100 });
  assert.equal(apply(hello()), "hello");
  assert.equal(state.lanes.length, 2);
  assert.deepEqual([...state.ring.view("t")], [0, 0.005]);
  assert.ok(state.ring.names.includes("L1.FR4"));
});

test("frames append samples without gaps and update lane info", () => {
  const { state, apply } = createState({ cap: 100 });
  apply(hello());
  apply({ type: "frame", v: 1, seq: 1, step: 150, t: 0.015, status: "running", samples: { t: [0.01, 0.015], "L0.X": [0.1002, null] },
    lanes: [{ index: 1, status: "running", metrics: { rms_e_p: 0.001 }, access: [{ omega: 1.5, ids: [0] }], n_rules: [1, 1, 1, 1] }] });
  assert.deepEqual([...state.ring.view("t")], [0, 0.005, 0.01, 0.015]);
  assert.ok(Number.isNaN(state.ring.view("L0.X")[3]));
  assert.equal(state.lanes[1].metrics.rms_e_p, 0.001);
  assert.equal(state.lanes[1].name, "SOFNN-SMC");
  assert.equal(state.status, "running");
});

test("set events become markers and update the config, H.2 included", () => {
  const { state, apply } = createState();
  apply(hello());
  apply({ type: "event", kind: "set", id: 1, step: 10, t: 0.001, scope: "lane", lane: 0, path: "k1", old: 3, new: 5 });
  apply({ type: "event", kind: "set", id: 2, step: 10, t: 0.001, scope: "lane", lane: 1, path: "H.2", old: 20, new: 40 });
  apply({ type: "event", kind: "transport", id: 3, command: "play", status: "running" });
  assert.equal(state.events.length, 2);
  assert.equal(state.session.config.lanes[0].k1, 5);
  assert.deepEqual(state.session.config.lanes[1].H, [20, 20, 40, 20]);
  assert.equal(state.status, "running");
});

test("status events carry the divergence reason", () => {
  const { state, apply } = createState();
  apply(hello());
  apply({ type: "event", kind: "status", lane: 1, status: "diverged", reason: "inner-loop ratio 2.4 exceeds 2" });
  assert.equal(state.lanes[1].status, "diverged");
  assert.match(state.lanes[1].reason, /exceeds 2/);
});

test("rules: full snapshot, then θ-only updates by stable id", () => {
  const { state, apply } = createState();
  apply(hello());
  apply({ type: "rules", lane: 1, step: 5, full: true, wheels: [{ id: [0, 2, 1], centre: [-1, 0, 1], width: [5, 5, 5], theta: [0, 0, 0] }] });
  apply({ type: "rules", lane: 1, step: 6, full: false, wheels: [{ id: [1, 0], theta: [0.5, -0.25] }] });
  assert.deepEqual(state.rules[1][0].theta, [-0.25, 0, 0.5]);
});

test("plans are appended; resync replaces the buffers", () => {
  const { state, apply } = createState({ cap: 50 });
  apply(hello());
  apply({ type: "plan", lane: 1, step: 0, plan: { p0: [0, 0], p_vir: [1, 1], p_ety: [2, 0] } });
  assert.equal(state.plans[1].length, 1);
  apply({ type: "resync", reason: "seek", t: 1, step: 10000, status: "paused", history: { t: [0.9, 0.95, 1] }, events: [], plans: [[], []] });
  assert.deepEqual([...state.ring.view("t")], [0.9, 0.95, 1]);
  assert.equal(state.status, "paused");
});

test("setPath and laneColumns", () => {
  const o = { a: { b: 1 } };
  assert.ok(setPath(o, "a.b", 2));
  assert.equal(o.a.b, 2);
  assert.ok(!setPath(o, "x.y", 1));
  assert.ok(laneColumns(0).includes("L0.F_hat3"));
});

test("a hello's metrics reach the lanes (a finished run opened sends no frames)", () => {
  const { state, apply } = createState({ cap: 100 });
  apply(hello({ metrics: [{ chattering: 12.5, time_per_step_us: 0.9 }, { chattering: 3, time_per_step_us: 1.1 }] }));
  assert.equal(state.lanes[0].metrics.chattering, 12.5);
  assert.equal(state.lanes[1].metrics.time_per_step_us, 1.1);
});

test("the reference path is the server's points: from a hello, replaced by a reference message", () => {
  const { state, apply } = createState({ cap: 100 });
  apply(hello({ reference: { span: 12.566, closed: true, x: [0, 0.1, 0], y: [0, 0.2, 0] } }));
  assert.deepEqual([...state.reference.x], [0, 0.1, 0]);
  assert.equal(state.reference.closed, true);
  assert.equal(apply({ type: "reference", v: 1, span: 10, closed: false, x: [0, 5, 10], y: [1, 1, 1] }), "reference");
  assert.deepEqual([...state.reference.x], [0, 5, 10]);
  assert.equal(state.reference.span, 10);
});

test("one drag is one change: drag events fold into one entry, old before the drag → final value", () => {
  const { state, apply } = createState();
  apply(hello());
  const set = (id, step, v, drag) => apply({ type: "event", kind: "set", id, step, t: step * 1e-4, scope: "lane", lane: 1, path: "k1", old: v - 0.5, new: v, ...(drag ? { drag: true } : {}) });
  set(1, 100, 3.5, true);
  set(2, 200, 4, true);
  apply({ type: "event", kind: "set", id: 3, step: 250, t: 0.025, scope: "lane", lane: 0, path: "k1", old: 3, new: 4 });
  set(4, 300, 4.5, false);
  assert.equal(state.events.length, 2);
  const [drag, other] = [state.events.find((e) => e.lane === 1), state.events.find((e) => e.lane === 0)];
  assert.deepEqual([drag.old, drag.new, drag.step, drag.t, drag.drag, drag.parts], [3, 4.5, 100, 0.01, false, 3]);
  assert.equal(other.new, 4);
  set(5, 400, 5, false); // after the drag closed: a change of its own
  assert.equal(state.events.length, 3);
  assert.equal(state.session.config.lanes[1].k1, 5);
});

test("changes at one step fold (the server merged them); folding a folded list changes nothing", async () => {
  const { foldSet } = await import("../js/state.js");
  const list = [];
  const ev = (step, old, v, lane = 1, path = "k1") => ({ kind: "set", step, t: step * 1e-4, scope: "lane", lane, path, old, new: v });
  for (const e of [ev(0, 3, 3.5), ev(0, 3, 4), ev(0, 3, 4, 0), ev(0, 20, 30, 1, "k2"), ev(10, 4, 6)]) foldSet(list, e);
  assert.deepEqual(list.map((e) => [e.lane, e.path, e.old, e.new]), [[1, "k1", 3, 4], [0, "k1", 3, 4], [1, "k2", 20, 30], [1, "k1", 4, 6]]);
  const again = [];
  for (const e of list) foldSet(again, e);
  assert.deepEqual(again, list);
});

test("a restart is a marker of its own and brings the lane back to running", () => {
  const { state, apply } = createState();
  apply(hello());
  apply({ type: "event", kind: "status", id: 1, step: 50, t: 0.005, lane: 1, status: "diverged", reason: "ratio" });
  state.lanes[1].diverged_at = 0.005;
  apply({ type: "event", kind: "restart", id: 2, step: 80, t: 0.008, scope: "lane", lane: 1, resets: false });
  assert.equal(state.events.length, 1);
  assert.equal(state.events[0].kind, "restart");
  assert.deepEqual([state.lanes[1].status, state.lanes[1].diverged_at, state.lanes[1].reason], ["running", null, null]);
  assert.deepEqual(state.lanes[1].down, [[0.005, 0.008]]); // its time down, as the server keeps it
  apply(hello({ events: [{ kind: "set", step: 0, t: 0, scope: "lane", lane: 1, path: "H", old: 20, new: 150, resets: false }, { kind: "restart", step: 80, t: 0.008, scope: "lane", lane: 1, resets: false }] }));
  assert.deepEqual(state.events.map((e) => e.kind), ["set", "restart"]);
});
