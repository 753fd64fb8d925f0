// The "explain" chart tabs: Lyapunov (eqs. (22), (27)), the phase portrait of s_i, the preview steps, and
// Algorithm 1 at a rule birth (break on event).
// They draw in their own animation-frame batch, only when their tab is on screen.

import { createLyapunovChart } from "../charts/lyapunov.js";
import { createPhaseChart } from "../charts/phase.js";
import { createPreviewPanel } from "./previewpanel.js";
import { createBreakPanel } from "./breaks.js";

const MIN_INTERVAL_MS = 100;
const $ = (id) => document.getElementById(id);

/**
 * @param {{ctx:object, api:object, sid:()=>string, lanes:()=>object[], visible:(name:string)=>boolean,
 *   send:(type:string, fields?:object)=>void, canControl:()=>boolean, laneName:(j:number)=>string, state:()=>object,
 *   showTab:()=>void}} io
 */
export function createExplain(io) {
  let dyn = null;
  let view = "lyapunov";
  const pane = document.querySelector('#charts .chart-pane[data-pane="explain"]');
  const visible = (name) => io.visible("explain") && view === name && pane.offsetParent !== null;
  let charts = {};
  let queued = false;
  let last = 0;
  const ctx = { ...io.ctx, dynamics: () => dyn };
  const preview = createPreviewPanel({ tools: $("preview-tools"), chart: $("chart-preview"), text: $("preview-text") }, ctx, io.lanes);
  const breaks = createBreakPanel({ tools: $("break-tools"), chart: $("chart-birth"), text: $("birth-text") }, {
    ctx, lanes: io.lanes, send: io.send, canControl: io.canControl, laneName: io.laneName, state: io.state,
    open: (name) => (io.showTab(), open(name)),
  });
  const ro = new ResizeObserver(() => requestAnimationFrame(resize));
  for (const id of ["chart-lyap", "chart-phase", "chart-preview", "chart-birth"]) ro.observe($(id));

  function build() {
    for (const c of Object.values(charts)) c.destroy();
    const shown = io.lanes().filter((l) => !l.hidden);
    $("chart-lyap").replaceChildren();
    $("chart-phase").replaceChildren();
    charts = { lyapunov: createLyapunovChart($("chart-lyap"), shown, ctx), phase: createPhaseChart($("chart-phase"), shown, ctx) };
    preview.rebuild();
    breaks.rebuild();
    schedule();
  }
  function frame() {
    queued = false;
    const now = performance.now();
    if (now - last < MIN_INTERVAL_MS) {
      queued = true;
      setTimeout(() => requestAnimationFrame(frame), MIN_INTERVAL_MS - (now - last));
      return;
    }
    last = now;
    for (const [name, c] of Object.entries(charts)) if (visible(name)) c.redraw();
    if (visible("preview")) preview.render();
    if (visible("alg1")) breaks.redraw();
  }
  function schedule() {
    if (queued) return;
    queued = true;
    requestAnimationFrame(frame);
  }
  function resize() {
    for (const [name, c] of Object.entries(charts)) if (visible(name)) c.resize();
    if (visible("preview")) preview.resize();
    if (visible("alg1")) breaks.resize();
    schedule();
  }
  /** Fetch M and λmin(H) (after a hello: the robot or H may have changed). */
  async function refreshDynamics() {
    try {
      dyn = await io.api.dynamics(io.sid());
    } catch {
      dyn = null;
    }
    for (const c of Object.values(charts)) c.invalidate();
    schedule();
  }
  /** Show one of the views: lyapunov, phase, preview. */
  function showView(name) {
    view = name;
    for (const b of document.querySelectorAll(".explain-views [data-view]")) b.setAttribute("aria-pressed", String(b.dataset.view === name));
    for (const v of document.querySelectorAll(".explain-view")) v.hidden = v.dataset.view !== name;
    $("lyap-info").textContent = name === "lyapunov" ? "top: ½ sᵀMs, the measurable part of V (22); bottom: |s| solid, |F − F̂|/λmin(H) dashed (27)"
      : name === "phase" ? "s_i against ṡ_i (differenced samples) for the wheel chosen above; dot: now"
      : name === "alg1" ? "break on event: shared by everyone watching, a viewing aid (not recorded)" : "";
    requestAnimationFrame(resize);
  }
  for (const b of document.querySelectorAll(".explain-views [data-view]")) b.onclick = () => showView(b.dataset.view);
  // The explain views need the whole card: choosing the tab leaves the all-charts grid.
  const leaveGrid = () => $("charts").classList.contains("grid") && $("btn-grid").click();
  const open = (name) => (leaveGrid(), showView(name));
  document.querySelector('[data-tabs="charts"] [data-tab="explain"]').addEventListener("click", leaveGrid);
  $("wheel").addEventListener("change", build);
  showView(view);
  return {
    build, refreshDynamics, resize,
    push: () => {
      for (const c of Object.values(charts)) c.push();
      schedule();
    },
    /** A hello or resync: the armed breaks and a pause (SessionPublic). */
    setSession: (session) => (breaks.setSession(session), schedule()),
    onEvent: (m) => {
      if (m.kind === "break" || m.kind === "breaks") breaks.onEvent(m);
      if (m.kind === "transport" || m.kind === "break") schedule(); // the step / continue buttons follow the status
    },
    shown: () => resize(),
    showView,
    /** Leave the grid and show one view (for the lessons). */
    open,
    views: ["lyapunov", "phase", "preview", "alg1"],
    preview,
  };
}
