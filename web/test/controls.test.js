// The panel's controls are the schema as sent: fixtures/schema.json is omr_core.config.config_schema(),
// written by `npm test`'s pretest step (scripts/web_fixtures.py), so these tests follow the code.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import {
  controlsFromSchema, groupControls, checkValue, crossCheck, toSlider, fromSlider, getPath, sameValue,
} from "../js/controls.js";

const schema = JSON.parse(readFileSync(new URL("./fixtures/schema.json", import.meta.url)));
const params = schema["x-parameters"];
const cs = controlsFromSchema({ version: 1, schema }); // the GET /api/schema answer
const by = (scope, path) => cs.find((c) => c.scope === scope && c.path === path);

test("every label, unit, live flag and slider span is the schema's entry", () => {
  for (const c of cs) {
    const p = params.find((q) => q.scope === c.scope && q.path === c.path);
    assert.equal(c.label, p.label, c.path);
    assert.equal(c.unit, p.unit, c.path);
    assert.equal(c.live, p.live, c.path);
    assert.equal(c.log, p.scale === "log", c.path);
    if (p.span) assert.deepEqual([c.sliderMin, c.sliderMax], p.span, c.path);
  }
  assert.equal(by("lane", "Gamma_r").label, "Γr");
  assert.equal(by("lane", "k1").max, 1000);
  assert.equal(by("lane", "k1").sliderMax, 30, "x-span narrows the slider, not the allowed range");
});

test("a label changed in the schema is the label shown (nothing overrides it in the page)", () => {
  const copy = structuredClone(schema);
  copy["x-parameters"].find((p) => p.path === "Gamma_r").label = "gamma-r weight";
  assert.equal(controlsFromSchema(copy).find((c) => c.path === "Gamma_r").label, "gamma-r weight");
});

test("groups come out in the order of x-groups, controls in schema order within a group", () => {
  const groups = groupControls(cs).map((g) => g.group);
  const order = schema["x-groups"].filter((g) => groups.includes(g));
  assert.deepEqual(groups, order);
  const reversed = { ...schema, "x-groups": [...schema["x-groups"]].reverse() };
  assert.deepEqual(groupControls(controlsFromSchema(reversed)).map((g) => g.group), [...order].reverse());
});

test("lane meta fields and kinds", () => {
  assert.ok(!cs.some((c) => c.scope === "lane" && ["name", "colour", "controller"].includes(c.path)));
  assert.equal(by("lane", "H").kind, "vector");
  assert.equal(by("lane", "H").length, 4);
  assert.equal(by("lane", "preview").kind, "bool");
  assert.equal(by("scenario", "uncertainty.reading").kind, "enum");
  assert.equal(by("lane", "rule_capacity").kind, "integer");
  assert.equal(by("scenario", "robot.m").exclusiveMin, true);
});

test("log slider spans the decades of its span and round-trips", () => {
  const g = by("lane", "Gamma_r");
  const mid = Math.sqrt(g.sliderMin * g.sliderMax);
  assert.equal(toSlider(g, mid), 500);
  const back = fromSlider(g, toSlider(g, 2e-4));
  assert.ok(Math.abs(Math.log10(back) - Math.log10(2e-4)) < 0.02);
});

test("checkValue refuses out-of-range, non-numbers and fractions for integers", () => {
  const k1 = by("lane", "k1");
  assert.equal(checkValue(k1, 3), null);
  const e = checkValue(k1, -1);
  assert.match(e.message, /out of range/);
  assert.deepEqual(e.allowed, { min: 0, max: 1000, exclusive_min: false, exclusive_max: false });
  assert.ok(checkValue(k1, NaN));
  assert.ok(checkValue(by("lane", "Mt"), 1), "exclusive maximum");
  assert.ok(checkValue(by("lane", "rule_capacity"), 1.5));
  assert.ok(checkValue(by("lane", "H"), [20, -1, 20, 20]));
  assert.equal(checkValue(by("lane", "H"), [20, 30, 20, 20]), null);
});

test("cross-field rules are the schema's x-rules, bounds included", () => {
  const lane = { Mt: 0.5, Mt1: 0.1, rule_offset: 0.5, rule_width: 5 };
  assert.equal(crossCheck(by("lane", "Mt1"), 0.3, lane), null);
  const e = crossCheck(by("lane", "Mt1"), 0.6, lane);
  assert.equal(e.message, schema["x-rules"].find((r) => r.name === "thresholds").text);
  assert.deepEqual(e.allowed, { min: 0, max: 0.5, exclusive_min: true, exclusive_max: true });
  const mt = crossCheck(by("lane", "Mt"), 0.05, lane);
  assert.deepEqual(mt.allowed, { min: 0.1, max: by("lane", "Mt").max, exclusive_min: true, exclusive_max: true });
  const lim = 5 * Math.sqrt(Math.log(2));
  assert.equal(crossCheck(by("lane", "rule_offset"), lim * 0.99, lane), null);
  const o = crossCheck(by("lane", "rule_offset"), lim * 1.01, lane);
  assert.ok(o && Math.abs(o.allowed.max - lim) < 1e-12);
  assert.ok(crossCheck(by("lane", "rule_width"), 0.5, lane));
  assert.ok(crossCheck(by("scenario", "record_rate"), 20000, { dt: 1e-4, record_rate: 200 }));
  assert.equal(crossCheck(by("lane", "k1"), 5, lane), null, "k1 is in no rule");
});

test("a rule the schema drops is not applied; one it adds is", () => {
  const copy = structuredClone(schema);
  copy["x-rules"] = [{ name: "k", kind: "less_than", scope: "lane", fields: ["k2", "k1"], text: "k2 below k1" }];
  const c = controlsFromSchema(copy);
  const lane = { k1: 3, k2: 2, Mt: 0.5, Mt1: 0.1 };
  assert.equal(crossCheck(c.find((x) => x.path === "Mt1"), 0.6, lane), null);
  const e = crossCheck(c.find((x) => x.path === "k2"), 4, lane);
  assert.equal(e.message, "k2 below k1");
  assert.deepEqual(e.allowed, { min: 0, max: 3, exclusive_min: false, exclusive_max: true });
});

test("getPath and sameValue", () => {
  assert.equal(getPath({ robot: { m: 10 } }, "robot.m"), 10);
  assert.equal(getPath({}, "robot.m"), undefined);
  assert.ok(sameValue(20, [20, 20, 20, 20]));
  assert.ok(!sameValue([20, 20, 20, 21], [20, 20, 20, 20]));
  assert.ok(sameValue(0.1 + 0.2, 0.3));
});
