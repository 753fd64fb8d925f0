import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { colourScale, extent, noiseFields, paretoFront, plotView, pointsOf, specFromForm, sweepGrid } from "../js/tune/model.js";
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

test("a study with two objectives is a Pareto study; a peak-torque limit is a constraint", () => {
  const spec = specFromForm({ ...form, kind: "study", metric2: "effort", limit: "60", trials: "20" });
  assert.equal(spec.pareto, true);
  assert.deepEqual(spec.constraints, [{ metric: "peak_tau", limit: 60 }]);
  assert.equal(spec.params[0].steps, undefined);
  assert.equal(pointsOf(spec), 20);
  assert.deepEqual(specFromForm({ ...form, kind: "study", limit: "", trials: 4 }).constraints, []);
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
