// Page furniture: tabs, side-panel collapse, chart grid toggle, preset picker + "what to watch" text,
// waiting for the server to be ready, and the embedded viser scene.

import { notify, clearKey } from "./toast.js";
import { compileWait } from "../wording.js";

const $ = (id) => document.getElementById(id);
const presetInfo = new Map();

/** Tabs of the side panel and of the chart card. Returns {chartVisible(name)}. */
export function setupTabs(onLayout, onShowChart) {
  const chartsEl = $("charts");
  let activeChart = "errors";
  const gridDefault = () => false; // one chart at a time, filling the card (a grid pane's charts are ~60 px high)
  let grid = gridDefault();

  function select(group, name) {
    const nav = document.querySelector(`[data-tabs="${group}"]`);
    for (const b of nav.querySelectorAll("[data-tab]")) b.setAttribute("aria-selected", String(b.dataset.tab === name));
    if (group === "side") {
      for (const p of document.querySelectorAll("#sidebar .tabpane")) p.hidden = p.dataset.pane !== name;
    } else {
      activeChart = name;
      applyCharts();
      onShowChart(name);
    }
  }
  function applyCharts() {
    chartsEl.classList.toggle("grid", grid);
    for (const p of chartsEl.querySelectorAll(".chart-pane")) p.classList.toggle("active", grid || p.dataset.pane === activeChart);
    $("btn-grid").textContent = grid ? "▣" : "⊞";
    $("btn-grid").title = grid ? "Show one chart at a time" : "Show all charts at once";
  }
  for (const nav of document.querySelectorAll("[data-tabs]")) {
    nav.addEventListener("click", (e) => {
      const b = e.target.closest("[data-tab]");
      if (b) select(nav.dataset.tabs, b.dataset.tab);
    });
  }
  $("btn-grid").onclick = () => {
    grid = !grid;
    applyCharts();
    requestAnimationFrame(onLayout);
  };
  $("btn-collapse").onclick = () => {
    const c = document.body.classList.toggle("side-collapsed");
    $("btn-collapse").textContent = c ? "»" : "«";
    $("btn-collapse").title = c ? "Expand the side panel" : "Collapse the side panel";
    requestAnimationFrame(onLayout);
  };
  $("watch-close").onclick = () => {
    $("watch").hidden = true;
    requestAnimationFrame(onLayout);
  };
  applyCharts();
  return { chartVisible: (name) => grid || name === activeChart, showChart: (name) => select("charts", name) };
}

/** Fill the preset picker (one entry per paper figure, plus "custom"). */
export function fillPresets(presets, onPick) {
  const sel = $("preset");
  sel.replaceChildren();
  for (const p of presets) {
    presetInfo.set(p.name, p);
    const o = new Option(p.figure ? `${p.figure} — ${p.title || p.name}` : p.title || p.name, p.name);
    o.title = p.description || "";
    sel.append(o);
  }
  sel.append(new Option("custom (your own settings)", "custom"));
  sel.onchange = () => {
    onPick(sel.value, sel.selectedOptions[0]?.text || sel.value);
  };
}

/** The chart a preset is about (Fig. 13: F against F̂, Fig. 14: rule counts), if any. */
export function presetChart(name) {
  if (/^fig13/.test(name || "")) return "forces";
  if (/^fig14/.test(name || "")) return "rules";
  return null;
}

/** Show the "what to watch" text of a preset under the top bar. */
export function showWatch(name) {
  const p = presetInfo.get(name);
  $("preset").title = p ? `${p.figure || ""} ${p.title || ""}`.trim() : "";
  const box = $("watch");
  if (!p || !(p.watch || p.description)) {
    box.hidden = true;
    return;
  }
  $("watch-text").textContent = p.watch || p.description;
  box.title = p.description || "";
  box.hidden = false;
}

/** A problem that leaves the page without a session, said at the top of the page (what happened and what
 *  to do, as text); `retry` (if given) runs on "Try again" and the message goes when it succeeds. */
export function pageMessage(text, retry = null) {
  $("page-msg-text").textContent = text;
  $("page-msg").hidden = false;
  const again = $("page-msg-retry");
  again.hidden = !retry;
  again.onclick = async () => {
    again.disabled = true;
    $("page-msg").hidden = !!(await retry?.().catch(() => false));
    again.disabled = false;
  };
}

/** Poll /api/health until the kernels are compiled (``kernels_warm``): the status pill and one toast say what
 * the server compiles and how far it is (compileWait); the transport is held disabled, with that reason (`hold`,
 * the transport's), until then, and stays held until the session's state arrives. */
export async function waitReady(api, hold) {
  const pill = document.getElementById("status");
  hold("Waiting for the server to start");
  const t0 = performance.now();
  for (let k = 0; ; k++) {
    try {
      const h = await api.health();
      if (h.status === "ready") {
        clearKey("starting");
        hold("Opening the session…");
        if (h.warmup?.stage === "checks") notify("info", `The server is ${h.warmup.what}.`, { key: "warmup" });
        return h;
      }
      const { pill: short, text } = compileWait(h.warmup, Math.round((performance.now() - t0) / 1000));
      Object.assign(pill, { textContent: short, title: text });
      hold(`Play is disabled until the kernels are compiled: ${short}`);
      notify("info", text, { key: "starting", timeout: 0, update: true });
    } catch (e) {
      if (e.code !== "starting" && k > 2) notify("warn", `Waiting for the server: ${e.message}`, { key: "starting", timeout: 0, update: true });
    }
    await new Promise((r) => setTimeout(r, Math.min(2000, 250 * (k + 1))));
  }
}
