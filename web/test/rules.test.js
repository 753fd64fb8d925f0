// web/js/checks.js evaluates each cross-field rule as omr_core.params does: fixtures/rule_cases.json holds
// random values per rule with the Python verdict and allowed range (scripts/web_fixtures.py, run by pretest).
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { controlsFromSchema } from "../js/controls.js";
import { applyRule } from "../js/checks.js";

const read = (f) => JSON.parse(readFileSync(new URL(`./fixtures/${f}`, import.meta.url)));
const schema = read("schema.json");
const cases = read("rule_cases.json");
const rules = new Map(controlsFromSchema(schema).flatMap((c) => c.rules).map((r) => [r.name, r]));

const close = (a, b) => Math.abs(a - b) <= 1e-12 * Math.max(1, Math.abs(a), Math.abs(b));

test("every rule of the schema has cases, passing and failing", () => {
  for (const r of schema["x-rules"]) {
    assert.ok(cases.some((c) => c.rule === r.name && c.ok), r.name);
    assert.ok(cases.some((c) => c.rule === r.name && !c.ok), r.name);
  }
});

test("the page's verdict and allowed range equal omr_core.params' on every case", () => {
  for (const k of cases) {
    const hit = applyRule(rules.get(k.rule), k.subject, k.values);
    assert.equal(hit === null, k.ok, JSON.stringify(k));
    if (k.ok) continue;
    const { text, ...py } = k.allowed;
    assert.ok(text.length > 0);
    assert.deepEqual(Object.keys(hit.allowed).sort(), Object.keys(py).sort());
    for (const key of ["min", "max"]) assert.ok(close(hit.allowed[key], py[key]), `${k.rule} ${k.subject} ${key}: ${hit.allowed[key]} vs ${py[key]}`);
    assert.equal(hit.allowed.exclusive_min, py.exclusive_min);
    assert.equal(hit.allowed.exclusive_max, py.exclusive_max);
  }
});
