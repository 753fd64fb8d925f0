// Hand it out, part 2: a one-click report (one self-contained HTML file: charts as PNG data URLs, metrics,
// configuration, events, and the run JSON embedded so it can be imported and replayed), importing such a
// report, and comparing a saved run's metrics with the live ones.

import { h, saveBlob } from "./dom.js";
import { chartsCanvas } from "./export.js";
import { scriptJson, compareRows, COMPARE_KEYS } from "../teach/report.js";
import { overlayFromRecord } from "./runs.js";
import { notify, errorText } from "./toast.js";
import { watchOk } from "./role.js";
import { fmtNum } from "../format.js";
import { disturbanceText } from "../disturbs.js";

const CSS = "body{font:15px system-ui,sans-serif;margin:24px;color:#16181d;max-width:1200px}"
  + "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccd;padding:3px 8px;font-size:14px;text-align:right}"
  + "th:first-child,td:first-child{text-align:left}pre{background:#f4f5f7;padding:8px;font-size:14px;overflow:auto;max-height:480px}"
  + "img{max-width:100%;border:1px solid #ccd;margin:6px 0}";
const nextFrame = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));

/** Every chart pane (and the XY card) as {name, canvas}, drawing all panes at once while it reads them. */
async function captureCharts() {
  const charts = document.getElementById("charts");
  const grid = charts.classList.contains("grid");
  if (!grid) document.getElementById("btn-grid").click();
  await nextFrame();
  await new Promise((r) => setTimeout(r, 250)); // one chart batch (≥ 60-100 ms apart) after the resize
  const out = [{ name: "XY paths", canvas: chartsCanvas(document.getElementById("xy-card"), "XY paths") }];
  for (const pane of charts.querySelectorAll(".chart-pane")) {
    const tab = document.querySelector(`[data-tabs="charts"] [data-tab="${pane.dataset.pane}"]`);
    const name = tab?.textContent.trim() || pane.dataset.pane;
    out.push({ name, canvas: chartsCanvas(pane, name) });
  }
  if (!grid) document.getElementById("btn-grid").click();
  return out.filter((c) => c.canvas);
}

function table(head, rows) {
  return h("table", {}, h("thead", {}, h("tr", {}, ...head.map((x) => h("th", { textContent: x })))),
    h("tbody", {}, ...rows.map((r) => h("tr", {}, ...r.map((x) => h("td", { textContent: String(x) }))))));
}

/** The report document's HTML text, built with DOM nodes; `run` is the exported run record. */
export function reportHtml(run, charts, when = new Date()) {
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
  const body = [
    h("h1", { textContent: `Run report: ${run.config?.preset || "custom configuration"}` }),
    h("p", { textContent: `Made ${when.toISOString()} · ${run.steps} steps of dt = ${run.config?.scenario?.dt} s · digest ${String(run.digest).slice(0, 16)}… · lanes: ${lanes.map((l) => `${l.name} (${l.controller}, ${l.status})`).join(", ")}` }),
    h("p", { textContent: "Replay: in the dashboard, Runs → “Import a report” re-simulates the run embedded in this file and checks its digest." }),
    h("h2", { textContent: "Charts" }),
    ...charts.flatMap((c) => [h("h3", { textContent: c.name }), h("img", { src: c.canvas.toDataURL("image/png"), alt: c.name })]),
    h("h2", { textContent: "Metrics (whole run)" }),
    table(["metric", ...lanes.map((l) => l.name)], COMPARE_KEYS.map((k) => [k, ...lanes.map((l) => fmtNum(l.metrics?.[k], 4))])),
    h("h2", { textContent: `Events (${events.length})` }),
    table(["step", "scope", "path", "old", "new", "note"], events.map((e) => [e.step, e.scope, e.path, JSON.stringify(e.old), JSON.stringify(e.new), e.kind === "restart" ? "lane restarted" : e.drag ? "during a drag" : ""])),
    h("h2", { textContent: `Disturbances (${disturbances.length})` }),
    table(["step", "t [s]", "lanes", "disturbance", "scheduled"], disturbances.map((d) => [
      d.step, fmtNum(d.step * (run.config?.scenario?.dt ?? 0), 6), d.lanes.map(laneName).join(", "), disturbanceText(d.disturbance), d.scheduled ? "yes" : "no",
    ])),
    h("h2", { textContent: "Configuration" }),
    h("pre", { textContent: JSON.stringify(run.config, null, 1) }),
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

/**
 * @param {HTMLElement} el the share panel
 * @param {{api:object, sid:()=>string, lanes:()=>object[], setOverlay:(o:object|null)=>void,
 *          join:(sid:string, replay:object)=>void, maxBytes:()=>number, canControl:()=>boolean}} io
 */
export function createReportPanel(el, io) {
  const make = watchOk(h("button", { className: "primary", id: "btn-report", textContent: "make report (HTML)" })); // an export
  make.onclick = async () => {
    make.disabled = true;
    try {
      const run = await (await io.api.exportJson(io.sid())).json();
      const html = reportHtml(run, await captureCharts());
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
      saved = { name, lanes: rec.lanes.map((l) => ({ name: l.name, metrics: l.metrics })) };
      io.setOverlay(overlayFromRecord(rec, name));
      renderCompare();
    } catch (e) {
      notify("error", `Compare failed: ${errorText(e)}`);
    }
  };
  function renderCompare() {
    if (!saved) return out.replaceChildren();
    const rows = compareRows(io.lanes().map((l) => ({ name: l.name, metrics: l.metrics })), saved.lanes);
    out.replaceChildren(h("p", { className: "teach-note", textContent: `Live: the run so far; “${saved.name}”: its whole run. Ratio = live / saved. Its path is overlaid in grey.` }),
      table(["lane", "metric", "live", "saved", "ratio"], rows.map((r) => [r.lane, r.key, fmtNum(r.live, 4), fmtNum(r.ref, 4), Number.isFinite(r.ratio) ? r.ratio.toFixed(3) : "–"])));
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
