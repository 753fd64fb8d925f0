// The page's session lifecycle (js/life.js): one socket at a time, an old session's late messages dropped,
// the old session left only after the 3D view let go of it, suspend/resume for pagehide and the bfcache.

import { test } from "node:test";
import assert from "node:assert/strict";
import { createSessionLife } from "../js/life.js";

function harness() {
  const sockets = [];
  const got = { messages: [], states: [], remembered: [], left: [], detached: 0 };
  let release = null;
  const life = createSessionLife({
    connect: (sid, handlers) => {
      const s = { sid, handlers, closed: 0, sent: [], isMine: (cid) => cid === `${sid}-1` };
      Object.assign(s, { close: () => (s.closed += 1), send: (type) => (s.sent.push(type), `${sid}-1`) });
      sockets.push(s);
      return s;
    },
    onMessage: (m) => got.messages.push(m),
    onState: (state) => got.states.push(state),
    remember: (sid) => got.remembered.push(sid),
    detach: () => ((got.detached += 1), new Promise((done) => (release = done))),
    leave: (sid) => got.left.push(sid),
  });
  return { life, sockets, got, release: () => release() };
}

const open = (sockets) => sockets.filter((s) => !s.closed);

test("a join opens one socket; joining another closes it and drops what it still delivers", async () => {
  const { life, sockets, got, release } = harness();
  life.join("a");
  sockets[0].handlers.onMessage({ type: "hello", from: "a" });
  life.join("b", { matches: true });
  assert.equal(sockets.length, 2);
  assert.deepEqual(open(sockets).map((s) => s.sid), ["b"]);
  assert.equal(sockets[0].closed, 1);
  sockets[0].handlers.onMessage({ type: "frame", from: "a" }); // late: already on its way when b was joined
  sockets[0].handlers.onState("lost"); // its close, reported after the join: no reconnect banner for b
  sockets[1].handlers.onMessage({ type: "hello", from: "b" });
  assert.deepEqual(got.messages.map((m) => m.from), ["a", "b"]);
  assert.deepEqual(got.states, []);
  assert.deepEqual([life.sid, life.replay, got.remembered], ["b", { matches: true }, ["a", "b"]]);
  assert.deepEqual(got.left, [], "a is left only once the 3D view let go of it");
  release();
  await new Promise((done) => setImmediate(done));
  assert.deepEqual(got.left, ["a"]);
});

test("joining the same session again (a reload of its socket) leaves nothing", async () => {
  const { life, sockets, got } = harness();
  life.join("a");
  life.join("a");
  await new Promise((done) => setImmediate(done));
  assert.deepEqual([got.detached, got.left, open(sockets).length], [0, [], 1]);
});

test("send and isMine go to the live socket only", () => {
  const { life, sockets } = harness();
  assert.equal(life.send("play"), null); // before any join
  life.join("a");
  life.join("b");
  assert.equal(life.send("play"), "b-1");
  assert.deepEqual([sockets[0].sent, sockets[1].sent], [[], ["play"]]);
  assert.deepEqual([life.isMine("b-1"), life.isMine("a-1")], [true, false]);
});

test("suspend closes the socket and keeps the session; resume opens one again, once", () => {
  const { life, sockets, got } = harness();
  life.resume(); // nothing joined: nothing to open
  assert.equal(sockets.length, 0);
  life.join("a");
  life.suspend();
  assert.deepEqual([open(sockets).length, life.connected, life.sid], [0, false, "a"]);
  sockets[0].handlers.onMessage({ type: "frame" });
  assert.deepEqual(got.messages, []);
  life.resume();
  life.resume();
  assert.deepEqual([sockets.length, open(sockets).map((s) => s.sid), life.connected], [2, ["a"], true]);
  assert.deepEqual(got.remembered, ["a"]);
});
