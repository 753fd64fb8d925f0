// The Tune tab: start a sweep, study or robustness job on the current session's config, follow its rows as
// they finish (heatmap or line, trials or Pareto front, quantiles), cancel it, download its result, open a
// point as a lane of the session, apply a study's best parameters to a lane. Every string from the server or a
// file reaches the DOM through textContent or `new Option(text, value)`.

import { notify, errorText, guard } from "./toast.js";
import { download } from "./runs.js";
import { NOISE_FACTOR, noiseFields, plotView, pointsOf, specFromForm } from "../tune/model.js";
import { checkDisturbance } from "../disturbs.js";
import { createTunePlot } from "../tune/plot.js";
import { fmtNum } from "../format.js";

const POLL_MS = 400;

function h(tag, props = {}, ...kids) {
  const e = Object.assign(document.createElement(tag), props);
  e.append(...kids.filter((k) => k !== null && k !== undefined));
  return e;
}

function field(label, input) {
  return h("label", { className: "tune-field" }, h("span", { textContent: label }), input);
}

function paramRow(params, optional) {
  const name = h("select", {});
  if (optional) name.append(new Option("—", ""));
  for (const p of params) name.append(new Option(`${p.name} ${p.unit ? `[${p.unit}]` : ""}`, p.name));
  const low = h("input", { type: "number", step: "any", className: "num" });
  const high = h("input", { type: "number", step: "any", className: "num" });
  const steps = h("input", { type: "number", min: "1", max: "1000", value: "10", className: "num" });
  const log = h("input", { type: "checkbox" });
  const fill = () => {
    const p = params.find((q) => q.name === name.value);
    if (!p) return;
    const d = Array.isArray(p.default) ? p.default[0] : p.default;
    low.value = String(p.scale === "log" ? d / 10 : Math.max(p.minimum, d / 2));
    high.value = String(p.scale === "log" ? d * 10 : Math.min(p.maximum, d * 2));
    log.checked = p.scale === "log";
  };
  name.onchange = fill;
  for (const el of [low, high, steps]) el.addEventListener("keydown", (e) => e.stopPropagation());
  const axis = optional ? "2nd parameter" : "parameter";
  for (const [input, what] of [[name, axis], [low, `${axis}: low`], [high, `${axis}: high`], [steps, `${axis}: steps`]]) input.setAttribute("aria-label", what);
  const el = h("div", { className: "tune-param" }, name, low, high, steps, h("label", { className: "inline", title: "log steps" }, log, "log"));
  return { el, steps, low, high, log, fill, name, read: () => ({ name: name.value, low: low.value, high: high.value, steps: steps.value, log: log.checked }) };
}

/**
 * @param {HTMLElement} el
 * @param {{api:object, sid:()=>string, lanes:()=>object[], mayDiscard:(action:string, ok:string)=>Promise<boolean>}} io
 *   mayDiscard: the page's rule before a reset (opening a point as a lane restarts the session at t = 0)
 */
export function createTunePanel(el, io) {
  let options = null;
  let loading = null;
  let job = null;
  let rows = [];
  let timer = null;
  const kind = h("select", {}, new Option("sweep", "sweep"), new Option("study (Optuna)", "study"), new Option("robustness", "robust"));
  const lane = h("select", {});
  const metric = h("select", {});
  const metric2 = h("select", {});
  const limit = h("input", { type: "number", step: "any", placeholder: "none", className: "num" });
  const count = h("input", { type: "number", min: "1", value: "20", className: "num" });
  const seed = h("input", { type: "number", min: "0", value: "0", className: "num" });
  const noise = h("input", { type: "checkbox", title: `Sensor noise in every sample: the σ below times a factor drawn from U(${NOISE_FACTOR.join(", ")}), and a noise seed per sample drawn from the seed` });
  const sigmaBox = h("div", { className: "tune-sigma", id: "tune-sigma" });
  let sigmaFields = [];
  const progress = h("progress", { max: 1, value: 0 });
  const state = h("span", { className: "hint" });
  const info = h("p", { className: "hint tune-info" });
  const canvas = h("canvas", { className: "tune-plot" });
  const table = h("div", { className: "tune-table" });
  const plot = createTunePlot(canvas);
  const start = h("button", { className: "primary", textContent: "Start" });
  const cancel = h("button", { textContent: "Cancel", disabled: true });
  const saveJson = h("button", { className: "small", textContent: "result JSON", disabled: true });
  const saveCsv = h("button", { className: "small", textContent: "CSV", disabled: true });
  const applyBest = h("button", { className: "small", textContent: "apply best to lane", disabled: true });
  const form = h("div", { className: "tune-form" });
  const ids = { kind, lane, metric, metric2, limit, count, seed, noise, state, info, plot: canvas, summary: table, start, cancel, apply: applyBest };
  for (const [key, node] of Object.entries(ids)) node.id = `tune-${key}`;
  let rowsUi = [];
  const axesHint = h("div", { className: "hint", textContent: "parameter · low · high · steps · log" });
  const clickHint = h("p", { className: "hint", textContent: "Click a point to add it as a lane of this session." });

  function buildForm() {
    const params = options.parameters.filter((p) => p.type !== "integer" || p.scope === "lane");
    rowsUi = [paramRow(params, false), paramRow(params, true)];
    rowsUi.forEach((r, k) => (r.el.dataset.axis = String(k)));
    rowsUi[0].name.value = "lane.k1";
    rowsUi[0].fill();
    metric.replaceChildren(...options.metrics.map((m) => new Option(m, m)));
    metric2.replaceChildren(new Option("— (one objective)", ""), ...options.metrics.map((m) => new Option(m, m)));
    metric.value = "rms_e_p";
    form.replaceChildren(
      field("job", kind), field("lane", lane),
      axesHint, rowsUi[0].el, rowsUi[1].el,
      field("metric", metric), field("2nd objective (Pareto)", metric2), field("peak τ ≤ [N·m]", limit),
      field("trials / samples", count), field("seed", seed), field("sensor noise", noise), sigmaBox,
    );
    buildSigma();
    showKind();
  }

  /** One number per σ of the noise model (bounds, unit and default from the server's schema). */
  function buildSigma() {
    sigmaFields = noiseFields(options.noise_sigma || {});
    sigmaBox.replaceChildren(...sigmaFields.map((f) => {
      const input = h("input", { type: "number", step: "any", className: "num", id: `tune-noise-${f.name}`, name: f.name, value: String(f.value), title: f.description });
      if (Number.isFinite(f.min)) input.setAttribute("min", String(f.min));
      if (Number.isFinite(f.max)) input.setAttribute("max", String(f.max));
      input.addEventListener("keydown", (e) => e.stopPropagation());
      return field(`${f.label} [${f.unit}]`, input);
    }));
  }

  /** The chosen σ (null without noise); a value outside the model's bounds throws with what is allowed. */
  function readSigma() {
    if (!noise.checked) return null;
    const values = Object.fromEntries(sigmaFields.map((f) => [f.name, sigmaBox.querySelector(`[name="${f.name}"]`).valueAsNumber]));
    const problem = checkDisturbance({ fields: sigmaFields }, values);
    if (problem) throw new Error(`sensor noise ${problem}`);
    return values;
  }

  function showKind() {
    const k = kind.value;
    for (const r of rowsUi) r.el.hidden = k === "robust";
    axesHint.hidden = k === "robust";
    for (const r of rowsUi) r.steps.hidden = k !== "sweep";
    lane.parentElement.hidden = k === "robust";
    metric2.parentElement.hidden = limit.parentElement.hidden = k !== "study";
    count.parentElement.hidden = seed.parentElement.hidden = k === "sweep";
    noise.parentElement.hidden = k !== "robust";
    sigmaBox.hidden = k !== "robust" || !noise.checked;
  }

  function renderLanes() {
    const keep = lane.value;
    lane.replaceChildren(...io.lanes().map((l) => new Option(l.name, String(l.index))));
    if (keep && [...lane.options].some((o) => o.value === keep)) lane.value = keep;
  }

  function readSpec() {
    return specFromForm({
      kind: kind.value, lane: Number(lane.value || 0), params: rowsUi.map((r) => r.read()), metric: metric.value,
      metric2: metric2.value || null, limit: limit.value, trials: count.value, samples: count.value, seed: seed.value, noise: readSigma(),
      metrics: options.default_metrics,
    });
  }

  function redraw() {
    if (!job) return;
    clickHint.hidden = job.kind === "robust";
    const scale = plot.draw(plotView(job.spec, rows, metric.value, new Map(io.lanes().map((l) => [l.name, l.colour]))));
    const failed = rows.filter((r) => r.status === "diverged" || r.status === "invalid").length;
    info.textContent = `${rows.length} rows, ${failed} diverged or refused (crossed)` + (scale ? `; colour ${scale.log ? "log " : ""}${fmtNum(scale.range[0], 3)} … ${fmtNum(scale.range[1], 3)}` : "");
    renderSummary();
  }

  function renderSummary() {
    table.replaceChildren();
    const s = job.summary;
    if (!s) return;
    if (job.kind === "robust") {
      const m = metric.value;
      const head = h("tr", {}, h("th", { textContent: "lane" }), h("th", { textContent: "diverged" }));
      const qs = Object.keys(Object.values(s)[0]?.metrics?.[m]?.q || {});
      for (const q of qs) head.append(h("th", { textContent: `q${q}` }));
      const body = Object.entries(s).map(([name, v]) => {
        const tr = h("tr", {}, h("td", { textContent: name }), h("td", { textContent: `${v.diverged}/${v.samples}` }));
        for (const q of qs) tr.append(h("td", { textContent: fmtNum(v.metrics[m]?.q[q] ?? NaN, 3) }));
        return tr;
      });
      table.append(h("p", { className: "hint", textContent: `${m} over the samples that did not diverge` }), h("table", {}, head, ...body));
    } else if (job.kind === "study" && s.best) {
      const text = Object.entries(s.best.params).map(([k, v]) => `${k} = ${fmtNum(v, 4)}`).join(", ");
      table.append(h("p", { textContent: `best trial ${s.best.trial}: objective ${fmtNum(s.best.value, 4)} (${text})` }));
    } else if (job.kind === "study" && s.pareto) {
      table.append(h("p", { textContent: `Pareto front: trials ${s.pareto.join(", ")} (red)` }));
    }
  }

  async function poll() {
    const res = await io.api.tuneRows(job.id, rows.length);
    rows = rows.concat(res.rows);
    job = res.job;
    progress.max = job.total;
    progress.value = job.done;
    state.textContent = `${job.status}: ${job.done}/${job.total}` + (job.error ? ` (${job.error})` : "");
    redraw();
    const running = job.status === "running";
    cancel.disabled = !running;
    start.disabled = running;
    saveJson.disabled = saveCsv.disabled = running;
    applyBest.disabled = !(job.kind === "study" && job.summary?.best);
    if (running) timer = setTimeout(() => poll().catch(stop), POLL_MS);
    else timer = null;
  }

  function stop(e) {
    timer = null;
    start.disabled = false;
    notify("error", `Tuning: ${errorText(e)}`);
  }

  start.onclick = guard("Could not start the job", async () => {
    const spec = readSpec();
    if (pointsOf(spec) > options.max_points) throw new Error(`at most ${options.max_points} points`);
    clearTimeout(timer);
    job = await io.api.startTune({ spec, session: io.sid() });
    rows = [];
    await poll();
  });
  cancel.onclick = guard("Could not cancel", async () => io.api.cancelTune(job.id));
  saveJson.onclick = guard("Download failed", async () => download(await io.api.tuneResult(job.id, "json"), `tune-${job.id}.json`));
  saveCsv.onclick = guard("Download failed", async () => download(await io.api.tuneResult(job.id, "csv"), `tune-${job.id}.csv`));
  applyBest.onclick = guard("Could not apply", async () => {
    const j = Number(lane.value || 0);
    for (const [name, value] of Object.entries(job.summary.best.params)) {
      const [scope, ...path] = name.split(".");
      await io.api.patchParam(io.sid(), scope === "lane" ? { scope, lane: j, path: path.join("."), value } : { scope, path: path.join("."), value });
    }
    notify("ok", `Applied the best trial's parameters to lane ${j}.`);
  });
  canvas.addEventListener("click", guard("Could not open the point", async (e) => {
    if (!job || job.kind === "robust") return;
    const r = canvas.getBoundingClientRect();
    const index = plot.hit(e.clientX - r.left, e.clientY - r.top);
    if (index === null || !rows.some((row) => row.index === index)) return;
    if (!(await io.mayDiscard(`Add point ${index} as a lane`, "Add the lane"))) return;
    await io.api.openTuneRow(job.id, index, io.sid());
    notify("ok", `Point ${index} added as a lane (the session restarted).`);
  }));
  const file = h("input", { type: "file", accept: ".json,application/json", id: "tune-file" });
  file.setAttribute("aria-label", "Open a tuning result file");
  file.onchange = guard("Could not open the result", async () => {
    const f = file.files[0];
    if (!f) return;
    const text = await f.text();
    file.value = "";
    clearTimeout(timer);
    job = await io.api.openTuneResult(text);
    rows = [];
    await poll();
  });
  kind.onchange = showKind;
  noise.onchange = showKind;
  metric.onchange = redraw;

  el.append(
    h("section", { className: "runs-section" }, h("h3", { textContent: "Tune" }), form,
      h("div", { className: "tune-actions" }, start, cancel, progress, state)),
    h("section", { className: "runs-section" }, canvas, info,
      clickHint,
      table, h("div", { className: "tune-actions" }, saveJson, saveCsv, applyBest),
      h("label", { className: "hint" }, "Open a result file (sweep, study or robustness): ", file)),
  );

  return {
    /** Load the options (metrics, parameters) once; refresh the lane list. */
    async refresh() {
      if (!loading) {
        loading = io.api.tuneOptions().then(
          (o) => {
            options = o;
            buildForm();
          },
          (e) => form.replaceChildren(h("p", { className: "hint", textContent: `Tuning is unavailable: ${errorText(e)}` })),
        );
      }
      await loading;
      if (options) renderLanes();
    },
  };
}
