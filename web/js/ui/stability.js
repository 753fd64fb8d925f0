// The stability panel: per lane, the two explicit-Euler ratios and the stability margin (method.md §10) as the
// server sends them in every frame (lanes[j].stability, lanes[j].margin): the one-step ρ, the warning's margin ρ̄
// (F's sinusoids at a finite amplitude, over their phase) and ρ̄'s growth rate; the warning is the server's level
// (ρ̄ over its per-step limit, which the help text reads from the same frame),
// naming the term that dominates; one sentence per term on what makes it grow and which slider lowers it. A
// diverged lane shows one line (when, the dominant term) and the server's full reason on demand (<details>).
// DOM built once per lane layout with textContent only; frames only change text and data-level.

import { fmtNum } from "../format.js";

/** What makes each term grow, and which slider lowers it (method.md §10). */
export const TERM_HELP = {
  "inner gain": "dt·H/Iw, the inner loop's explicit-Euler step, grows with H and dt and overshoots once it nears 2: lower H (inner loop) or dt.",
  "F slope": "The uncertainty's slope ∂F/∂ω (eq. (29), up to 10 N·m·s/rad times its scale) adds to H: lower the uncertainty scale, or H or dt.",
  "F̂ slope": "The learned network's slope θᵀζ′ grows when fast learning (large γ = 1/Γr) makes neighbouring rules' θ differ: raise Γr.",
  adaptation: "The coupled (s, θ) loop's gain dt·γ·Σζ²/h grows with γ = 1/Γr and dt: raise Γr or lower dt.",
  "outer loop": "dt·k of the outer P loop (eq. (16)) coupled to the inner loop through ω_d: tiny at the defaults, it grows past 1 once k·dt nears 1: lower k1–k3 or dt.",
  "plant change": "A disturbance moved the plant's mass, inertia or friction away from the controller's model (eq. (13) keeps the nominal M and Dω): lower H or dt, or undo the change.",
};

const LEVEL_TEXT = { ok: "stable", warn: "ρ̄ > 1: a slow growth, usually brief", unstable: "warning: a perturbation grows fast" };

function el(tag, props = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === "dataset") Object.assign(e.dataset, v);
    else if (k === "style") for (const [p, x] of Object.entries(v)) e.style.setProperty(p, x);
    else e[k] = v;
  }
  e.append(...children);
  return e;
}

/** The level of an explicit-Euler ratio against its warn and limit values. */
export function ratioLevel(value, warn, limit) {
  if (!Number.isFinite(value) || value >= limit) return "unstable";
  return value >= warn ? "warn" : "ok";
}

/** The growth rate ln ρ̄ / dt [1/s] of a check, from ρ̄ and the alarm level e^(rate_limit·dt) the server sends. */
export function growthRate(rhoBar, alarm, rateLimit) {
  if (rhoBar === null || rhoBar === undefined) return Infinity;
  if (!(rhoBar > 0) || !(alarm > 1) || !Number.isFinite(rateLimit)) return NaN;
  return (Math.log(rhoBar) / Math.log(alarm)) * rateLimit;
}

/** The sentence shown under a lane's margin: what the latest check says and what to change. */
export function marginAdvice(m) {
  if (!m || !m.level) return "no check yet";
  const term = m.term?.length ? m.term[m.term.length - 1] : m.lastTerm;
  if (m.level === "ok") return `dominant term: ${term}`;
  const why = TERM_HELP[term] ?? "";
  const what = m.level === "unstable"
    ? `ρ̄ grows a perturbation faster than ${m.rate_limit}/s: it may diverge soon`
    : "ρ̄ > 1: a mode grows, slower than the alarm";
  return `${what}, dominated by the ${term}. ${why}`;
}

/** The warning's limit as the server sends it per lane (alarm = e^(limit per step), rate_limit = limit / dt). */
export function alarmLimit(m) {
  if (!(m?.alarm > 1) || !Number.isFinite(m?.rate_limit)) return "ρ̄ grows a perturbation faster than its per-step limit (shown once a check has run)";
  return `ρ̄ grows a perturbation more than ${fmtNum(100 * (m.alarm - 1), 3)} % per step (ρ̄ > ${fmtNum(m.alarm, 5)}, ${fmtNum(m.rate_limit, 3)}/s at this dt)`;
}

/** The stability margin's dominant term: of its first warning, else of its latest check, else of its largest ρ̄. */
export function dominantTerm(m, lastTerm = m?.term?.at(-1)) {
  return m?.alarm_term ?? lastTerm ?? m?.max_term ?? null;
}

/**
 * The term a divergence reason blames, by the server's rule (omr_core/engine.py, Engine._divergence_reason): an
 * explicit-Euler ratio at or over its limit first (the inner loop's, then the adaptation's), else the margin's.
 * @param {object|undefined} s the lane's stability ratios (inner, inner_limit, adaptation, adaptation_limit)
 * @param {object|undefined} m the lane's margin summary
 * @param {string|undefined} lastTerm the dominant term of its latest check
 */
export function blamedTerm(s, m, lastTerm) {
  if (s?.inner >= s?.inner_limit) return "inner gain";
  if (s?.adaptation >= s?.adaptation_limit) return "adaptation";
  return dominantTerm(m, lastTerm);
}

/**
 * The one line shown on a diverged lane: when, and the stability margin's dominant term; the server's full
 * reason goes under it, on demand.
 * @param {number|null|undefined} at the lane's diverged_at [s]
 * @param {string|null|undefined} term
 */
export function divergedLine(at, term) {
  const when = Number.isFinite(at) ? ` at ${fmtNum(at, 4)} s` : "";
  return `diverged${when}${term ? ` · dominant: ${term}` : ""}`;
}

/**
 * @param {HTMLElement} root the #stability box
 */
export function createStabilityPanel(root) {
  let rows = [];
  let key = "";
  const help = el("details", { className: "stab-help" }, el("summary", { textContent: "What makes ρ grow, and which slider lowers it" }));
  for (const [term, text] of Object.entries(TERM_HELP)) help.append(el("p", {}, el("b", { textContent: `${term}: ` }), text));
  const limit = el("span", { className: "alarm-limit", textContent: alarmLimit(null) });
  help.append(el(
    "p",
    { className: "hint" },
    "ρ is the spectral radius of the one-step map's Jacobian at the current state (checked a few times per simulated second by the server): below 1 a perturbation shrinks, above 1 it grows. ρ̄ is what the warning reads: ρ with the uncertainty's bounded sinusoids at a finite amplitude (2/π of their slope, what a perturbation π/2 rad/s large sees of them, for either controller) and at the worst of their phase, which sweeps their full slope within a second. The warning fires when ",
    limit,
    " at two regular checks in a row, or far over it at once (how well that predicts a divergence is measured in the README, \"Stability margin\"). It cannot see a blow-up that starts between two checks, nor the slow drift of fast learning across passes.",
  ));

  function build(lanes) {
    rows = lanes.map((l) => {
      const v = (cls) => el("b", { className: cls });
      const inner = v("v-inner");
      const adapt = v("v-adapt");
      const rho = v("v-rho");
      const bar = v("v-bar");
      const rate = v("v-rate");
      const state = el("span", { className: "v-state" });
      const advice = el("div", { className: "advice" });
      const line = el("summary", { className: "diverged-line" });
      const full = el("p", { className: "reason-text" });
      const reason = el("details", { className: "reason", hidden: true }, line, full);
      const row = el(
        "div",
        { className: "ratio margin-row", dataset: { lane: String(l.index) }, style: { "--lane": l.colour }, title: l.name },
        el("div", { className: "lane-name", textContent: l.name }),
        el("div", {}, el("span", { textContent: "inner dt·λmax(M⁻¹H) " }), inner, el("small", { className: "lim-inner" })),
        el("div", { className: "adapt-line" }, el("span", { textContent: "adaptation dt·γ/h " }), adapt, el("small", { className: "lim-adapt" })),
        el("div", {}, el("span", { textContent: "margin ρ " }), rho, el("span", { textContent: " · envelope ρ̄ " }), bar, el("span", { textContent: " · growth " }), rate, el("small", { className: "lim-rate" })),
        el("div", {}, state),
        advice,
        reason,
      );
      return { index: l.index, row, inner, adapt, rho, bar, rate, state, advice, reason, line, full };
    });
    root.replaceChildren(...rows.map((r) => r.row), help);
    limit.textContent = alarmLimit(null);
  }

  /**
   * Refresh from the lanes of the latest frame ({index, name, colour, controller, stability, margin, status,
   * reason}) and the accumulated checks (state.margins: several frames may arrive between two refreshes).
   */
  function update(lanes, margins = []) {
    const k = lanes.map((l) => `${l.index}|${l.name}|${l.colour}|${l.controller}`).join(";");
    if (k !== key) {
      key = k;
      build(lanes);
    }
    for (const r of rows) {
      const l = lanes.find((x) => x.index === r.index);
      if (!l) continue;
      const s = l.stability || {};
      r.inner.textContent = fmtNum(s.inner, 3);
      r.inner.dataset.level = ratioLevel(s.inner, s.inner_warn, s.inner_limit);
      r.row.querySelector(".lim-inner").textContent = ` (warn ≥ ${s.inner_warn ?? "–"}, limit ${s.inner_limit ?? "–"})`;
      const net = l.controller !== "smc";
      r.row.querySelector(".adapt-line").hidden = !net;
      r.adapt.textContent = fmtNum(s.adaptation, 3);
      r.adapt.dataset.level = ratioLevel(s.adaptation, s.adaptation_warn, s.adaptation_limit);
      r.row.querySelector(".lim-adapt").textContent = ` (warn ≥ ${s.adaptation_warn ?? "–"}, limit ${s.adaptation_limit ?? "–"})`;
      const m = l.margin;
      const checks = margins[r.index];
      const n = checks?.t.length ?? 0;
      const lastTerm = n ? checks.term[n - 1] : undefined;
      const rho = n ? checks.rho[n - 1] : undefined;
      const bar = n ? checks.rho_bar[n - 1] : undefined;
      const level = (n && m?.level) || "";
      const g = n ? growthRate(bar, m?.alarm, m?.rate_limit) : NaN;
      r.rho.textContent = rho === undefined ? "–" : rho === null ? "∞" : fmtNum(rho, 4);
      r.bar.textContent = bar === undefined ? "–" : bar === null ? "∞" : fmtNum(bar, 4);
      r.rate.textContent = Number.isNaN(g) ? "–" : g === Infinity ? "∞" : g <= 0 ? "none" : `${fmtNum(g, 3)}/s`;
      r.row.querySelector(".lim-rate").textContent = m?.rate_limit ? ` (warning above ${m.rate_limit}/s)` : "";
      r.bar.dataset.level = level;
      r.rate.dataset.level = level;
      r.row.dataset.level = level;
      const since = m?.first_alarm !== null && m?.first_alarm !== undefined ? `; first warning at t = ${fmtNum(m.first_alarm, 4)} s` : "";
      r.state.textContent = level ? `${LEVEL_TEXT[level]}${since}` : "";
      r.state.dataset.level = level;
      const diverged = l.status === "diverged" && !!l.reason;
      r.advice.textContent = marginAdvice(n ? { ...m, level, term: [lastTerm] } : null);
      r.advice.hidden = diverged; // "it may diverge soon": the reason below says what happened and what to do
      r.reason.hidden = !diverged;
      r.line.textContent = diverged ? divergedLine(l.diverged_at, blamedTerm(s, m, lastTerm)) : "";
      r.full.textContent = l.reason || "";
      if (r === rows[0]) limit.textContent = alarmLimit(m);
    }
  }

  return { update };
}
