// Visible messages: every error, warning and confirmation the user should see, never a silent failure.

import { fmtAllowed } from "../format.js";

const box = () => document.getElementById("toasts");
const live = new Map(); // key → element, so a repeated message replaces itself

/**
 * Show a message. kind: "error" | "warn" | "ok" | "info". Errors stay until closed (or replaced by key).
 * @param {{allowed?:object, unit?:string, key?:string, timeout?:number}} opts
 */
export function notify(kind, text, opts = {}) {
  const el = document.createElement("div");
  el.className = `toast ${kind}`;
  el.setAttribute("role", kind === "error" ? "alert" : "status");
  el.dataset.kind = kind;
  const msg = document.createElement("div");
  msg.className = "msg";
  msg.textContent = text;
  el.appendChild(msg);
  const allowed = fmtAllowed(opts.allowed, opts.unit);
  if (allowed) {
    const a = document.createElement("div");
    a.className = "allowed";
    a.textContent = allowed;
    el.appendChild(a);
  }
  const x = document.createElement("button");
  x.className = "x";
  x.textContent = "×";
  x.setAttribute("aria-label", "Dismiss");
  x.onclick = () => dismiss();
  el.appendChild(x);
  if (opts.key && live.has(opts.key)) live.get(opts.key).remove();
  if (opts.key) live.set(opts.key, el);
  const b = box();
  b.appendChild(el);
  while (b.children.length > 5) b.firstElementChild.remove();
  const timeout = opts.timeout ?? (kind === "error" ? 12000 : kind === "warn" ? 8000 : 4000);
  let timer = timeout > 0 ? setTimeout(() => dismiss(), timeout) : null;
  function dismiss() {
    clearTimeout(timer);
    timer = null;
    el.remove();
    if (opts.key && live.get(opts.key) === el) live.delete(opts.key);
  }
  return { dismiss, el };
}

export function clearKey(key) {
  const el = live.get(key);
  if (el) el.remove();
  live.delete(key);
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
