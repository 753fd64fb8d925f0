// Event log: every applied change (with old → new), transport, lane and status events, and errors.

import { fmtNum, fmtTime } from "../format.js";
import { disturbanceText } from "../disturbs.js";
import { foldSet } from "../state.js";

const MAX = 300;
const BREAKS = [["rule_birth", "rule birth"], ["divergence", "divergence"], ["replan", "re-plan"]];

function show(v) {
  if (Array.isArray(v)) return `[${v.map((x) => fmtNum(+x)).join(", ")}]`;
  return typeof v === "number" ? fmtNum(v) : String(v);
}

/**
 * One log line for a server message (event / error / resync). Exported for the tests' sake.
 * @param {object} m the message
 * @param {(j:number)=>string} laneName
 * @param {(m:object)=>string} [label] the parameter's label (the panel's, from the schema); default its path
 */
export function describe(m, laneName, label = (e) => e.path) {
  const who = m.lane !== null && m.lane !== undefined ? laneName(m.lane) : "scenario";
  switch (m.kind) {
    case "set": return `${who}: ${label(m)} ${show(m.old)} → ${show(m.new)}${m.resets ? " (reset)" : ""}`;
    case "restart": return `${who}: restarted from its start state`;
    case "transport": return `${m.command}${m.speed !== undefined && m.command === "speed" ? ` ${m.speed}×` : ""}`;
    case "reset": return "reset: a new run starts";
    case "disturb": return `${(m.lanes || []).map(laneName).join(", ") || "all lanes"}: ${disturbanceText(m.disturbance)}${m.scheduled ? " (scheduled)" : ""}`;
    case "lane": return `lane ${m.action}${m.lane !== null && m.lane !== undefined ? ` (${who})` : ""}${m.resets ? ", reset" : ""}`;
    case "status": return m.lane === null || m.lane === undefined ? `session ${m.status}` : `${who}: ${m.status}${m.reason ? ` — ${m.reason}` : ""}`;
    case "view": return `view: error ×${m.error_gain ?? "–"}`;
    case "resync": return `resync (${m.reason})`;
    case "breaks": return `pause on: ${BREAKS.filter(([k]) => m[k]).map(([, text]) => text).join(", ") || "nothing"}`;
    case "break": return `paused on ${m.on === "rule_birth" ? `a rule birth (${m.births.map((b) => `${laneName(b.lane)} wheel ${b.wheel}`).join(", ")})` : m.on === "replan" ? "a re-plan" : "a divergence"} in step ${m.event_step}`;
    case "error": return `error: ${m.message}${m.field ? ` [${m.field}]` : ""}`;
    default: return m.kind || m.type || "message";
  }
}

export function createLog(listEl, countEl, laneName, label) {
  let n = 0;
  let changes = []; // the run's changes shown, a drag folded into one entry (state.js foldSet)
  const entries = new WeakMap(); // change entry → its line
  function line(li, m) {
    const t = document.createElement("span");
    t.className = "t";
    t.textContent = Number.isFinite(m.t) ? `${fmtTime(m.t)} ` : "";
    li.replaceChildren(t, describe(m, laneName, label));
  }
  function add(m) {
    if (m.kind === "subscribe") return;
    const change = (m.kind === "set" && !m.resets) || m.kind === "restart" ? foldSet(changes, m) : null;
    if (change?.merged && entries.has(change.entry)) return line(entries.get(change.entry), change.entry);
    const li = document.createElement("li");
    if (m.kind === "error" || m.status === "diverged") li.className = "err";
    line(li, change ? change.entry : m);
    if (change) entries.set(change.entry, li);
    listEl.prepend(li);
    while (listEl.children.length > MAX) listEl.lastElementChild.remove();
    if (changes.length > MAX) changes = changes.slice(-MAX);
    countEl.textContent = String(++n);
  }
  function clear() {
    listEl.replaceChildren();
    changes = [];
    n = 0;
    countEl.textContent = "0";
  }
  /** Show a session's recorded changes (the hello's events, oldest first) in place of what was logged. */
  function fill(events) {
    clear();
    for (const e of events) add(e);
  }
  return { add, clear, fill };
}
