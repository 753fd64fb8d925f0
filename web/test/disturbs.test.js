// The Disturb panel's pure part (js/disturbs.js) against the real schema (fixtures/schema.json, written from
// omr_core by `npm test`'s pretest step): the forms are the pydantic models, bounds refuse what the server does.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { checkDisturbance, disturbMessage, disturbanceForms, disturbanceText, targetsText } from "../js/disturbs.js";

const schema = JSON.parse(readFileSync(new URL("./fixtures/schema.json", import.meta.url)));
const forms = disturbanceForms(schema);
const form = (kind) => forms.find((f) => f.kind === kind);
const values = (f) => Object.fromEntries(f.fields.map((x) => [x.name, x.value]));

test("one form per kind of the union, in its order, with the models' fields, units and defaults", () => {
  assert.deepEqual(forms.map((f) => f.kind), ["kick", "mass", "inertia", "scale", "friction", "noise"]);
  assert.deepEqual(form("kick").fields.map((x) => x.name), ["impulse", "direction", "yaw_impulse"]);
  assert.equal(form("kick").fields[0].unit, "N·s");
  assert.equal(form("mass").fields[0].exclusiveMin, true);
  assert.equal(form("noise").fields.find((x) => x.name === "seed").integer, true);
  for (const f of forms) assert.equal(checkDisturbance(f, values(f)), null, f.kind);
});

test("bounds refuse what the server refuses, saying what is allowed", () => {
  assert.match(checkDisturbance(form("kick"), { ...values(form("kick")), impulse: 101 }), /outside \[0, 100\] N·s/);
  assert.match(checkDisturbance(form("mass"), { m: 0 }), /outside \(0, 1000\]/);
  assert.match(checkDisturbance(form("noise"), { ...values(form("noise")), seed: 1.5 }), /whole number/);
  assert.match(checkDisturbance(form("scale"), { factor: NaN, ramp: 0 }), /a number is needed/);
});

test("the message and the text of an applied disturbance", () => {
  assert.deepEqual(disturbMessage("kick", { impulse: 20, direction: 90, yaw_impulse: 0 }, null), {
    lanes: null, disturbance: { kind: "kick", impulse: 20, direction: 90, yaw_impulse: 0 },
  });
  assert.deepEqual(disturbMessage("mass", { m: 20 }, [1]).lanes, [1]);
  assert.equal(disturbanceText({ kind: "kick", impulse: 20, direction: 90, yaw_impulse: 0 }), "kick 20 N·s at 90°");
  assert.equal(disturbanceText({ kind: "scale", factor: 2, ramp: 1.5 }), "uncertainty ×2 over 1.5 s");
  assert.equal(disturbanceText({ kind: "noise", pose: 0, heading: 0, omega: 0, seed: 0 }), "noise off");
  assert.equal(targetsText([0, 1], 2, (j) => `L${j}`), "all lanes");
  assert.equal(targetsText([1], 2, (j) => `L${j}`), "L1");
});
