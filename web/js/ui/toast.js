// Visible messages: every error, warning and confirmation the user should see, never a silent failure.

import { fmtAllowed } from "../format.js";

const box = () => document.getElementById("toasts");
const live = new Map(); // key → {el, count, timer, dismiss}: a repeated message counts up instead of piling up
const MAX_SHOWN = 3;
const TIMEOUT = { error: 12000, warn: 8000, ok: 4000, info: 5000 };

function part(tag, cls, text) {
  const e = document.createElement(tag);
  e.className = cls;
  e.textContent = text;
  return e;
}

/**
 * Show a message. kind: "error" | "warn" | "ok" | "info". One toast per key (default: kind and text): a
 * repeat updates it and counts ("×3"), or with `update: true` only replaces its text (a progress report).
 * Every toast closes by itself after a while (errors 12 s), except those given `timeout: 0` (an error that
 * needs an answer); hovering holds the timer.
 * @param {{allowed?:object, unit?:string, key?:string, timeout?:number, update?:boolean}} opts
 */
export function notify(kind, text, opts = {}) {
  const key = opts.key || `${kind}|${text}`;
  const allowed = fmtAllowed(opts.allowed, opts.unit);
  const timeout = opts.timeout ?? TIMEOUT[kind] ?? 5000;
  const old = live.get(key);
  if (old && old.kind === kind) {
    if (!opts.update) old.count += 1;
    old.msg.textContent = text;
    old.allowed.textContent = allowed;
    old.allowed.hidden = !allowed;
    old.badge.textContent = `×${old.count}`;
    old.badge.hidden = old.count < 2;
    old.arm(timeout);
    return { dismiss: old.dismiss, el: old.el };
  }
  old?.dismiss();
  const el = document.createElement("div");
  el.className = `toast ${kind}`;
  el.setAttribute("role", kind === "error" ? "alert" : "status");
  el.dataset.kind = kind;
  const msg = part("div", "msg", text);
  const badge = part("span", "times", "");
  badge.hidden = true;
  const al = part("div", "allowed", allowed);
  al.hidden = !allowed;
  const x = part("button", "x", "×");
  x.setAttribute("aria-label", "Dismiss");
  el.append(badge, msg, al, x);
  const entry = { el, kind, msg, badge, allowed: al, count: 1, timer: null, left: timeout };
  entry.arm = (ms) => {
    clearTimeout(entry.timer);
    entry.left = ms;
    entry.timer = ms > 0 ? setTimeout(entry.dismiss, ms) : null;
  };
  entry.dismiss = () => {
    clearTimeout(entry.timer);
    el.remove();
    if (live.get(key) === entry) live.delete(key);
  };
  x.onclick = entry.dismiss;
  el.addEventListener("mouseenter", () => clearTimeout(entry.timer));
  el.addEventListener("mouseleave", () => entry.arm(entry.left > 0 ? Math.max(entry.left, 3000) : 0));
  live.set(key, entry);
  const b = box();
  b.appendChild(el);
  entry.arm(timeout);
  // At most MAX_SHOWN: the oldest that closes by itself goes first, then the oldest of all.
  while (b.children.length > MAX_SHOWN) {
    const entries = [...live.values()].filter((v) => v.el.parentNode === b);
    if (!entries.length) {
      b.firstElementChild.remove();
      continue;
    }
    (entries.find((v) => v.left > 0 && v !== entry) || entries[0]).dismiss();
  }
  return { dismiss: entry.dismiss, el };
}

export function clearKey(key) {
  live.get(key)?.dismiss();
}

/** Text for a server or page error object {code, field, message}. */
export function errorText(e) {
  const field = e.field && !["type", "body"].includes(e.field) ? ` (${e.field})` : "";
  return `${e.message || e.code || "error"}${field && !String(e.message || "").includes(e.field) ? field : ""}`;
}

/** Ask before something that resets the session; resolves true when the user agrees. */
export function confirmReset(text, okLabel = "Reset and apply", cancelLabel = "Cancel") {
  const dlg = document.getElementById("confirm");
  document.getElementById("confirm-text").textContent = text;
  document.getElementById("confirm-ok").textContent = okLabel;
  dlg.querySelector("button[value=cancel]").textContent = cancelLabel;
  return new Promise((resolve) => {
    dlg.onclose = () => resolve(dlg.returnValue === "ok");
    dlg.returnValue = "";
    // Open after the current key event: an Enter that committed a value must not also press "Cancel".
    setTimeout(() => dlg.showModal(), 0);
  });
}

/** Wrap an async action so that any failure is shown (never a silent failure). */
export function guard(label, fn) {
  return async (...a) => {
    try {
      return await fn(...a);
    } catch (e) {
      notify("error", `${label}: ${errorText(e)}`, { allowed: e.allowed });
      return undefined;
    }
  };
}
