// Break on event (docs/protocol.md §5.4): the session's "pause on" checkboxes (rule birth, divergence, re-plan;
// shared by every viewer, set by controllers only), and at a rule birth Algorithm 1 (method.md §5) with the
// server's numbers: the input x1, the membership functions before and after (the new rule dashed), the growth
// criterion M_max < Mt, the search window and the accessed rules R_tab1. The page computes none of them.

import { createMembershipChart } from "../charts/membership.js";
import { fmtApart, fmtNum, fmtTime } from "../format.js";
import { h } from "./dom.js";

const KINDS = [
  ["rule_birth", "rule birth", "Pause right after a step in which a rule is born (Algorithm 1, step 3)"],
  ["divergence", "divergence", "Pause right after the step in which a lane diverges"],
  ["replan", "re-plan", "Pause when a preview lane re-plans (a change made it re-plan)"],
];

/**
 * @param {{tools:HTMLElement, chart:HTMLElement, text:HTMLElement}} els
 * @param {{ctx:object, lanes:()=>object[], send:(type:string, fields?:object)=>void, canControl:()=>boolean,
 *   laneName:(j:number)=>string, state:()=>object, open:(view:string)=>void}} io
 */
export function createBreakPanel(els, io) {
  const boxes = {};
  const labels = KINDS.map(([key, text, title]) => {
    boxes[key] = h("input", { type: "checkbox", id: `brk-${key}` });
    boxes[key].onchange = () => io.send("breaks", { [key]: boxes[key].checked });
    return h("label", { className: "inline", title }, boxes[key], ` ${text}`);
  });
  const stepBtn = h("button", { className: "small", id: "brk-step", textContent: "step once more", title: "Advance one step (dt); an armed break stops it again" });
  const goBtn = h("button", { className: "small primary", id: "brk-continue", textContent: "continue ▶", title: "Play on to the next armed event" });
  stepBtn.onclick = () => io.send("step", { n: 1 });
  goBtn.onclick = () => io.send("play");
  const which = h("select", { id: "brk-which" });
  which.setAttribute("aria-label", "Which rule birth of this step");
  which.onchange = () => (chart?.invalidate(), chart?.redraw(), render());
  els.tools.replaceChildren(h("span", { className: "teach-note", textContent: "pause on:" }), ...labels, stepBtn, goBtn);
  let paused = null; // the last 'break' event (server numbers)
  let chart = null;

  const births = () => paused?.births ?? [];
  const birth = () => births()[+which.value] ?? null;
  const chartCtx = {
    ...io.ctx,
    membership: () => ({ lane: birth()?.lane ?? 0, wheel: birth()?.wheel ?? 1 }),
    rules: () => {
      const b = birth();
      return b ? [1, 2, 3, 4].map((w) => (w === b.wheel ? b.after : null)) : null;
    },
    access: () => birth()?.access.id,
    input: () => birth()?.x,
    laneConfig: () => (birth() ? { Mt: birth().criterion.Mt, Mt1: birth().access.Mt1 } : {}),
    birth,
    onInfo: () => {},
  };

  function rebuild() {
    chart?.destroy();
    els.chart.replaceChildren();
    chart = createMembershipChart(els.chart, io.lanes(), chartCtx);
  }
  /** The armed breaks and the pause of a hello or resync (SessionPublic.breaks, .paused_on). */
  function setSession(session) {
    for (const [key] of KINDS) boxes[key].checked = !!session?.breaks?.[key];
    show(session?.paused_on ?? null, false);
  }
  function onEvent(m) {
    if (m.kind === "breaks") for (const [key] of KINDS) boxes[key].checked = !!m[key];
    else if (m.kind === "break") show(m, true);
  }
  function show(m, open) {
    paused = m;
    which.replaceChildren(...births().map((b, k) => new Option(`${io.laneName(b.lane)} · wheel ${b.wheel}`, k)));
    chart?.invalidate();
    render();
    if (open && m) io.open(m.on === "replan" ? "preview" : "alg1");
  }

  const li = (...kids) => h("li", {}, ...kids);
  const eq = (text) => h("span", { className: "eq", textContent: text });

  function birthText(b) {
    const cr = b.criterion;
    const ac = b.access;
    const n0 = b.before.id.length;
    const best = cr.best_id === null ? "no rule yet, so M_max := 0" : `best match: rule #${cr.best_id}`;
    const [mMax, mt] = fmtApart(cr.m_max, cr.Mt);
    const fired = ac.id.map((id, k) => `#${id} (μ ${fmtNum(ac.mu[k])}, ζ ${fmtNum(ac.zeta[k])})`).join(", ");
    return [
      h("h3", { textContent: `Rule #${b.new.id} born: ${io.laneName(b.lane)}, wheel ${b.wheel}` }),
      h("p", { className: "teach-note", textContent: `step ${b.step}, t = ${fmtNum(b.t, 6)} s; Algorithm 1 on the input x1 = ω${b.wheel}` }),
      h("ol", { className: "alg1" },
        li("input: ", eq(`x1 = ω${b.wheel} = ${fmtNum(b.x, 6)} rad/s`)),
        li(`memberships of the ${n0} rule${n0 === 1 ? "" : "s"} before (eq. (10)): `, eq(`M_max = max μ_k(x1) = ${mMax}`), ` (${best})`),
        li("growth: ", eq(`M_max ${mMax} < Mt ${mt}`), ", so a rule is added: ",
          eq(`c_new = ${fmtNum(b.new.centre, 6)}, σ_new = ${fmtNum(b.new.width)}, θ_new = 0`), ` (μ_new(x1) = ${fmtNum(b.new.mu)})`),
        li("local access: window ", eq(`x1 ± σ_max·√ln(1/Mt1) = x1 ± ${fmtNum(ac.half_width)}`),
          ` = [${fmtNum(ac.lo)}, ${fmtNum(ac.hi)}] holds ${ac.in_window.length} of ${b.after.id.length} rules; accessed `,
          eq(`R_tab1 = {k : μ_k > Mt1 = ${fmtNum(ac.Mt1)}}`), `: ${fired}`)),
      h("p", { className: "teach-note", textContent: "Chart: the accessed rules R_tab1 thick, the others thin grey, the new rule dashed red over its curve, the search window shaded, x1 the vertical line; Mt dashed red, Mt1 dotted blue." }),
    ];
  }

  /** The lanes that planned, and those that found no start lag (docs/protocol.md §5.4, method.md §7.5). */
  function replanText(m) {
    const kept = m.kept ?? [];
    const planned = m.lanes.filter((j) => !kept.some((k) => k.lane === j));
    return [
      planned.length ? h("p", { textContent: `${planned.map(io.laneName).join(", ")} re-planned at t = ${fmtTime(m.t)}: see “Preview steps”.` }) : null,
      ...kept.map((k) => h("p", { textContent: `${io.laneName(k.lane)}: no new plan. The robot is not ahead of its reference (start lag λ = ${fmtNum(k.lag * 1e3)} mm ≤ ε_lag = ${fmtNum(k.eps_lag * 1e3)} mm), so it follows Pd from τ = ${fmtNum(k.phase, 5)} s.` })),
    ].filter(Boolean);
  }

  let shown = "";
  function render() {
    const st = io.state();
    const here = paused && st.step === paused.step;
    const can = io.canControl();
    const key = `${paused?.id}|${which.value}|${here}|${can}|${st.status}`;
    if (key === shown) return;
    shown = key;
    for (const [key] of KINDS) boxes[key].disabled = !can;
    stepBtn.disabled = goBtn.disabled = !can || st.status !== "paused";
    if (!can) stepBtn.title = goBtn.title = "Watch link: only the teacher's control link steps the run";
    let body;
    if (!paused) {
      body = [h("p", { textContent: "Tick “rule birth” and play: the run pauses right after the step in which a wheel's network grows a rule, and this panel shows Algorithm 1 with the numbers of that step." })];
    } else if (paused.on === "rule_birth" && birth()) {
      body = birthText(birth());
    } else if (paused.on === "divergence") {
      body = [h("h3", { textContent: "Paused on a divergence" }), ...paused.diverged.map((d) => h("p", { textContent: `${io.laneName(d.lane)}: ${d.reason}` }))];
    } else {
      body = [h("h3", { textContent: "Paused on a re-plan" }), ...replanText(paused)];
    }
    if (paused && !here) body.unshift(h("p", { className: "teach-note", textContent: `The last break (t = ${fmtTime(paused.t)}); the run has gone on since.` }));
    els.text.replaceChildren(...(births().length > 1 ? [h("label", { className: "inline", textContent: "births in this step: " }, which)] : []), ...body);
  }

  return {
    rebuild, setSession, onEvent, render,
    redraw: () => (chart?.redraw(), render()),
    resize: () => chart?.resize(),
    push: () => chart?.push(),
  };
}
