// Metrics table per lane (live): RMS / IAE / max error, effort, chattering, rules, firing rules,
// time per step. Lanes are columns in their colours.

import { fmtMetric, fmtNum } from "../format.js";
import { windowMetrics } from "../winmetrics.js";

const ROWS = [
  ["RMS e_p", (m) => fmtMetric(m.rms_e_p, "m")],
  ["RMS e_x", (m) => fmtMetric(m.rms_e_x, "m")],
  ["RMS e_y", (m) => fmtMetric(m.rms_e_y, "m")],
  ["RMS e_θ", (m) => fmtMetric(m.rms_e_theta, "rad")],
  ["IAE e_p", (m) => fmtMetric(m.iae_e_p, "m·s", 3)],
  ["max e_p", (m) => fmtMetric(m.max_e_p, "m")],
  ["effort ∫Στ²", (m) => fmtMetric(m.effort, "N²m²s")],
  ["chattering Σ|Δτ|", (m) => fmtMetric(m.chattering, "N·m")],
  ["rules\u00a0R₁…R₄", (m, l) => (l.controller === "smc" ? "–" : list(l.n_rules ?? m.rules))],
  ["firing peak FR", (m, l) => (l.controller === "smc" ? "–" : list(m.firing_peak))],
  ["time / step", (m) => (Number.isFinite(m.time_per_step_us) ? `${fmtNum(m.time_per_step_us, 3)} µs` : "–")],
];

function list(v) {
  if (Array.isArray(v)) return v.join(" ");
  return Number.isFinite(v) ? String(v) : "–";
}

export function createMetricsTable(el, windowEl) {
  let lanesKey = "";
  let cells = [];
  let winAt = 0;
  let win = null; // window metrics per lane, recomputed at most 4 times a second while running

  /** Lanes with their metrics for the chosen mode: the chart window (from the ring) or the run so far. */
  function withMetrics(lanes, v) {
    const paused = (l) => (l.status === "running" && v.status !== "running" ? { ...l, status: v.status } : l);
    if (v.mode === "run" || !v.ring) return lanes.map(paused);
    const now = performance.now();
    if (!win || now - winAt > 250 || v.status !== "running" || win.length !== lanes.length) {
      winAt = now;
      const tMin = v.mode === "half" ? v.t / 2 : v.t - (v.window || Infinity);
      win = lanes.map((l) => windowMetrics(v.ring, l.index, tMin));
    }
    return lanes.map((l, j) => paused({ ...l, metrics: { ...(l.metrics || {}), ...win[j] } }));
  }

  function build(lanes) {
    const t = document.createElement("table");
    t.classList.toggle("many", lanes.length >= 3); // narrower: names and units wrap instead of scrolling sideways
    const headRow = t.createTHead().insertRow();
    for (const [text, colour] of [["metric", null], ...lanes.map((l) => [l.name, l.colour])]) {
      const th = document.createElement("th");
      th.scope = "col";
      th.textContent = text;
      if (colour) th.style.setProperty("--lane", colour);
      headRow.append(th);
    }
    const body = t.createTBody();
    cells = ROWS.map(([label]) => {
      const tr = body.insertRow();
      const th = document.createElement("th");
      th.scope = "row";
      th.textContent = label;
      tr.append(th);
      return lanes.map(() => tr.insertCell());
    });
    const st = body.insertRow();
    st.insertCell().textContent = "status";
    cells.push(lanes.map(() => {
      const c = st.insertCell();
      c.className = "lane-status";
      return c;
    }));
    el.replaceChildren(t);
  }
  function update(allLanes, view) {
    const lanes = view ? withMetrics(allLanes, view) : allLanes;
    const key = lanes.map((l) => `${l.index}:${l.name}:${l.colour}`).join("|");
    if (key !== lanesKey) {
      lanesKey = key;
      build(lanes);
    }
    lanes.forEach((l, k) => {
      const m = l.metrics || {};
      ROWS.forEach(([, f], r) => {
        const text = f(m, l);
        if (cells[r][k].textContent !== text) cells[r][k].textContent = text;
      });
      const sc = cells[ROWS.length][k];
      const s = l.status || "–";
      sc.textContent = s;
      sc.title = l.reason || "";
      sc.classList.toggle("bad", s === "diverged");
      if (windowEl && k === 0) windowEl.textContent = Number.isFinite(m.t0) ? `${fmtNum(m.t0, 3)}–${fmtNum(m.t1, 4)} s` : "";
    });
  }
  return { update };
}
