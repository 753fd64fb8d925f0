// Metrics table (live): lanes are columns in their colours, one unit per row (in the row's header), a
// ratio column per lane against a reference lane picked in the header, both position errors for preview
// lanes (to their re-plan and to the original Pd), a diverged lane greyed with the time it diverged and
// buttons that restart the lane or reset the run. Built with createElement/textContent only: lane names come from clients.

import { fmtNum } from "../format.js";
import { windowMetrics, refreshGap } from "../winmetrics.js";
import { metricRows, rowUnit, fmtIn, fmtList, fmtRatio, fmtCompact, modeWindow } from "../metricrows.js";
import { watchOk } from "./role.js";

// The error to Pd of a preview lane is mostly the phase shift its plan introduces on purpose (method.md §7
// step 4), so a ratio of it against another lane ("1/2120") would read as a tracking result: none is shown.
const PD_NO_RATIO = "No ratio for the error to Pd: a preview lane runs phase-shifted along Pd by design, so its distance to Pd(t) is not a tracking error";

function h(tag, attrs = {}, text = null) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== null) e.textContent = text;
  return e;
}

/**
 * The table's rows below the fold (at 1366×768 every row of a two-lane table shows; at 125 % zoom, or with four
 * lanes, some may not): a line under the table says how many, with a button that scrolls to them; presenter mode
 * gives the table the page's height.
 * @param {HTMLElement} el the table's scrolling container
 */
function createRowsBelow(el) {
  const text = h("span");
  const show = h("button", { type: "button", class: "small", title: "Scroll the metrics table to its last rows" }, "show ▾");
  const line = watchOk(h("p", { id: "metrics-more", class: "metrics-more hint", role: "status", title: "Presenter mode (p) shows the whole table" }));
  line.hidden = true;
  line.append(text, " ", show);
  el.after(line);
  show.addEventListener("click", () => el.scrollTo({ top: el.scrollHeight }));
  let queued = false;
  function check() {
    queued = false;
    const bottom = el.getBoundingClientRect().bottom;
    const n = [...el.querySelectorAll("tbody tr")].filter((r) => r.getBoundingClientRect().bottom > bottom + 1).length;
    line.hidden = n === 0;
    text.textContent = `${n} more row${n === 1 ? "" : "s"} below`;
  }
  const schedule = () => {
    if (!queued) requestAnimationFrame(check);
    queued = true;
  };
  el.addEventListener("scroll", schedule, { passive: true });
  new ResizeObserver(schedule).observe(el);
  return { schedule };
}

/**
 * @param {HTMLElement} el table container
 * @param {HTMLElement} windowEl where the window actually used is written
 * @param {HTMLSelectElement} modeEl the metrics-window selector
 * @param {{reset:()=>void, restart:(j:number)=>void, canControl:()=>boolean}} io
 */
export function createMetricsTable(el, windowEl, modeEl, io) {
  // The reference lane of the ratio columns, picked in the header bar beside the card's title (on a line of its
  // own it hid one more of the table's rows at 1366×768).
  const refSel = h("select", { id: "metrics-ref", "aria-label": "Reference lane of the ratio columns", title: "Ratio columns: each lane's value divided by this lane's" });
  modeEl.parentElement.querySelector("h2").after(refSel);
  refSel.addEventListener("change", () => {
    refLane = +refSel.value;
    layout = "";
    io.redraw?.();
  });
  let layout = "";
  let cells = null; // {rows: Map(key → {th, tds, ratios}), status: [...], ref}
  let refLane = null; // index into the shown lanes; -1: no ratios; null: not chosen yet
  let laneCount = 0;
  let winAt = 0;
  let gap = refreshGap(0); // the wait before the window metrics are computed again [ms]
  let win = null;
  let transient = null; // {t0, label} of the preset
  let lastTMin = NaN; // start of the window last used [s]
  let catalogue = null; // the metric catalogue (GET /api/schema `metrics`); nothing is drawn before it
  let rows = [];
  const fold = createRowsBelow(el);

  /** The metric catalogue the rows and the window metrics follow. */
  function setCatalogue(list) {
    catalogue = list;
    rows = metricRows(list);
    layout = "";
    win = null;
  }

  /** The preset's window after the start transient: offered in the selector, and the default. */
  function setTransient(w) {
    transient = w && Number.isFinite(w.t0) ? w : null;
    modeEl.querySelector("option[value='transient']")?.remove();
    if (transient) {
      const o = h("option", { value: "transient" }, transient.label);
      modeEl.prepend(o);
      modeEl.value = "transient";
    } else if (!modeEl.value) modeEl.value = "window";
    win = null;
  }

  /** Metrics per lane for the chosen mode; a diverged lane's window stops where it diverged. */
  function compute(lanes, v) {
    const now = performance.now();
    if (win && now - winAt < gap && v.status === "running" && win.length === lanes.length) return win;
    winAt = now;
    const mode = modeEl.value;
    const { tMin } = modeWindow(mode, v.t, { window: v.window, transient: transient?.t0 ?? 0 });
    lastTMin = tMin;
    win = lanes.map((l) => {
      const tMax = l.status === "diverged" && Number.isFinite(l.diverged_at) ? l.diverged_at : Infinity;
      const server = l.metrics || {};
      if (!v.ring) return server;
      const w = windowMetrics(catalogue, v.ring, l.index, tMin, tMax, l.down || []);
      // A diverged lane: only what the samples say up to its divergence (the server's run-so-far figures
      // keep averaging its frozen state); "–" when the window starts after it.
      if (tMax < Infinity) return w;
      // Run so far: the server's figures (full rate; the Pd error at the recorded samples), every other mode
      // the window's, every row alike (the kernel's time per step is always the server's)
      return mode === "run" ? server : { ...server, ...w };
    });
    gap = refreshGap(performance.now() - now);
    return win;
  }

  function build(lanes, showPd) {
    const t = h("table");
    const head = h("tr");
    head.append(h("th", { scope: "col", class: "ref-head" }, "metric"));
    if (lanes.length !== laneCount) refLane = null; // another session: choose again
    laneCount = lanes.length;
    // By default a race of two shows the ratio to the first lane (Fig. 8: SOFNN-SMC ÷ SMC); more lanes
    // would double the columns of a narrow card, so the ratios wait until a reference is picked.
    if (refLane === null || refLane >= lanes.length) refLane = lanes.length === 2 ? 0 : -1;
    if (lanes.length < 2) refLane = -1;
    refSel.replaceChildren(h("option", { value: "-1" }, "no ratios"), ...lanes.map((l, k) => h("option", { value: String(k) }, `÷ ${l.name}`)));
    refSel.value = String(refLane);
    refSel.disabled = lanes.length < 2;
    const cols = []; // {k, ratio:boolean}
    lanes.forEach((l, k) => {
      const th = h("th", { scope: "col", class: "lane-head", title: l.name });
      th.append(h("span", { class: "lname" }, l.name));
      th.style.setProperty("--lane", l.colour);
      head.append(th);
      cols.push({ k, ratio: false });
      if (refLane >= 0 && k !== refLane) {
        // a td with the columnheader role: the header row keeps one th per lane (and the metric's)
        const rh = h("td", { role: "columnheader", class: "ratio-head", title: `${l.name} divided by ${lanes[refLane].name}` });
        rh.append(h("span", { class: "lname" }, `÷ ${lanes[refLane].name}`));
        rh.style.setProperty("--lane", l.colour);
        head.append(rh);
        cols.push({ k, ratio: true });
      }
    });
    t.style.setProperty("--cols", String(cols.length)); // the lane names share the card's width (app.css)
    t.dataset.cols = String(cols.length); // few columns: the row labels keep to one line at 1366×768 (app.css)
    const thead = h("thead");
    thead.append(head);
    const body = h("tbody");
    const cellRows = new Map();
    for (const row of rows) {
      if (row.pd && !showPd) continue;
      const tr = h("tr", { "data-row": row.key });
      const th = h("th", { scope: "row" });
      const name = h("span", { class: "mname" }, row.label);
      const unit = h("span", { class: "munit" });
      th.append(name);
      if (row.tag && showPd) th.append(" ", h("span", { class: "mtag" }, row.tag));
      if (showPd && (row.tag || row.pd)) th.title = row.note;
      th.append(unit);
      tr.append(th);
      const tds = [];
      const ratios = [];
      for (const c of cols) {
        const td = h("td", { class: c.ratio ? "mratio" : row.list ? "val list" : "val" });
        if (c.ratio && row.pd) td.title = PD_NO_RATIO;
        tr.append(td);
        (c.ratio ? ratios : tds).push({ td, k: c.k });
      }
      body.append(tr);
      cellRows.set(row.key, { row, unit, tds, ratios });
    }
    const st = h("tr", { class: "status-row" });
    st.append(h("th", { scope: "row" }, "status"));
    const status = [];
    for (const c of cols) {
      const td = h("td", { class: c.ratio ? "mratio" : "lane-status" });
      st.append(td);
      if (!c.ratio) status.push({ td, k: c.k });
    }
    body.append(st);
    t.append(thead, body);
    el.replaceChildren(t);
    cells = { rows: cellRows, status };
    fold.schedule();
  }

  function setText(td, text) {
    if (td.textContent !== text) td.textContent = text;
  }

  function renderStatus(td, l) {
    const s = l.status || "–";
    const diverged = s === "diverged";
    const key = `${s}|${l.diverged_at}|${l.reason}|${io.canControl()}`;
    if (td.dataset.key === key) return;
    td.dataset.key = key;
    td.classList.toggle("bad", diverged);
    td.title = l.reason || "";
    td.replaceChildren();
    if (!diverged) {
      // the run's state (running, paused, …) is the top bar's; here only whether the lane still runs
      td.textContent = "ok";
      td.title = `${l.name}: ${s}`;
      return;
    }
    const at = Number.isFinite(l.diverged_at) ? `diverged at t = ${fmtNum(l.diverged_at, 4)} s` : "diverged";
    td.append(h("span", {}, at));
    const again = h("button", { class: "small restart-lane", type: "button", title: `A diverged lane does not recover by lowering its gains: restart ${l.name} from its start state at the current time with its current settings (the other lanes go on); change the gain that made it diverge first` }, "restart lane");
    const b = h("button", { class: "small reset-run", type: "button", title: "Or reset the run: every lane restarts at t = 0 with the current settings" }, "reset the run");
    again.disabled = b.disabled = !io.canControl();
    again.addEventListener("click", () => io.restart(l.index));
    b.addEventListener("click", () => io.reset());
    td.append(again, b);
  }

  function update(allLanes, v) {
    if (!catalogue) return;
    const lanes = allLanes.map((l) => (l.status === "running" && v.status !== "running" ? { ...l, status: v.status } : l));
    const cfgLanes = v.config?.lanes || [];
    const showPd = lanes.some((l) => cfgLanes[l.index]?.preview);
    const key = `${lanes.map((l) => `${l.index}:${l.name}:${l.colour}`).join("|")}#${showPd}#${refLane}`;
    if (key !== layout) {
      layout = key;
      build(lanes, showPd);
    }
    const ms = compute(lanes, v);
    for (const { row, unit, tds, ratios } of cells.rows.values()) {
      const vals = ms.map((m) => (row.list ? NaN : +m[row.key]));
      const u = rowUnit(vals, row.unit);
      setText(unit, u.label ? ` [${u.label}]` : "");
      for (const { td, k } of tds) {
        const l = lanes[k];
        const na = row.net && l.controller === "smc";
        setText(td, na ? "n/a" : row.list ? fmtList(ms[k][row.key]) : fmtIn(vals[k], u));
        td.classList.toggle("diverged", l.status === "diverged");
      }
      for (const { td, k } of ratios) setText(td, row.list || refLane < 0 ? "" : row.pd ? "n/a" : fmtRatio(vals[k], vals[refLane]));
    }
    cells.status.forEach(({ td, k }) => renderStatus(td, lanes[k]));
    const m0 = ms.find((m) => Number.isFinite(m.t0));
    windowEl.textContent = m0 ? `${fmtCompact(m0.t0)}–${fmtCompact(m0.t1, 4)} s` : "";
  }

  modeEl.addEventListener("change", () => {
    win = null;
    io.redraw?.();
  });
  return { update, setTransient, setCatalogue, tMin: () => lastTMin };
}
