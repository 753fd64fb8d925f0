// Hand it out, part 2: a one-click report (one self-contained HTML file that leads with the headline: the
// metrics over the preset's window with units and the ratio against the first lane, then every chart drawn
// anew as SVG at a readable size, the whole run's metrics, configuration, events, and the run JSON embedded so
// it can be imported and replayed), importing such a report, and comparing a saved run with the live one over
// the same window.

import { h, saveBlob } from "./dom.js";
import { drawnCharts, redrawnSvg } from "./export.js";
import { scriptJson, compareRows, metricsTable, windowText } from "../teach/report.js";
import { overlayFromRecord } from "./runs.js";
import { notify, errorText } from "./toast.js";
import { watchOk } from "./role.js";
import { fmtNum } from "../format.js";
import { disturbanceText } from "../disturbs.js";
import { fmtIn, fmtRatio } from "../metricrows.js";
import { windowMetrics } from "../winmetrics.js";
import { createRing } from "../ring.js";

/** Sizes of the charts drawn for the report [px]: time charts wide and short, the XY paths near square. */
export const REPORT_SIZE = { time: { width: 900, height: 300 }, xy: { width: 640, height: 480 } };

const CSS = "body{font:15px system-ui,sans-serif;margin:24px;color:#16181d;max-width:1200px}"
  + "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccd;padding:3px 8px;font-size:14px;text-align:right}"
  + "th:first-child,td:first-child{text-align:left}pre{background:#f4f5f7;padding:8px;font-size:14px;overflow:auto;max-height:480px}"
  + "svg{max-width:100%;height:auto;border:1px solid #ccd;margin:6px 0;display:block}.legend span{margin-right:14px;font-weight:600}"
  + ".note{color:#4a4f59;font-size:14px}";
const nextFrame = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));

/**
 * Every chart (the XY card's and each pane's) drawn anew for the report, time charts from `t0` on:
 * [{name, svg, series}], drawing all panes at once over the whole run while it reads their data.
 */
async function reportCharts(t0) {
  const charts = document.getElementById("charts");
  const grid = charts.classList.contains("grid");
  if (!grid) document.getElementById("btn-grid").click();
  const span = document.getElementById("window"); // the time charts' window: "all" while the report reads them
  const keep = span.value;
  const setSpan = (v) => ((span.value = v), span.dispatchEvent(new Event("change", { bubbles: true })));
  setSpan("0");
  await nextFrame();
  await new Promise((r) => setTimeout(r, 250)); // one chart batch (≥ 60-100 ms apart) after the resize
  const panes = [{ name: "XY paths", el: document.getElementById("xy-card") }];
  for (const pane of charts.querySelectorAll(".chart-pane")) {
    const tab = document.querySelector(`[data-tabs="charts"] [data-tab="${pane.dataset.pane}"]`);
    panes.push({ name: tab?.textContent.trim() || pane.dataset.pane, el: pane });
  }
  const out = [];
  for (const { name, el } of panes) {
    drawnCharts(el).forEach((u, k) => {
      const size = u.mode === 2 ? REPORT_SIZE.xy : REPORT_SIZE.time;
      const title = `${name}${u.axes[1]?.label ? `: ${u.axes[1].label}` : ""}`;
      out.push({ name, ...redrawnSvg(u, title, size, u.mode === 2 ? -Infinity : t0, `plot${out.length}-${k}`) });
    });
  }
  setSpan(keep);
  if (!grid) document.getElementById("btn-grid").click();
  return out;
}

function table(head, rows) {
  return h("table", {}, h("thead", {}, h("tr", {}, ...head.map((x) => h("th", { textContent: x })))),
    h("tbody", {}, ...rows.map((r) => h("tr", {}, ...r.map((x) => h("td", { textContent: String(x) }))))));
}

/**
 * The report document's HTML text, built with DOM nodes.
 * @param {object} run the exported run record
 * @param {{name:string, svg:SVGElement, series:{label:string, stroke:string}[]}[]} charts drawn for the report
 * @param {{text:string, lanes:{name:string, metrics:object}[]}} headline the metrics over the headline
 *   window (its text, e.g. "t ∈ [3, 25.13] s, the preset's window after the start transient")
 * @param {object[]} catalogue the metric catalogue (GET /api/schema `metrics`): the tables' rows and units
 */
export function reportHtml(run, charts, headline, catalogue, when = new Date()) {
  const doc = document.implementation.createHTMLDocument(`Run report: ${run.config?.preset || "custom"}`);
  const meta = doc.createElement("meta");
  meta.setAttribute("http-equiv", "Content-Security-Policy");
  meta.setAttribute("content", "default-src 'none'; img-src data:; style-src 'unsafe-inline'");
  const cs = doc.createElement("meta");
  cs.setAttribute("charset", "utf-8");
  doc.head.prepend(cs, meta);
  const lanes = run.lanes || [];
  const events = run.events || [];
  const disturbances = run.disturbances || [];
  const laneName = (j) => lanes[j]?.name ?? `lane ${j}`;
  const head = metricsTable(headline.lanes, catalogue);
  const whole = metricsTable(lanes.map((l) => ({ name: l.name, metrics: l.metrics })), catalogue);
  const T = (run.steps ?? 0) * (run.config?.scenario?.dt ?? 0);
  const body = [
    h("h1", { textContent: `Run report: ${run.config?.preset || "custom configuration"}` }),
    h("p", { textContent: `Made ${when.toISOString()} · ${run.steps} steps of dt = ${run.config?.scenario?.dt} s · digest ${String(run.digest).slice(0, 16)}… · lanes: ${lanes.map((l) => `${l.name} (${l.controller}, ${l.status})`).join(", ")}` }),
    h("h2", { id: "headline", textContent: `Headline: metrics over ${headline.text}` }),
    table(head.head, head.rows),
    h("p", { className: "note", textContent: `From the recorded samples, as on the dashboard's metrics card; the ratio columns divide by ${lanes[0]?.name ?? "the first lane"} (“1/50”: 50 times smaller).` }),
    h("h2", { textContent: "Charts" }),
    ...charts.flatMap((c) => [
      h("h3", { textContent: c.name }), c.svg,
      h("p", { className: "legend" }, ...c.series.map((srs) => {
        const span = h("span", { textContent: `— ${srs.label}` });
        span.style.color = srs.stroke;
        return span;
      })),
    ]),
    h("h2", { textContent: `Metrics over the whole run, ${windowText(0, T)}` }),
    table(whole.head, whole.rows),
    h("p", { className: "note", textContent: "The server's figures, exact at the full rate; the start transient dominates them." }),
    h("h2", { textContent: `Events (${events.length})` }),
    table(["step", "scope", "path", "old", "new", "note"], events.map((e) => [e.step, e.scope, e.path, JSON.stringify(e.old), JSON.stringify(e.new), e.kind === "restart" ? "lane restarted" : e.drag ? "during a drag" : ""])),
    h("h2", { textContent: `Disturbances (${disturbances.length})` }),
    table(["step", "t [s]", "lanes", "disturbance", "scheduled"], disturbances.map((d) => [
      d.step, fmtNum(d.step * (run.config?.scenario?.dt ?? 0), 6), d.lanes.map(laneName).join(", "), disturbanceText(d.disturbance), d.scheduled ? "yes" : "no",
    ])),
    h("h2", { textContent: "Configuration" }),
    h("pre", { textContent: JSON.stringify(run.config, null, 1) }),
    h("p", { textContent: "Replay: in the dashboard, Runs → “Import a report” re-simulates the run embedded in this file and checks its digest." }),
  ];
  doc.body.append(...body.map((n) => doc.importNode(n, true)));
  const data = doc.createElement("script");
  data.type = "application/json";
  data.id = "omr-run";
  data.textContent = scriptJson(run);
  doc.body.append(data);
  // The style goes in as text: a <style> element built here would be applied under the page's CSP (refused).
  return `<!doctype html>\n${doc.documentElement.outerHTML.replace("</head>", `<style>${CSS}</style></head>`)}`;
}

const RUN_TAG = '<script type="application/json" id="omr-run">';

/** The run record embedded in a report (or the text itself when it is a run JSON file). */
export function runFromReport(text) {
  if (/^\s*\{/.test(text)) return text;
  // The block reportHtml writes; its JSON escapes every "<", so the first "</script" after it ends it.
  const open = text.indexOf(RUN_TAG);
  const close = open < 0 ? -1 : text.indexOf("</script", open + RUN_TAG.length);
  if (close < 0) throw new Error("this file is neither a run JSON nor a report with an embedded run");
  return text.slice(open + RUN_TAG.length, close);
}

/** A ring (ring.js) over a saved run record's samples, so the page's window metrics read it like the live one. */
function ringOf(record) {
  const cols = record.samples || {};
  const names = Object.keys(cols);
  const ring = createRing(names.length ? names : ["t"], Math.max(1, cols.t?.length ?? 0));
  ring.push(cols, "t");
  return ring;
}

/**
 * @param {HTMLElement} el the share panel
 * @param {{api:object, sid:()=>string, lanes:()=>object[], setOverlay:(o:object|null)=>void,
 *          join:(sid:string, replay:object)=>void, maxBytes:()=>number, canControl:()=>boolean,
 *          ring:()=>object|null, window:()=>({t0:number, label:string}|null), now:()=>number}} io
 *   ring: the live samples; window: the preset's metrics window after the start transient (null: none); now:
 *   the run's time [s]
 */
export function createReportPanel(el, io) {
  /** The headline window [t0, now]: the preset's once the run is past its start, else the run so far. */
  function headlineWindow() {
    const w = io.window();
    const now = io.now();
    if (w && now > w.t0) return { t0: w.t0, t1: now, why: `the preset's window ${w.label}` };
    return { t0: 0, t1: now, why: w ? `the run so far (it has not reached the preset's window t ≥ ${w.t0} s)` : "the run so far" };
  }

  /** Each lane's metrics over [t0, t1] from a ring, as the metrics card computes them. */
  function windowed(ring, lanes, t0, t1) {
    return lanes.map((l, j) => {
      const stop = l.status === "diverged" && Number.isFinite(l.diverged_at) ? Math.min(t1, l.diverged_at) : t1;
      return { name: l.name, metrics: ring ? windowMetrics(io.catalogue(), ring, l.index ?? j, t0, stop, l.down || []) : {} };
    });
  }

  const make = watchOk(h("button", { className: "primary", id: "btn-report", textContent: "make report (HTML)" })); // an export
  make.onclick = async () => {
    make.disabled = true;
    try {
      const run = await (await io.api.exportJson(io.sid())).json();
      const w = headlineWindow();
      const headline = { text: `${windowText(w.t0, w.t1)}, ${w.why}`, lanes: windowed(io.ring(), io.lanes(), w.t0, w.t1) };
      const html = reportHtml(run, await reportCharts(w.t0), headline, io.catalogue());
      saveBlob(new Blob([html], { type: "text/html" }), `report-${run.config?.preset || "run"}-${io.sid().slice(0, 6)}.html`);
    } catch (e) {
      notify("error", `Report failed: ${errorText(e)}`);
    } finally {
      make.disabled = false;
    }
  };
  const file = h("input", { type: "file", id: "report-file", accept: ".html,.htm,.json,text/html,application/json" });
  file.setAttribute("aria-label", "Import a report");
  file.onchange = async () => {
    const f = file.files[0];
    file.value = "";
    if (!f) return;
    try {
      if (f.size > io.maxBytes()) throw new Error(`the file is larger than ${io.maxBytes()} bytes`);
      const res = await io.api.importRun(runFromReport(await f.text()));
      notify(res.replay?.matches ? "ok" : "warn", res.replay?.matches ? "Report imported: the replay reproduces its digest." : `Imported, but it does not reproduce: ${res.replay?.reason || "digest differs"}`);
      io.join(res.session.id, res.replay);
    } catch (e) {
      notify("error", `Import failed: ${errorText(e)}`);
    }
  };

  // Compare a saved run with the live metrics.
  const runSel = h("select", { id: "cmp-run" });
  runSel.setAttribute("aria-label", "Saved run to compare");
  const go = h("button", { className: "small", id: "btn-compare", textContent: "compare" });
  const reload = h("button", { className: "small", textContent: "↻", title: "Reload the list of saved runs" });
  reload.setAttribute("aria-label", "Reload the saved runs");
  const out = h("div", { id: "cmp-table", className: "cmp-table" });
  let saved = null;
  async function refreshRuns() {
    if (!io.canControl()) return; // the run library is the teacher's (403 for watchers)
    try {
      const runs = await io.api.runs();
      runSel.replaceChildren(h("option", { value: "", textContent: runs.length ? "choose a saved run" : "no saved runs (Runs → Save)" }), ...runs.map((r) => new Option(r.name, r.id)));
    } catch (e) {
      runSel.replaceChildren(h("option", { value: "", textContent: `run library unavailable: ${errorText(e)}` }));
    }
  }
  go.onclick = async () => {
    if (!runSel.value) return (saved = null), io.setOverlay(null), renderCompare();
    try {
      const rec = await io.api.run(runSel.value);
      const name = runSel.selectedOptions[0].textContent;
      saved = { name, ring: ringOf(rec), lanes: rec.lanes.map((l, j) => ({ ...l, index: j })) };
      io.setOverlay(overlayFromRecord(rec, name));
      renderCompare();
    } catch (e) {
      notify("error", `Compare failed: ${errorText(e)}`);
    }
  };
  /** Live and saved over the same window: the headline window up to the live run's time. */
  function renderCompare() {
    if (!saved) return out.replaceChildren();
    const w = headlineWindow();
    const tSaved = saved.ring.length ? saved.ring.view("t")[saved.ring.length - 1] : 0;
    const live = windowed(io.ring(), io.lanes(), w.t0, w.t1);
    const ref = windowed(saved.ring, saved.lanes, w.t0, w.t1);
    const rows = compareRows(live, ref, io.catalogue());
    const short = tSaved < w.t1 ? ` “${saved.name}” ends at ${fmtNum(tSaved, 4)} s, so its side stops there.` : "";
    out.replaceChildren(h("p", { className: "teach-note", textContent: `Both over ${windowText(w.t0, w.t1)} (${w.why}): the live run so far and the same span of “${saved.name}”.${short} Ratio = live / saved. Its path is overlaid in grey.` }),
      table(["lane", "metric", "live", "saved", "live / saved"], rows.map((r) => [r.lane, r.unit.label ? `${r.label} [${r.unit.label}]` : r.label, fmtIn(r.live, r.unit), fmtIn(r.ref, r.unit), fmtRatio(r.live, r.ref)])));
  }
  setInterval(() => saved && el.offsetParent !== null && renderCompare(), 1000);
  reload.onclick = refreshRuns;
  document.querySelector('[data-tabs="side"] [data-tab="runs"]')?.addEventListener("click", refreshRuns);

  el.append(
    h("section", { className: "teach-section" }, h("h3", { textContent: "Report" }),
      h("p", { className: "teach-note", textContent: "One HTML file to hand in: every chart, the metrics, the events, the configuration and the run itself (a lecturer imports it below to replay it)." }), make),
    h("section", { className: "teach-section" }, h("h3", { textContent: "Import a report" }), file),
    h("section", { className: "teach-section" }, h("h3", { textContent: "Compare with a saved run" }), h("div", { className: "teach-row" }, runSel, reload, go), out),
  );
  return { refreshRuns };
}
