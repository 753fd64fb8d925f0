// Runs: export JSON / CSV / MCAP (download), import a run file (replayed by the server, every section compared),
// save to and load from the run library, overlay a saved run on the charts.

import { notify, errorText } from "./toast.js";
import { fmtNum } from "../format.js";
import { replayVerdict } from "../wording.js";
import { watchOk } from "./role.js";

function h(tag, props = {}, ...kids) {
  const e = Object.assign(document.createElement(tag), props);
  e.append(...kids.filter((k) => k !== null && k !== undefined));
  return e;
}

/** Save a fetch Response as a file (name from its Content-Disposition, else `fallback`). */
export async function download(res, fallback) {
  const cd = res.headers.get("Content-Disposition") || "";
  const m = /filename="?([^";]+)"?/.exec(cd);
  const blob = await res.blob();
  const a = h("a", { href: URL.createObjectURL(blob), download: m ? m[1] : fallback });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

/** Overlay object for the charts from a run record. */
export function overlayFromRecord(rec, name) {
  const cols = {};
  for (const [k, v] of Object.entries(rec.samples || {})) cols[k] = Float64Array.from(v, (x) => (x === null ? NaN : x));
  const lanes = (rec.config?.lanes || rec.lanes || []).map((l, index) => ({ index, name: l.name, controller: l.controller, colour: "#9aa0a8" }));
  return { name, lanes, cols };
}

/**
 * @param {HTMLElement} el
 * @param {{api:object, sid:()=>string, join:(sid:string, replay?:object)=>void, setOverlay:(o:object|null)=>void,
 *          replay:()=>object|null, canControl:()=>boolean}} io
 */
export function createRunsPanel(el, io) {
  const list = h("div", { className: "run-list" });
  const replayBox = h("div", {});
  const overlayBox = h("div", { className: "hint" });
  let overlayName = null;

  const guard = (label, fn) => async (...a) => {
    try {
      await fn(...a);
    } catch (e) {
      notify("error", `${label}: ${errorText(e)}`, { allowed: e.allowed });
    }
  };

  const exportJson = h("button", { textContent: "Export JSON", id: "btn-export-json", onclick: guard("Export failed", async () => download(await io.api.exportJson(io.sid()), `run-${io.sid()}.json`)) });
  const exportCsv = h("button", { textContent: "Export CSV", id: "btn-export-csv", onclick: guard("CSV export failed", async () => download(await io.api.exportCsv(io.sid()), `run-${io.sid()}.csv`)) });
  // the server converts the run first (seconds for a long one): the button says so and waits
  const exportMcap = h("button", { textContent: "Export MCAP", id: "btn-export-mcap", title: "The run as MCAP, to open in Foxglove or PlotJuggler" });
  exportMcap.onclick = guard("MCAP export failed", async () => {
    Object.assign(exportMcap, { disabled: true, textContent: "Converting…" });
    try {
      await download(await io.api.exportMcap(io.sid()), `run-${io.sid()}.mcap`);
    } finally {
      Object.assign(exportMcap, { disabled: false, textContent: "Export MCAP" });
    }
  });
  const file = h("input", { type: "file", accept: ".json,application/json", id: "import-file" });
  file.setAttribute("aria-label", "Import a run file");
  file.onchange = guard("Import failed", async () => {
    const f = file.files[0];
    if (!f) return;
    const text = await f.text();
    file.value = "";
    const res = await io.api.importRun(text);
    notify(res.replay?.matches ? "ok" : "warn", `Imported: the run ${res.replay?.reason || "was not compared"}`);
    io.join(res.session.id, res.replay);
  });
  const name = h("input", { type: "text", placeholder: "name for the library", maxLength: 80 });
  name.setAttribute("aria-label", "Run name");
  name.addEventListener("keydown", (e) => e.stopPropagation());
  const save = h("button", { textContent: "Save", className: "primary", onclick: guard("Save failed", async () => {
    const s = await io.api.saveRun(io.sid(), name.value.trim() || `run ${new Date().toLocaleString()}`);
    notify("ok", `Saved “${s.name}” to the run library.`);
    name.value = "";
    await refresh();
  }) });

  async function refresh() {
    let runs;
    try {
      runs = await io.api.runs();
    } catch (e) {
      list.replaceChildren(h("p", { className: "hint", textContent: `The run library is unavailable: ${errorText(e)}` }));
      return;
    }
    if (!runs.length) {
      list.replaceChildren(h("p", { className: "hint", textContent: "No saved runs yet." }));
      return;
    }
    list.replaceChildren(...runs.map((r) => {
      const row = h("div", { className: "run-item" });
      row.dataset.run = r.id;
      row.append(
        h("span", { className: "rname", title: `${r.name} — ${r.lanes.join(", ")}, ${fmtNum(r.duration, 4)} s, ${r.events} events`, textContent: r.name }),
        h("button", { className: "small", textContent: "load", title: "Open it as a new session (replayed, every section compared)", onclick: guard("Load failed", async () => {
          const res = await io.api.loadRun(r.id);
          io.join(res.session.id, res.replay);
        }) }),
        h("button", { className: "small", textContent: overlayName === r.id ? "un-overlay" : "overlay", title: "Draw this run in grey on the charts for comparison", onclick: guard("Overlay failed", async () => {
          if (overlayName === r.id) {
            overlayName = null;
            io.setOverlay(null);
            overlayBox.textContent = "";
          } else {
            const rec = await io.api.run(r.id);
            overlayName = r.id;
            io.setOverlay(overlayFromRecord(rec, r.name));
            overlayBox.textContent = `Overlay: “${r.name}” (grey dashed)`;
          }
          refresh();
        }) }),
        h("button", { className: "small", textContent: "delete", onclick: guard("Delete failed", async () => {
          if (!confirm(`Delete “${r.name}” from the library?`)) return;
          await io.api.deleteRun(r.id);
          refresh();
        }) }),
      );
      return row;
    }));
  }

  /** A watcher: say why the library and import are greyed out (export works). */
  function watchOnly() {
    list.replaceChildren(h("p", { className: "hint", textContent: "Watch link: export this run above; importing and the run library are for the teacher's control link." }));
  }

  function showReplay() {
    const r = io.replay();
    if (!r) {
      replayBox.replaceChildren();
      return;
    }
    replayBox.replaceChildren(h("div", { className: `replay ${r.matches ? "ok" : "bad"}`, id: "replay-result",
      textContent: replayVerdict(r) }));
  }

  el.append(
    h("section", { className: "runs-section" }, h("h3", { textContent: "This run" }), watchOk(h("div", { className: "run-export" }, exportJson, exportCsv, exportMcap)), replayBox),
    h("section", { className: "runs-section" }, h("h3", { textContent: "Import a run file" }), file,
      h("p", { className: "hint", textContent: "The server re-simulates it from its config and events and compares the digest and every recorded section." })),
    h("section", { className: "runs-section" }, h("h3", { textContent: "Run library" }), h("div", { className: "lane-add" }, name, save), overlayBox, list),
  );
  return { refresh, showReplay, watchOnly };
}
