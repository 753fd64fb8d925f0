import { test } from "node:test";
import assert from "node:assert/strict";
import {
  controlsFromSchema, groupControls, checkValue, crossCheck, toSlider, fromSlider, getPath, sameValue, GROUPS,
} from "../js/controls.js";

// A trimmed pydantic v2 JSON schema of RunConfig, with the annotations of design.md §2.
const schema = {
  $defs: {
    RobotConfig: {
      type: "object", "x-group": "robot", "x-live": false,
      properties: {
        m: { type: "number", exclusiveMinimum: 0, maximum: 1000, default: 10, description: "robot mass", "x-unit": "kg", "x-group": "robot", "x-scope": "scenario", "x-live": false },
        gyroscopic: { type: "boolean", default: false, "x-group": "robot", "x-live": false },
      },
    },
    ScenarioConfig: {
      type: "object",
      properties: {
        robot: { $ref: "#/$defs/RobotConfig" },
        dt: { type: "number", minimum: 1e-5, maximum: 1e-2, default: 1e-4, "x-group": "simulation", "x-scope": "scenario", "x-live": false, "x-unit": "s" },
        uncertainty: { $ref: "#/$defs/Unc" },
      },
    },
    Unc: {
      type: "object",
      properties: {
        reading: { enum: ["A", "B", "C", "none"], type: "string", default: "A", "x-group": "uncertainty" },
        scale: { type: "number", minimum: 0, maximum: 10, default: 1, "x-group": "uncertainty", "x-live": true },
      },
    },
    LaneConfig: {
      type: "object", "x-scope": "lane",
      properties: {
        name: { type: "string", minLength: 1, maxLength: 40 },
        controller: { enum: ["smc", "sofnn_smc"], type: "string" },
        k1: { type: "number", minimum: 0, maximum: 1000, default: 3, "x-group": "outer loop", "x-unit": "s⁻¹", "x-live": true },
        H: { anyOf: [{ type: "number", exclusiveMinimum: 0, maximum: 1e5 }, { type: "array", items: { type: "number" }, minItems: 4, maxItems: 4 }], default: [20, 20, 20, 20], "x-group": "inner loop", "x-unit": "N·m·s/rad" },
        Gamma_r: { type: "number", minimum: 1e-9, maximum: 1e3, default: 2e-4, "x-group": "fuzzy network", "x-scale": "log" },
        Mt: { type: "number", exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, "x-group": "fuzzy network" },
        rule_capacity: { type: "integer", minimum: 1, maximum: 65536, default: 1024, "x-group": "fuzzy network", "x-live": false },
      },
    },
  },
  type: "object",
  properties: {
    scenario: { $ref: "#/$defs/ScenarioConfig" },
    lanes: { type: "array", items: { $ref: "#/$defs/LaneConfig" }, minItems: 1, maxItems: 8 },
    preset: { anyOf: [{ type: "string" }, { type: "null" }], default: null },
  },
};

test("controlsFromSchema walks $refs, scopes and groups", () => {
  const cs = controlsFromSchema(schema);
  const by = Object.fromEntries(cs.map((c) => [c.path, c]));
  assert.equal(by["robot.m"].scope, "scenario");
  assert.equal(by["robot.m"].unit, "kg");
  assert.equal(by["robot.m"].live, false);
  assert.equal(by["robot.m"].exclusiveMin, true);
  assert.equal(by.k1.scope, "lane");
  assert.equal(by.k1.group, "outer loop");
  assert.equal(by.Gamma_r.log, true);
  assert.equal(by.Gamma_r.label, "Γr");
  assert.equal(by.H.kind, "vector");
  assert.equal(by.H.length, 4);
  assert.equal(by["uncertainty.reading"].kind, "enum");
  assert.equal(by.rule_capacity.kind, "integer");
  assert.ok(!by.name && !by.controller && !by.preset, "lane meta fields are not parameters");
});

test("controls come out in the group order of the panel", () => {
  const groups = groupControls(controlsFromSchema(schema)).map((g) => g.group);
  const idx = groups.map((g) => GROUPS.indexOf(g));
  assert.deepEqual(idx, [...idx].sort((a, b) => a - b));
  assert.equal(groups[0], "robot");
});

test("a linear slider is narrowed around the default; log slider spans decades", () => {
  const cs = Object.fromEntries(controlsFromSchema(schema).map((c) => [c.path, c]));
  assert.equal(cs.k1.sliderMax, 30);
  assert.equal(cs.Gamma_r.sliderMin, 1e-9);
  const mid = toSlider(cs.Gamma_r, 1e-3);
  assert.equal(mid, 500);
  const back = fromSlider(cs.Gamma_r, toSlider(cs.Gamma_r, 2e-4));
  assert.ok(Math.abs(Math.log10(back) - Math.log10(2e-4)) < 0.02);
});

test("checkValue refuses out-of-range, non-numbers and fractions for integers", () => {
  const cs = Object.fromEntries(controlsFromSchema(schema).map((c) => [c.path, c]));
  assert.equal(checkValue(cs.k1, 3), null);
  const e = checkValue(cs.k1, -1);
  assert.match(e.message, /out of range/);
  assert.equal(e.allowed.min, 0);
  assert.equal(e.allowed.max, 1000);
  assert.ok(checkValue(cs.k1, NaN));
  assert.ok(checkValue(cs.Mt, 1), "exclusive maximum");
  assert.ok(checkValue(cs.rule_capacity, 1.5));
  assert.ok(checkValue(cs.H, [20, -1, 20, 20]));
  assert.equal(checkValue(cs.H, [20, 30, 20, 20]), null);
});

test("cross-field limits: Mt1 < Mt and the offset/width rule", () => {
  const lane = { Mt: 0.5, Mt1: 0.1, rule_offset: 0.5, rule_width: 5 };
  assert.equal(crossCheck("Mt1", 0.3, lane), null);
  const e = crossCheck("Mt1", 0.6, lane);
  assert.match(e.message, /below Mt/);
  assert.equal(e.allowed.max, 0.5);
  assert.ok(crossCheck("Mt", 0.05, lane));
  const lim = 5 * Math.sqrt(Math.log(2));
  assert.equal(crossCheck("rule_offset", lim * 0.99, lane), null);
  const o = crossCheck("rule_offset", lim * 1.01, lane);
  assert.ok(o && Math.abs(o.allowed.max - lim) < 1e-12);
  assert.ok(crossCheck("rule_width", 0.5, lane));
  assert.ok(crossCheck("record_rate", 20000, { dt: 1e-4, record_rate: 200 }));
});

test("getPath and sameValue", () => {
  assert.equal(getPath({ robot: { m: 10 } }, "robot.m"), 10);
  assert.equal(getPath({}, "robot.m"), undefined);
  assert.ok(sameValue(20, [20, 20, 20, 20]));
  assert.ok(!sameValue([20, 20, 20, 21], [20, 20, 20, 20]));
  assert.ok(sameValue(0.1 + 0.2, 0.3));
});
