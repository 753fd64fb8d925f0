// The Tune tab: start a sweep, study or robustness job on the current session's config over a metrics window
// (the preset's by default), with signal requirements as a study's constraints; follow its rows as they finish
// (heatmap with colour bar or line, trials with the best-so-far line or Pareto front, quantiles), read a point
// out on hover, sort the trial table, see parameter importance (the server's Optuna evaluator) and parallel
// coordinates; cancel, download the result, open a point as a lane of the session (asking first: it resets
// the run), apply a study's best parameters to a lane. Every string from the server or a file reaches the DOM
// through textContent or `new Option(text, value)`.

import { notify, errorText, guard, confirmReset } from "./toast.js";
import { download } from "./runs.js";
import { toDom } from "./export.js";
import { NOISE_FACTOR, noiseFields, plotView, pointsOf, specFromForm, trialTable, unitFor } from "../tune/model.js";
import { parallelTree } from "../tune/parallel.js";
import { checkDisturbance } from "../disturbs.js";
import { createTunePlot } from "../tune/plot.js";
import { fmtNum } from "../format.js";
import { fmtIn } from "../metricrows.js";

const POLL_MS = 400;
const TABLE_ROWS = 200; // trial table rows shown at most (sorted first)
const REQUIREMENTS = 3; // signal requirement rows (a study takes up to 4 constraints)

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
  const which = optional ? "second parameter" : "parameter";
  for (const [el, what] of [[name, which], [low, `${which}: low end`], [high, `${which}: high end`], [steps, `${which}: steps`]]) el.setAttribute("aria-label", what);
  const el = h("div", { className: "tune-param" }, name, low, high, steps, h("label", { className: "inline", title: "log steps" }, log, "log"));
  return { el, steps, low, high, log, fill, name, read: () => ({ name: name.value, low: low.value, high: high.value, steps: steps.value, log: log.checked }) };
}

/**
 * @param {HTMLElement} el
 * @param {{api:object, sid:()=>string, lanes:()=>object[], window:()=>({t0:number, label:string}|null)}} io
 *   window: the session's preset's metrics window after the start transient (null: none), the form's default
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
  const t0 = h("input", { type: "number", step: "any", min: "0", value: "0", className: "num" });
  const t1 = h("input", { type: "number", step: "any", min: "0", placeholder: "the end", className: "num" });
  const band = h("input", { type: "number", step: "any", min: "0", value: "1", className: "num", title: "Settling time settling_e_p: from the window's start until |e_p| stays within this band" });
  const windowHint = h("p", { className: "hint", id: "tune-window-hint" });
  let windowFor = undefined; // the preset window the form was last filled with
  const reqBox = h("div", { className: "tune-reqs", id: "tune-reqs" });
  let reqRows = [];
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
  const hover = h("p", { className: "hint tune-hover", id: "tune-hover", textContent: " " });
  const trials = h("div", { className: "tune-table tune-trials", id: "tune-trials" });
  const importance = h("div", { className: "tune-importance", id: "tune-importance" });
  const parallel = h("div", { className: "tune-parallel", id: "tune-parallel" });
  let sort = { key: "index", dir: 1 };
  let importanceFor = ""; // job id and metric the importance shown was computed for
  const plot = createTunePlot(canvas);
  const start = h("button", { className: "primary", textContent: "Start" });
  const cancel = h("button", { textContent: "Cancel", disabled: true });
  const saveJson = h("button", { className: "small", textContent: "result JSON", disabled: true });
  const saveCsv = h("button", { className: "small", textContent: "CSV", disabled: true });
  const applyBest = h("button", { className: "small", textContent: "apply best to lane", disabled: true });
  const form = h("div", { className: "tune-form" });
  const ids = { kind, lane, metric, metric2, t0, t1, band, count, seed, noise, state, info, plot: canvas, summary: table, start, cancel, apply: applyBest };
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
    for (const el of [t0, t1, band]) el.addEventListener("keydown", (e) => e.stopPropagation());
    buildRequirements();
    form.replaceChildren(
      field("job", kind), field("lane", lane),
      axesHint, rowsUi[0].el, rowsUi[1].el,
      field("metric", metric), field("2nd objective (Pareto)", metric2),
      field("metrics from t₀ [s]", t0), field("to t₁ [s]", t1), windowHint, field("settling band [mm]", band),
      reqBox,
      field("trials / samples", count), field("seed", seed), field("sensor noise", noise), sigmaBox,
    );
    buildSigma();
    showKind();
  }

  /** The unit a metric is read in (base unit from the server; "" when unknown). */
  const baseUnit = (m) => options.metric_units?.[m] ?? "";

  /** Signal requirements: up to REQUIREMENTS rows "metric ≤ limit", a study's constraints. */
  function buildRequirements() {
    reqRows = [...Array(REQUIREMENTS).keys()].map((k) => {
      const name = h("select", { id: `tune-req-${k}` }, new Option("—", ""), ...options.metrics.map((m) => new Option(m, m)));
      name.setAttribute("aria-label", `Requirement ${k + 1}: metric`);
      const limit = h("input", { type: "number", step: "any", placeholder: "limit", className: "num", id: `tune-req-limit-${k}` });
      limit.setAttribute("aria-label", `Requirement ${k + 1}: largest value`);
      limit.addEventListener("keydown", (e) => e.stopPropagation());
      const unit = h("span", { className: "hint" });
      name.onchange = () => (unit.textContent = name.value ? `[${baseUnit(name.value)}]` : "");
      return { el: h("div", { className: "tune-req" }, name, h("span", { textContent: "≤" }), limit, unit), name, limit, unit };
    });
    ["peak_tau", "max_e_p", "settling_e_p"].forEach((m, k) => {
      if (options.metrics.includes(m)) {
        reqRows[k].name.value = m;
        reqRows[k].name.onchange();
      }
    });
    reqBox.replaceChildren(
      h("div", { className: "hint", textContent: "Requirements (study constraints, over the window): metric ≤ limit, in the metric's unit; empty: none" }),
      ...reqRows.map((r) => r.el),
    );
  }

  /** The preset's window as the form's default, refilled when the session's preset changes. */
  function fillWindow() {
    const w = io.window?.() ?? null;
    const key = w ? w.t0 : null;
    if (windowFor === key) return;
    windowFor = key;
    t0.value = String(w ? w.t0 : 0);
    t1.value = "";
    windowHint.textContent = w ? `Scored from t = ${w.t0} s: the preset's window ${w.label}, as on the metrics card.` : "Scored over the whole run (this preset has no start-transient window).";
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
    metric2.parentElement.hidden = reqBox.hidden = k !== "study";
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
      metric2: metric2.value || null, requirements: reqRows.map((r) => ({ metric: r.name.value, limit: r.limit.value })),
      window: { t0: t0.value || 0, t1: t1.value, band: (band.valueAsNumber || 1) * 1e-3 },
      trials: count.value, samples: count.value, seed: seed.value, noise: readSigma(),
      metrics: [...options.default_metrics, "overshoot_e_x", "overshoot_e_y", "settling_e_p"].filter((m) => options.metrics.includes(m)),
    });
  }

  /** The unit the shown metric is read in, over the rows so far. */
  const shownUnit = (m) => unitFor(rows.map((r) => r.metrics[m]).filter(Number.isFinite), baseUnit(m));

  function redraw() {
    if (!job) return;
    clickHint.hidden = job.kind === "robust";
    const m = metric.value;
    const unit = shownUnit(m);
    const scale = plot.draw(plotView(job.spec, rows, m, new Map(io.lanes().map((l) => [l.name, l.colour])), unit));
    const failed = rows.filter((r) => r.status === "diverged" || r.status === "invalid").length;
    const w = job.spec.window;
    const span = w ? `; scored over t ∈ [${w.t0}, ${w.t1 ?? "end"}] s` : "";
    info.textContent = `${rows.length} rows, ${failed} diverged or refused (crossed)${span}` + (scale ? `; colour: ${m} ${scale.log ? "(log) " : ""}${fmtIn(scale.range[0], unit)} … ${fmtIn(scale.range[1], unit)} ${unit.label}` : "");
    renderSummary();
    renderTrials();
    renderParallel(m, unit);
  }

  /** The trial table: every parameter and metric, sorted by a clicked column; a click on a row opens it. */
  function renderTrials() {
    const t = trialTable(job.spec, rows, sort);
    const units = new Map(t.columns.filter((c) => c.metric).map((c) => [c.key, shownUnit(c.metric)]));
    const head = h("tr", {}, ...t.columns.map((c) => {
      const u = units.get(c.key);
      const b = h("button", { className: "linklike", textContent: `${c.label}${u?.label ? ` [${u.label}]` : ""}${sort.key === c.key ? (sort.dir > 0 ? " ▲" : " ▼") : ""}` });
      b.onclick = () => {
        sort = { key: c.key, dir: sort.key === c.key ? -sort.dir : 1 };
        renderTrials();
      };
      const th = h("th", { scope: "col" }, b);
      th.setAttribute("aria-sort", sort.key === c.key ? (sort.dir > 0 ? "ascending" : "descending") : "none");
      return th;
    }));
    const opens = job.kind !== "robust";
    const body = t.rows.slice(0, TABLE_ROWS).map((r) => {
      const tr = h("tr", {}, ...t.columns.map((c) => {
        const v = t.value(r, c.key);
        const u = units.get(c.key);
        return h("td", { textContent: typeof v === "number" ? (u ? fmtIn(v, u) : fmtNum(v, 4)) : String(v ?? "") });
      }));
      if (opens) {
        tr.tabIndex = 0;
        tr.title = "Open this point as a lane of the session";
        tr.onclick = () => openPoint(r.index);
        tr.onkeydown = (e) => e.key === "Enter" && openPoint(r.index);
      }
      return tr;
    });
    const note = t.rows.length > TABLE_ROWS ? `; the first ${TABLE_ROWS} shown` : "";
    trials.replaceChildren(
      h("p", { className: "hint", textContent: `${t.rows.length} rows${note}; click a heading to sort${opens ? ", a row to open it as a lane" : ""}` }),
      h("table", {}, h("thead", {}, head), h("tbody", {}, ...body)),
    );
  }

  function renderParallel(m, unit) {
    const width = Math.max(280, Math.round(parallel.clientWidth || 340));
    const tree = parallelTree(job.spec, rows, m, { width, height: 240, unit });
    parallel.replaceChildren(...(tree ? [h("h4", { textContent: "Parallel coordinates" }), toDom(tree)] : []));
  }

  /** Parameter importance for the shown metric (the server's Optuna evaluator), once a job has finished. */
  async function renderImportance() {
    const key = `${job.id} ${metric.value}`;
    if (job.status === "running" || importanceFor === key) return;
    importanceFor = key;
    const need = options.importance_min_rows ?? 10;
    const finished = rows.filter((r) => Number.isFinite(r.metrics[metric.value])).length;
    if (finished < need) {
      importance.replaceChildren(h("p", { className: "hint", textContent: `Parameter importance needs ${need} finished rows (this job has ${finished}).` }));
      return;
    }
    try {
      const res = await io.api.tuneImportance(job.id, metric.value, asker());
      importance.replaceChildren(
        h("h4", { textContent: `Parameter importance for ${res.metric} (${res.lane}, ${res.trials} rows)` }),
        h("p", { className: "hint", textContent: "Optuna's PED-ANOVA: how much each parameter matters for reaching the best 10 %." }),
        ...Object.entries(res.importances).map(([name, f]) => {
          const bar = h("meter", { min: 0, max: 1, value: f });
          bar.setAttribute("aria-label", `importance of ${name}`);
          return h("div", { className: "tune-imp" }, h("span", { textContent: name }), bar, h("span", { textContent: `${(100 * f).toFixed(1)} %` }));
        }),
      );
    } catch (e) {
      importance.replaceChildren(h("p", { className: "hint", textContent: `Parameter importance: ${errorText(e)}` }));
    }
  }

  /** Open a sweep or study point as a lane: it resets the run, so ask first. */
  const openPoint = guard("Could not open the point", async (index) => {
    if (!job || job.kind === "robust" || !rows.some((row) => row.index === index)) return;
    const question = `Add point ${index} as a lane? Adding a lane restarts the run at t = 0 for all lanes; the recorded changes are lost.`;
    if (!(await confirmReset(question, "Add the lane and reset"))) return;
    await io.api.openTuneRow(job.id, index, io.sid());
    notify("ok", `Point ${index} added as a lane (the session restarted).`);
  });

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

  /** The session the shown job belongs to (it may have been started before the page changed session). */
  const asker = () => job?.session ?? io.sid();

  async function poll() {
    const res = await io.api.tuneRows(job.id, rows.length, asker());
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
    else {
      timer = null;
      renderImportance();
    }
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
    importance.replaceChildren();
    await poll();
  });
  cancel.onclick = guard("Could not cancel", async () => io.api.cancelTune(job.id, asker()));
  saveJson.onclick = guard("Download failed", async () => download(await io.api.tuneResult(job.id, "json", asker()), `tune-${job.id}.json`));
  saveCsv.onclick = guard("Download failed", async () => download(await io.api.tuneResult(job.id, "csv", asker()), `tune-${job.id}.csv`));
  applyBest.onclick = guard("Could not apply", async () => {
    const j = Number(lane.value || 0);
    for (const [name, value] of Object.entries(job.summary.best.params)) {
      const [scope, ...path] = name.split(".");
      await io.api.patchParam(io.sid(), scope === "lane" ? { scope, lane: j, path: path.join("."), value } : { scope, path: path.join("."), value });
    }
    notify("ok", `Applied the best trial's parameters to lane ${j}.`);
  });
  const rowAt = (e) => {
    const r = canvas.getBoundingClientRect();
    const index = plot.hit(e.clientX - r.left, e.clientY - r.top);
    return index === null ? null : rows.find((row) => row.index === index) ?? null;
  };
  canvas.addEventListener("click", (e) => {
    const row = job && job.kind !== "robust" ? rowAt(e) : null;
    if (row) openPoint(row.index);
  });
  canvas.addEventListener("mousemove", (e) => {
    const row = job ? rowAt(e) : null;
    hover.textContent = row ? readOut(row) : " ";
  });
  canvas.addEventListener("mouseleave", () => (hover.textContent = " "));

  /** A row as one line: its parameters, status and the shown metric in its unit. */
  function readOut(row) {
    const m = metric.value;
    const u = shownUnit(m);
    const params = Object.entries(row.params).map(([k, v]) => `${k} = ${fmtNum(v, 4)}`).join(", ");
    const v = row.metrics[m];
    const value = Number.isFinite(v) ? `${m} = ${fmtIn(v, u)} ${u.label}`.trim() : `${m}: ${row.status}`;
    return `${job.kind === "study" ? "trial" : job.kind === "robust" ? `sample (${row.lane})` : "point"} ${row.index}: ${params} → ${value}`;
  }
  const file = h("input", { type: "file", accept: ".json,application/json", id: "tune-file" });
  file.setAttribute("aria-label", "Open a tuning result file");
  file.onchange = guard("Could not open the result", async () => {
    const f = file.files[0];
    if (!f) return;
    const text = await f.text();
    file.value = "";
    clearTimeout(timer);
    job = await io.api.openTuneResult(text, io.sid());
    rows = [];
    importance.replaceChildren();
    await poll();
  });
  kind.onchange = showKind;
  noise.onchange = showKind;
  metric.onchange = () => {
    redraw();
    if (job && job.status !== "running") renderImportance();
  };

  el.append(
    h("section", { className: "runs-section" }, h("h3", { textContent: "Tune" }), form,
      h("div", { className: "tune-actions" }, start, cancel, progress, state)),
    h("section", { className: "runs-section" }, canvas, hover, info,
      clickHint,
      table, h("div", { className: "tune-actions" }, saveJson, saveCsv, applyBest),
      trials, importance, parallel,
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
      if (options) {
        renderLanes();
        fillWindow();
      }
    },
  };
}
