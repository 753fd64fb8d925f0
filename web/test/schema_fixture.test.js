// The real config schema (omr_core.config.config_schema(), written to fixtures/schema.json by `npm test`'s pretest
// step, so it cannot drift from the code) maps to
// the panel the issue asks for.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { controlsFromSchema, groupControls, checkValue } from "../js/controls.js";

const schema = JSON.parse(readFileSync(new URL("./fixtures/schema.json", import.meta.url)));
const controls = controlsFromSchema(schema);
const by = (scope, path) => controls.find((c) => c.scope === scope && c.path === path);

test("every group of the panel is present, in order", () => {
  const groups = groupControls(controls).map((g) => g.group);
  for (const g of ["robot", "outer loop", "inner loop", "fuzzy network", "preview", "uncertainty", "trajectory", "initial pose"]) {
    assert.ok(groups.includes(g), `missing group ${g}`);
  }
  assert.equal(groups[0], "robot");
});

test("lane parameters are per lane, scenario parameters shared", () => {
  for (const p of ["k1", "k2", "k3", "H", "Gamma_r", "Mt", "Mt1", "preview", "kappa", "D_min"]) assert.equal(by("lane", p)?.scope, "lane", p);
  for (const p of ["robot.m", "dt", "trajectory.amp_x", "uncertainty.scale", "initial_pose.X"]) assert.equal(by("scenario", p)?.scope, "scenario", p);
  assert.ok(!controls.some((c) => c.scope === "lane" && ["name", "colour", "controller"].includes(c.path)));
});

test("units, help, live flags and the log scale come from the annotations", () => {
  assert.equal(by("lane", "Gamma_r").log, true);
  assert.equal(by("lane", "k1").unit, "1/s");
  assert.ok(by("lane", "k1").help.length > 5);
  assert.equal(by("scenario", "dt").live, false);
  assert.equal(by("scenario", "robot.m").live, false);
  assert.equal(by("lane", "k1").live, true);
  assert.equal(by("lane", "H").kind, "vector");
  assert.equal(by("lane", "preview").kind, "bool");
  assert.equal(by("scenario", "uncertainty.reading").kind, "enum");
});

test("bounds refuse what the server refuses", () => {
  assert.ok(checkValue(by("lane", "k1"), 5000));
  assert.ok(checkValue(by("lane", "Mt"), 1));
  assert.ok(checkValue(by("lane", "Gamma_r"), 0));
  assert.equal(checkValue(by("lane", "Gamma_r"), 1e-6), null);
});
