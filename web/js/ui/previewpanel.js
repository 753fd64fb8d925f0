// The preview strategy step by step (Figs. 15-16): pick a lane and one of its plans, then walk through the
// four steps of eqs. (17)-(21) with the numbers of the plan message.

import { createPreviewStepsChart } from "../charts/previewsteps.js";
import { previewSteps } from "../teach/previewsteps.js";
import { h } from "./dom.js";


/**
 * @param {{tools:HTMLElement, chart:HTMLElement, text:HTMLElement}} els
 * @param {object} ctx chart context (ring, config, plans, laneConfig)
 * @param {()=>object[]} lanes the session's lanes
 */
export function createPreviewPanel(els, ctx, lanes) {
  const laneSel = h("select", { id: "pv-lane" });
  laneSel.setAttribute("aria-label", "Lane whose plan is explained");
  const planSel = h("select", { id: "pv-plan" });
  planSel.setAttribute("aria-label", "Plan");
  const prev = h("button", { className: "small", id: "pv-prev", textContent: "◀ step", title: "Previous step" });
  const next = h("button", { className: "small primary", id: "pv-next", textContent: "step ▶", title: "Next step of eqs. (17)-(21)" });
  const count = h("output", { id: "pv-count", textContent: "–" });
  els.tools.replaceChildren(h("label", { className: "inline", textContent: "lane " }, laneSel), h("label", { className: "inline", textContent: "plan " }, planSel), prev, count, next);
  let chart = createPreviewStepsChart(els.chart);
  let step = 0;
  let planKey = "";

  // a lane's plans in order; a null entry of the state marks a dropped plan (plan message with plan: null)
  const plansOf = () => (ctx.plans(+laneSel.value) || []).filter(Boolean);
  function fillLanes() {
    const keep = laneSel.value;
    const withPlans = lanes().filter((l) => (ctx.plans(l.index) || []).some(Boolean) || ctx.laneConfig(l.index)?.preview);
    laneSel.replaceChildren(...withPlans.map((l) => new Option(l.name, l.index)));
    if (withPlans.some((l) => String(l.index) === keep)) laneSel.value = keep;
  }
  function fillPlans() {
    const list = plansOf();
    const last = list[list.length - 1];
    const key = `${laneSel.value}|${list.length}|${last?.t_start}|${last?.t_ety}`; // a new plan, or another list after a resync
    if (key === planKey) return;
    planKey = key;
    planSel.replaceChildren(...list.map((p, k) => new Option(`#${k + 1} at t = ${(+p.t_start).toFixed(2)} s`, k)));
    planSel.value = String(Math.max(0, list.length - 1)); // follow the newest plan
  }
  function robotPath(j, t0, t1) {
    const ring = ctx.ring();
    if (!ring?.length) return [new Float64Array(0), new Float64Array(0)];
    const t = ring.view("t");
    const a = ring.windowStart(t0);
    let b = a;
    while (b < t.length && t[b] <= t1) b++;
    return [ring.view(`L${j}.X`).slice(a, b), ring.view(`L${j}.Y`).slice(a, b)];
  }

  function render() {
    fillLanes();
    fillPlans();
    const j = +laneSel.value;
    const plan = plansOf()[+planSel.value];
    const cfg = ctx.config();
    const lane = ctx.laneConfig(j);
    if (!plan || !cfg || !lane) {
      chart.show(null);
      count.textContent = "–";
      els.text.replaceChildren(h("p", { textContent: laneSel.options.length ? "This lane has not planned yet: press play or step." : "No lane plans here: load Fig. 15 or Fig. 16, or turn preview on in a lane (Parameters → preview)." }));
      return;
    }
    const steps = previewSteps(plan, lane);
    step = Math.min(step, steps.length - 1);
    const st = steps[step];
    const ref = ctx.reference();
    const d = steps[3].draw;
    chart.show({ ref: ref ? [ref.x, ref.y] : [[], []], path: robotPath(j, plan.t_start, plan.t_start + plan.tf + 1), p0: plan.p0, step: st, all: [plan.p0, d.map, d.ety, d.vir] });
    count.textContent = `${step + 1} / ${steps.length}`;
    prev.disabled = step === 0;
    next.disabled = step === steps.length - 1;
    els.text.replaceChildren(h("h3", { textContent: st.title }), h("p", { className: "eq", textContent: st.eq }), h("ul", {}, ...st.lines.map((t) => h("li", { textContent: t }))),
      h("p", { className: "teach-note", textContent: "grey dashed: Pd · light grey: the robot's path · blue dotted: P0 to the mapping point · green: the entry arc D_e · pink: the control polygon · orange: the Bezier curve" }));
  }
  prev.onclick = () => ((step = Math.max(0, step - 1)), render());
  next.onclick = () => ((step += 1), render());
  laneSel.onchange = () => ((planKey = ""), (step = 0), render());
  planSel.onchange = () => ((step = 0), render());

  return {
    render,
    resize: () => chart.resize(),
    rebuild: () => {
      chart.destroy();
      chart = createPreviewStepsChart(els.chart);
      planKey = "";
      render();
    },
    chart: () => chart,
  };
}
