import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { bestSoFar, colourScale, extent, noiseFields, paretoFront, plotView, pointsOf, specFromForm, sweepGrid, trialTable, unitFor } from "../js/tune/model.js";
import { parallelTree } from "../js/tune/parallel.js";
import { checkDisturbance } from "../js/disturbs.js";

const form = {
  kind: "sweep", lane: 1, metric: "rms_e_p", metrics: ["effort"],
  params: [{ name: "lane.k1", low: "1", high: "9", steps: "3", log: false }, { name: "lane.H", low: "5", high: "50", steps: "2", log: true }, { name: "" }],
};

test("a sweep form becomes a SweepSpec with the chosen metric first", () => {
  const spec = specFromForm(form);
  assert.deepEqual(spec.axes[1], { name: "lane.H", low: 5, high: 50, scale: "log", steps: 2 });
  assert.deepEqual(spec.metrics, ["rms_e_p", "effort"]);
  assert.equal(pointsOf(spec), 6);
});

test("a study with two objectives is a Pareto study; signal requirements with a limit are constraints", () => {
  const requirements = [{ metric: "peak_tau", limit: "60" }, { metric: "settling_e_p", limit: "2" }, { metric: "max_e_p", limit: "" }, { metric: "", limit: "1" }];
  const spec = specFromForm({ ...form, kind: "study", metric2: "effort", requirements, trials: "20" });
  assert.equal(spec.pareto, true);
  assert.deepEqual(spec.constraints, [{ metric: "peak_tau", limit: 60 }, { metric: "settling_e_p", limit: 2 }]);
  assert.deepEqual(spec.metrics, ["rms_e_p", "effort", "peak_tau", "settling_e_p"]);
  assert.equal(spec.params[0].steps, undefined);
  assert.equal(pointsOf(spec), 20);
  assert.deepEqual(specFromForm({ ...form, kind: "study", trials: 4 }).constraints, []);
});

test("every job carries the form's metrics window; an empty end is the horizon", () => {
  for (const kind of ["sweep", "study", "robust"]) {
    const spec = specFromForm({ ...form, kind, trials: 4, samples: 2, window: { t0: "3", t1: "", band: 0.0005 } });
    assert.deepEqual(spec.window, { t0: 3, t1: null, band: 0.0005 });
  }
  assert.deepEqual(specFromForm({ ...form, window: { t0: "1", t1: "5" } }).window, { t0: 1, t1: 5, band: 1e-3 });
});

test("the best so far is the running minimum in trial order, skipping failed trials", () => {
  const pts = [{ x: 2, y: 5 }, { x: 0, y: NaN }, { x: 1, y: 7 }, { x: 3, y: 6 }, { x: 4, y: 1 }];
  assert.deepEqual(bestSoFar(pts), [{ x: 1, y: 7 }, { x: 2, y: 5 }, { x: 3, y: 5 }, { x: 4, y: 1 }]);
  const study = { kind: "study", objectives: [{ metric: "rms_e_p" }], pareto: false, params: [] };
  const rows = [{ index: 0, values: [2e-4], metrics: {} }, { index: 1, values: [1e-4], metrics: {} }];
  const v = plotView(study, rows, "rms_e_p", new Map(), { label: "mm", factor: 1e-3 });
  assert.equal(v.best, true);
  assert.equal(v.yName, "rms_e_p [mm]");
  assert.deepEqual(v.points.map((p) => +p.y.toFixed(9)), [0.2, 0.1]);
});

test("the trial table has every parameter and metric and sorts with missing numbers last", () => {
  const spec = { ...specFromForm(form), metrics: ["rms_e_p", "effort"] };
  const rows = [
    { index: 0, params: { "lane.k1": 1, "lane.H": 5 }, status: "finished", metrics: { rms_e_p: 3, effort: 1 } },
    { index: 1, params: { "lane.k1": 1, "lane.H": 50 }, status: "diverged", metrics: { rms_e_p: null, effort: null } },
    { index: 2, params: { "lane.k1": 9, "lane.H": 5 }, status: "finished", metrics: { rms_e_p: 1, effort: 2 } },
  ];
  const up = trialTable(spec, rows, { key: "m:rms_e_p", dir: 1 });
  assert.deepEqual(up.columns.map((c) => c.label), ["point", "status", "lane.k1", "lane.H", "rms_e_p", "effort"]);
  assert.deepEqual(up.rows.map((r) => r.index), [2, 0, 1]);
  assert.deepEqual(trialTable(spec, rows, { key: "m:rms_e_p", dir: -1 }).rows.map((r) => r.index), [0, 2, 1]);
  assert.deepEqual(trialTable(spec, rows, { key: "p:lane.H", dir: -1 }).rows.map((r) => r.index), [1, 0, 2]);
  assert.ok(Number.isNaN(up.value(rows[1], "m:effort")));
  const study = trialTable({ kind: "study", params: [{ name: "lane.k1" }], metrics: ["rms_e_p"] }, [], undefined);
  assert.deepEqual(study.columns.map((c) => c.key), ["index", "status", "p:lane.k1", "value", "m:rms_e_p"]);
});

test("metric units: metres read in mm, ratios in per cent", () => {
  assert.deepEqual(unitFor([6e-5, 2e-4], "m"), { label: "µm", factor: 1e-6 });
  assert.deepEqual(unitFor([0.06, 0.2], "m"), { label: "mm", factor: 1e-3 });
  assert.deepEqual(unitFor([0.1], "1"), { label: "%", factor: 0.01 });
  assert.deepEqual(unitFor([3], "s"), { label: "s", factor: 1 });
});

test("parallel coordinates: an axis per parameter and the metric, a line per finished row, the best in red, text as text", () => {
  const spec = specFromForm(form);
  const rows = [
    { index: 0, params: { "lane.k1": 1, "lane.H": 5 }, status: "finished", metrics: { rms_e_p: 3e-3 } },
    { index: 1, params: { "lane.k1": 5, "lane.H": 50 }, status: "diverged", metrics: { rms_e_p: null } },
    { index: 2, params: { "lane.k1": 9, "lane.H": 50 }, status: "finished", metrics: { rms_e_p: 1e-3 } },
  ];
  const tree = parallelTree(spec, rows, "rms_e_p", { width: 400, height: 240, unit: { label: "mm", factor: 1e-3 } });
  const all = [];
  const walk = (n) => (all.push(n), (n.children || []).forEach(walk));
  walk(tree);
  const lines = all.filter((n) => n.tag === "polyline");
  assert.equal(lines.length, 2);
  assert.equal(lines.at(-1).attrs.stroke, "#b3261e", "the best (index 2) is drawn last, in red");
  assert.equal(lines.at(-1).attrs.points.split(" ").length, 3);
  const texts = all.filter((n) => n.tag === "text").map((n) => n.text);
  assert.ok(texts.includes("lane.k1") && texts.includes("rms_e_p [mm]") && texts.includes("3") && texts.includes("1"));
  assert.ok(all.every((n) => !("innerHTML" in n)));
  assert.equal(parallelTree(spec, [rows[1]], "rms_e_p", { width: 400, height: 240 }), null);
  const few = parallelTree(spec, rows, "rms_e_p", { width: 400, height: 240, max: 1, unit: { label: "mm", factor: 1e-3 } });
  const caption = few.children.filter((n) => n.tag === "text").at(-1).text;
  assert.ok(caption.startsWith("the 1 best of 2 rows; red: the best (1 mm)"), caption);
  assert.equal(few.children.filter((n) => n.tag === "polyline").length, 1);
});

test("sweep rows land in their grid cells; diverged cells keep no number", () => {
  const spec = specFromForm(form);
  const rows = [
    { index: 5, params: { "lane.k1": 9, "lane.H": 50 }, status: "finished", metrics: { rms_e_p: 0.5 } },
    { index: 1, params: { "lane.k1": 1, "lane.H": 50 }, status: "diverged", metrics: { rms_e_p: null } },
  ];
  const g = sweepGrid(spec, rows, "rms_e_p");
  assert.equal(g.nx, 3);
  assert.equal(g.ny, 2);
  assert.equal(g.value[5], 0.5);
  assert.ok(Number.isNaN(g.value[1]));
  assert.equal(g.status[1], "diverged");
  assert.equal(g.status[0], "pending");
  assert.deepEqual([g.x[2], g.y[1]], [9, 50]);
});

test("colour scales go log over decades and clamp outside their range", () => {
  const s = colourScale(1e-4, 1e-1);
  assert.equal(s.log, true);
  assert.equal(s.colour(1e-4), "rgb(68, 1, 84)");
  assert.equal(s.colour(1), "rgb(253, 231, 37)");
  assert.equal(colourScale(1, 2).log, false);
  assert.deepEqual(extent([NaN, 3, 1]), [1, 3]);
  assert.equal(extent([NaN]), null);
});

test("the Pareto front keeps exactly the non-dominated trials", () => {
  const pts = [
    { trial: 0, values: [1, 5] }, { trial: 1, values: [2, 2] }, { trial: 2, values: [3, 3] },
    { trial: 3, values: [5, 1] }, { trial: 4, values: null },
  ];
  assert.deepEqual(paretoFront(pts), [0, 1, 3]);
});

test("the plot view follows the job: heatmap, line, Pareto front, trials, samples in lane colours", () => {
  const sweep2 = specFromForm(form);
  assert.equal(plotView(sweep2, [], "rms_e_p").type, "heatmap");
  const sweep1 = specFromForm({ ...form, params: [form.params[0]] });
  const line = plotView(sweep1, [{ index: 0, params: { "lane.k1": 1 }, status: "diverged", metrics: { rms_e_p: null } }], "rms_e_p");
  assert.equal(line.type, "line");
  assert.ok(Number.isNaN(line.points[0].y));
  const trials = [
    { index: 0, trial: 0, values: [2, 1], metrics: {} }, { index: 1, trial: 1, values: [1, 2], metrics: {} },
    { index: 2, trial: 2, values: [3, 3], metrics: {} }, { index: 3, trial: 3, values: null, status: "diverged", metrics: {} },
  ];
  const pareto = plotView(specFromForm({ ...form, kind: "study", metric2: "effort", trials: 4 }), trials, "rms_e_p");
  assert.deepEqual(pareto.points.map((p) => p.highlight), [true, true, false]);
  const single = plotView(specFromForm({ ...form, kind: "study", trials: 4 }), trials, "rms_e_p");
  assert.deepEqual(single.points.map((p) => p.highlight), [false, true, false, false]);
  const robust = plotView({ kind: "robust" }, [{ index: 0, lane: "SMC", metrics: { rms_e_p: 1 } }], "rms_e_p", new Map([["SMC", "#123456"]]));
  assert.equal(robust.points[0].colour, "#123456");
});

test("a robustness form with sensor noise asks for the noise draw (its σ, factor range, a seed per sample)", () => {
  const plain = specFromForm({ ...form, kind: "robust", samples: "8", seed: "3", noise: null });
  assert.equal(plain.noise, undefined);
  const sigma = { pose: 0.002, heading: 0.004, omega: 0.1 };
  const noisy = specFromForm({ ...form, kind: "robust", samples: "8", seed: "3", noise: sigma });
  assert.deepEqual(noisy.noise, { sigma, low: 0.5, high: 2 });
  assert.notEqual(noisy.noise.sigma, sigma); // a copy: the form's object is not the spec's
  assert.equal(noisy.seed, 3);
});

test("the noise σ fields come from the Noise model's schema (bounds, units, defaults), its seed left out", () => {
  const schema = JSON.parse(readFileSync(new URL("./fixtures/schema.json", import.meta.url))).$defs.Noise;
  const fields = noiseFields(schema);
  assert.deepEqual(fields.map((f) => f.name), ["pose", "heading", "omega"]);
  const omega = fields.find((f) => f.name === "omega");
  assert.deepEqual([omega.min, omega.max, omega.unit, omega.value], [0, 100, "rad/s", 0.05]);
  assert.match(checkDisturbance({ fields }, { pose: 0.9, heading: 0, omega: 0 }), /σ of X, Y: 0\.9 is outside \[0, 0\.5\] m/);
});
