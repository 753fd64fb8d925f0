// Parameter panel generated from the server's config schema: grouped by x-group, per lane (side by side)
// where x-scope says lane, live changes throttled while dragging, resetting changes confirmed first.
// (The stability ratios and margin come from the server: ui/stability.js.)

import { groupControls, getPath } from "../controls.js";
import { createCell } from "./paramcell.js";
import { confirmReset, notify } from "./toast.js";

const HIDDEN = new Set(["speed"]); // transport owns the speed

/** An element with a class and text (never markup: names come from clients and files). */
function tag(name, className, text = "") {
  const e = document.createElement(name);
  if (className) e.className = className;
  e.textContent = text;
  return e;
}

/** The group an SMC lane does not use (it has no fuzzy network, method.md §4-5). */
const SOFNN_ONLY = "fuzzy network";

/** A greyed cell in place of a control the lane's controller does not use. */
function notApplicable(c, lane) {
  const na = document.createElement("div");
  na.className = "cell na";
  na.dataset.path = c.path;
  na.dataset.lane = String(lane.index);
  na.style.setProperty("--lane", lane.colour);
  Object.assign(na.style, { color: "#8a8f98", fontStyle: "italic", alignSelf: "center" });
  na.textContent = "n/a for SMC";
  na.title = `${lane.name} is an SMC lane: it has no fuzzy network, so ${c.label} is not used.`;
  return na;
}

/**
 * @param {HTMLElement} el panel container
 * @param {{controls:object[], config:()=>object, lanes:()=>object[], baseline:()=>object,
 *          send:(scope:string, lane:number|null, path:string, value:any, drag:boolean)=>string,
 *          canControl:()=>boolean}} io
 */
export function createParamPanel(el, io) {
  const cells = []; // {cell, c, lane}
  const pending = new Map(); // "scope|lane|path" → value being dragged (for the cross-field checks)
  const cidCell = new Map();
  const lastSent = new Map();
  let openGroups = new Set(["outer loop", "inner loop", "fuzzy network"]);

  const keyOf = (scope, lane, path) => `${scope}|${lane ?? ""}|${path}`;

  /** Lanes side by side while each column gets --col-w; more wrap, each cell named (app.css, .stacked). */
  function fit() {
    const n = io.lanes().length;
    const css = getComputedStyle(el);
    const need = n * parseFloat(css.getPropertyValue("--col-w")) + (n - 1) * parseFloat(css.getPropertyValue("--col-gap"));
    if (el.clientWidth > 0) el.classList.toggle("stacked", el.clientWidth < need);
  }
  new ResizeObserver(fit).observe(el);

  function valueOf(c, lane) {
    const cfg = io.config();
    if (!cfg) return undefined;
    const k = keyOf(c.scope, lane, c.path);
    if (pending.has(k)) return pending.get(k);
    return getPath(c.scope === "lane" ? cfg.lanes?.[lane] : cfg.scenario, c.path);
  }

  function baselineOf(c, lane) {
    const b = io.baseline();
    const v = b ? getPath(c.scope === "lane" ? b.lanes?.[lane] : b.scenario, c.path) : undefined;
    return v === undefined ? c.default : v;
  }

  async function commit(c, lane, v, final) {
    if (!io.canControl()) {
      notify("warn", "This is a watch link: parameters cannot be changed from here (the teacher's control link can).", { key: "watch" });
      refresh(true);
      return;
    }
    if (!c.live && final) {
      const where = c.scope === "lane" ? ` of lane ${io.lanes()[lane]?.name}` : "";
      const ok = await confirmReset(`Changing “${c.label}”${where} resets the session: the run restarts at t = 0 with the new value and the charts are cleared. Apply it?`);
      if (!ok) {
        pending.delete(keyOf(c.scope, lane, c.path));
        refresh(true);
        return;
      }
    }
    const k = keyOf(c.scope, lane, c.path);
    const text = JSON.stringify(v);
    const prev = lastSent.get(k);
    if (final && prev?.final && prev.text === text && performance.now() - prev.at < 1000) {
      // This exact final value was just sent (Enter, then blur): wait for its echo. A drag's values go with
      // drag: true and its last one without, which ends the drag (the server's one event per drag).
      const hit = cidCell.get(prev.cid);
      if (hit) hit.final = true;
      else pending.delete(k);
      return;
    }
    if (c.path === "preview" && v === false && final) {
      notify("info", "Preview off: any Bezier plan in progress is dropped and the reference jumps back to Pd(t).", { key: "preview-off" });
    }
    const cid = io.send(c.scope, c.scope === "lane" ? lane : null, c.path, v, !final);
    lastSent.set(k, { text, at: performance.now(), cid, final });
    const entry = cells.find((x) => x.c === c && x.lane === lane);
    if (entry) cidCell.set(cid, { entry, final, key: k });
    else if (final) pending.delete(k);
  }

  function build() {
    lastSent.clear();
    el.replaceChildren();
    cells.length = 0;
    const lanes = io.lanes();
    const n = lanes.length;
    const heads = document.createElement("div");
    heads.className = "lane-heads";
    heads.style.setProperty("--n", n);
    for (const l of lanes) {
      const s = document.createElement("span");
      s.style.setProperty("--lane", l.colour);
      s.textContent = l.name;
      s.title = `${l.name} (${l.controller === "smc" ? "SMC" : "SOFNN-SMC"}${l.preview ? ", preview" : ""})`;
      heads.append(s);
    }
    for (const { group, controls } of groupControls(io.controls.filter((c) => !HIDDEN.has(c.path)))) {
      const det = document.createElement("details");
      det.dataset.group = group;
      det.open = openGroups.has(group);
      det.addEventListener("toggle", () => (det.open ? openGroups.add(group) : openGroups.delete(group)));
      const sum = document.createElement("summary");
      const scope = controls[0].scope === "lane" ? "per lane" : "shared";
      const resets = controls.every((c) => !c.live) ? " · changes reset" : "";
      sum.append(group, tag("span", "gtag", `${scope}${resets}`));
      det.append(sum);
      if (controls.some((c) => c.scope === "lane") && n > 1) det.append(heads.cloneNode(true));
      for (const c of controls) {
        const row = document.createElement("div");
        row.className = "param";
        row.dataset.path = c.path;
        const head = document.createElement("div");
        head.className = "param-head";
        const changed = tag("span", "badge changed", "changed");
        changed.hidden = true;
        head.append(tag("span", "name", c.label), tag("span", "unit", c.unit ? `[${c.unit}]` : ""));
        if (!c.live) head.append(Object.assign(tag("span", "badge resets", "resets"), { title: "Changing this restarts the run" }));
        head.append(changed);
        const help = document.createElement("div");
        help.className = "help";
        help.textContent = c.help;
        const wrap = document.createElement("div");
        wrap.className = "cells";
        const targets = c.scope === "lane" ? lanes.map((l) => l.index) : [null];
        wrap.style.setProperty("--n", targets.length);
        for (const lane of targets) {
          const L = lane === null ? null : lanes.find((l) => l.index === lane);
          if (L?.controller === "smc" && c.group === SOFNN_ONLY) {
            const na = notApplicable(c, L);
            if (n > 1) na.prepend(tag("span", "cell-lane", L.name));
            wrap.append(na);
            continue;
          }
          const cell = createCell(c, { colour: L?.colour, laneIndex: lane, label: L?.name }, {
            get: () => valueOf(c, lane),
            baseline: () => baselineOf(c, lane),
            context: () => ({ ...(c.scope === "lane" ? io.config()?.lanes?.[lane] : io.config()?.scenario), ...pendingFor(c.scope, lane) }),
            preview: (v) => pending.set(keyOf(c.scope, lane, c.path), v),
            commit: (v, final) => commit(c, lane, v, final),
          });
          if (L && n > 1) cell.el.prepend(tag("span", "cell-lane", L.name));
          wrap.append(cell.el);
          cells.push({ cell, c, lane, row });
        }
        row.append(head, help, wrap);
        det.append(row);
      }
      el.append(det);
    }
    fit();
    refresh(true);
  }

  function pendingFor(scope, lane) {
    const out = {};
    for (const [k, v] of pending) {
      const [s, l, p] = k.split("|");
      if (s === scope && String(lane ?? "") === l) out[p] = v;
    }
    return out;
  }

  function refresh(force = false) {
    const changedRows = new Map();
    for (const { cell, row } of cells) {
      const changed = cell.update(force);
      changedRows.set(row, (changedRows.get(row) || false) || !!changed);
    }
    for (const [row, changed] of changedRows) row.querySelector(".badge.changed").hidden = !changed;
  }

  /** An `event` or `error` answering one of our cids. */
  function answer(cid, error) {
    const hit = cidCell.get(cid);
    if (!hit) return false;
    cidCell.delete(cid);
    if (error) {
      hit.entry.cell.showError(error);
      pending.delete(keyOf(hit.entry.c.scope, hit.entry.lane, hit.entry.c.path));
      refresh(true);
    } else if (hit.final) {
      hit.entry.cell.showError(null);
      // The value shown stays the user's until the server confirms it, then follows the config.
      if (lastSent.get(hit.key)?.cid === cid) pending.delete(hit.key);
      refresh();
    }
    return true;
  }

  return { build, refresh, answer };
}
