// Session state fed by the websocket messages of docs/protocol.md §5.2. Pure module: never touches
// `document`; the UI reads it and charts read its ring.

import { createRing } from "./ring.js";

/** Per-lane sample names kept for the charts (internals.md §3). */
export const LANE_COLS = ["X", "Y", "Xd", "Yd", "Xref", "Yref", "e_x", "e_y", "e_theta"];
export const WHEEL_COLS = ["s", "tau", "F", "F_hat", "R", "FR", "omega"];
export const RING_CAP = 16384;
export const MARGIN_CAP = 4096; // margin checks kept per lane (at 10 Hz: the last 6.8 minutes)

export function laneColumns(j) {
  const out = LANE_COLS.map((n) => `L${j}.${n}`);
  for (const n of WHEEL_COLS) for (let i = 1; i <= 4; i++) out.push(`L${j}.${n}${i}`);
  return out;
}

/** Set a dotted path ("robot.m", "H.2") in a plain object, creating nothing new above the leaf. */
export function setPath(obj, path, value) {
  const keys = path.split(".");
  let o = obj;
  for (let k = 0; k < keys.length - 1; k++) {
    if (o[keys[k]] === undefined || o[keys[k]] === null) return false;
    o = o[keys[k]];
  }
  const last = keys[keys.length - 1];
  if (Array.isArray(o) && /^\d+$/.test(last)) o[+last] = value;
  else o[last] = value;
  return true;
}

/**
 * Fold a run event into the changes shown (log entries, chart markers, counts): the events of one slider drag
 * (`drag: true`, closed by the final value without it) are one entry reading old before the drag → latest
 * value, at the drag's start; so is a change at the same step as the entry's last one (the server merged
 * them). A restart is an entry of its own. Folding entries again changes nothing. Pure: `list` is changed
 * in place.
 * @param {object[]} list the entries so far, oldest first
 * @param {object} m a `set` or `restart` event
 * @returns {{entry: object, merged: boolean}} the entry m went into, and whether it was there before
 */
export function foldSet(list, m) {
  const key = (e) => `${e.kind ?? "set"}|${e.scope}|${e.lane ?? ""}|${e.path}`;
  let last = null;
  if (m.kind !== "restart") {
    for (let i = list.length - 1; i >= 0 && !last; i--) if (key(list[i]) === key(m)) last = list[i];
  }
  if (last && (last.drag || last.lastStep === m.step)) {
    Object.assign(last, { new: m.new, drag: !!m.drag, lastStep: m.lastStep ?? m.step, parts: last.parts + (m.parts ?? 1) });
    return { entry: last, merged: true };
  }
  const entry = { ...m, drag: !!m.drag, lastStep: m.lastStep ?? m.step, parts: m.parts ?? 1 };
  list.push(entry);
  return { entry, merged: false };
}

export function createState({ cap = RING_CAP } = {}) {
  const s = {
    session: null, // SessionPublic
    role: "control",
    columns: [],
    ring: null,
    t: 0,
    step: 0,
    status: "ready",
    speed: 1,
    rtf: null,
    lanes: [], // per lane: {index, name, colour, hidden, controller, status, reason, metrics, access, n_rules, stability}
    events: [], // set and restart events (markers), a drag folded into one (foldSet): {id, t, step, scope, lane, path, old, new}
    log: [], // every event/error for the log
    plans: [], // per lane: list of plans (each with p_map and arc, the points of Pd it refers to)
    reference: null, // the reference path Pd as the server sends it: {span, closed, x, y}
    rules: [], // per lane: [4 wheels {id, centre, width, theta}]
    margins: [], // per lane: the stability-margin checks {t, rho, rho_fast, rho_bar, term} (newest last), alarm ρ̄
    view: { error_gain: 100, trail_seconds: 20 },
    seq: 0,
    frames: 0,
    dirty: true,
  };

  function resetRing(lanes) {
    const names = ["t"];
    for (let j = 0; j < lanes; j++) names.push(...laneColumns(j));
    s.ring = createRing(names, cap);
  }

  /** Take a SessionPublic; `keep` merges the live lane info (metrics, access) of the same lanes. */
  function applySession(session, keep = true) {
    s.session = session;
    s.status = session.status;
    s.speed = session.speed ?? s.speed;
    s.t = session.t ?? s.t;
    s.step = session.step ?? s.step;
    const old = keep ? s.lanes : [];
    s.lanes = (session.lanes || []).map((l, j) => ({ ...(old[j] || {}), ...l }));
  }

  /** The server's per-lane metrics of a hello or resync (the run so far). */
  function applyMetrics(metrics) {
    (metrics || []).forEach((m, j) => {
      if (s.lanes[j]) s.lanes[j].metrics = m;
    });
  }

  /** Replace (snapshot) or extend (frame) lane j's margin checks, keeping the newest MARGIN_CAP. */
  function addMargin(j, m, replace) {
    if (replace || !s.margins[j]) s.margins[j] = { t: [], rho: [], rho_fast: [], rho_bar: [], term: [], alarm: null };
    const cur = s.margins[j];
    if (!m || !m.t) return;
    if (Number.isFinite(m.alarm)) cur.alarm = m.alarm;
    for (const k of ["t", "rho", "rho_fast", "rho_bar", "term"]) {
      cur[k].push(...(m[k] || []));
      if (cur[k].length > MARGIN_CAP) cur[k].splice(0, cur[k].length - MARGIN_CAP);
    }
  }

  function applyHistory(history, events, plans, margins, stability) {
    resetRing(s.lanes.length);
    (stability || []).forEach((r, j) => s.lanes[j] && (s.lanes[j].stability = r));
    (margins || []).forEach((m, j) => s.lanes[j] && (s.lanes[j].margin = m));
    s.margins = [];
    s.lanes.forEach((_, j) => addMargin(j, margins?.[j], true));
    if (history && history.t) s.ring.push(history);
    s.events = [];
    for (const e of events || []) {
      if (e.kind === "disturb") s.events.push(e);
      else if (!e.kind || e.kind === "set" || e.kind === "restart") foldSet(s.events, e);
    }
    s.plans = plans || s.lanes.map(() => []);
    s.dirty = true;
  }

  const handlers = {
    hello(m) {
      s.role = m.role || "control";
      s.columns = m.columns || [];
      applySession(m.session, false);
      if (m.view) s.view = { ...s.view, ...m.view };
      s.rules = s.lanes.map(() => null);
      for (const r of m.rules || []) handlers.rules(r);
      applyHistory(m.history, m.events, m.plans, m.margins, m.stability);
      applyMetrics(m.metrics);
      if (m.reference) handlers.reference(m.reference);
      s.frames = 0;
    },
    frame(m) {
      if (!s.ring) resetRing(s.lanes.length);
      if (m.samples && m.samples.t && m.samples.t.length) s.ring.push(m.samples);
      s.seq = m.seq;
      s.t = m.t;
      s.step = m.step;
      s.status = m.status;
      if (m.speed !== undefined) s.speed = m.speed;
      s.rtf = m.rtf ?? s.rtf;
      for (const l of m.lanes || []) {
        s.lanes[l.index] = { ...(s.lanes[l.index] || {}), ...l };
        addMargin(l.index, l.margin, false);
      }
      s.frames += 1;
      s.dirty = true;
    },
    rules(m) {
      const cur = s.rules[m.lane];
      if (m.full || !cur) {
        s.rules[m.lane] = m.wheels.map((w) => ({ ...w }));
      } else {
        m.wheels.forEach((w, i) => {
          const base = cur[i];
          if (!base) return;
          const pos = new Map(base.id.map((id, k) => [id, k]));
          w.id.forEach((id, k) => {
            const p = pos.get(id);
            if (p !== undefined) base.theta[p] = w.theta[k];
          });
        });
      }
      s.rules.step = m.step;
    },
    reference(m) {
      s.reference = { span: m.span, closed: m.closed, x: Float64Array.from(m.x), y: Float64Array.from(m.y) };
      s.dirty = true;
    },
    plan(m) {
      while (s.plans.length <= m.lane) s.plans.push([]);
      if (m.plan) s.plans[m.lane].push(m.plan);
      else s.plans[m.lane].push(null);
      s.dirty = true;
    },
    event(m) {
      s.log.push({ ...m, at: Date.now() });
      if (m.kind === "restart" && s.lanes[m.lane]) {
        foldSet(s.events, m);
        const l = s.lanes[m.lane];
        const down = [...(l.down || []), ...(l.status === "diverged" && Number.isFinite(l.diverged_at) ? [[l.diverged_at, m.t]] : [])];
        s.lanes[m.lane] = { ...l, status: "running", reason: null, diverged_at: null, down }; // as the server's lanes[j].down
      } else if (m.kind === "set") {
        foldSet(s.events, m);
        const cfg = s.session?.config;
        if (cfg) {
          const target = m.scope === "lane" ? cfg.lanes?.[m.lane] : cfg.scenario;
          if (target) setPath(target, m.path, m.new);
        }
      } else if (m.kind === "disturb") {
        s.events.push(m);
      } else if (m.kind === "transport") {
        if (m.status) s.status = m.status;
        if (m.speed !== undefined) s.speed = m.speed;
      } else if (m.kind === "status" && m.lane !== null && m.lane !== undefined && s.lanes[m.lane]) {
        s.lanes[m.lane] = { ...s.lanes[m.lane], status: m.status, reason: m.reason ?? null };
      } else if ((m.kind === "breaks" || m.kind === "break") && s.session) {
        if (m.kind === "breaks") s.session.breaks = { rule_birth: m.rule_birth, divergence: m.divergence, replan: m.replan };
        else s.session.paused_on = m;
      } else if (m.kind === "view") {
        // every display option the event carries (the fields of ViewPublic, docs/protocol.md §4.2)
        for (const k of Object.keys(m)) if (!["type", "v", "id", "cid", "kind", "step", "t"].includes(k)) s.view[k] = m[k];
      }
      s.dirty = true;
    },
    resync(m) {
      if (m.session) applySession(m.session);
      s.t = m.t ?? s.t;
      s.step = m.step ?? s.step;
      s.status = m.status ?? s.status;
      applyHistory(m.history, m.events, m.plans, m.margins, m.stability);
      applyMetrics(m.metrics);
      if (m.reference) handlers.reference(m.reference);
      s.log.push({ kind: "resync", reason: m.reason, t: m.t, at: Date.now() });
    },
    error(m) {
      s.log.push({ ...m, kind: "error", at: Date.now() });
    },
  };

  /** Apply one server message; returns its type ("" when unknown). */
  function apply(msg) {
    const h = handlers[msg.type];
    if (!h) return "";
    h(msg);
    return msg.type;
  }

  return { state: s, apply, applySession };
}
