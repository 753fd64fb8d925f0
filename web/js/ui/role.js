// The page's role, shown in a pill ("control" / "watching"), and for a controller the session's watch link
// (GET /api/sessions/{sid}/watch-link, control role only), copied to the clipboard or shown to copy by hand.

import { notify, errorText } from "./toast.js";

/** Why a watcher's control is greyed out (its title, first line). */
export const WATCH_REASON = "Watch link: only the teacher's control link changes the run.";
const CONTROLS = "input, select, textarea, button";

/** Disable `c` for a watcher and put the reason first in its title, unless it (or a parent) is marked
 *  data-watch-ok: a view-only control (tabs, export, lesson navigation). */
function lock(c) {
  if (c.closest("[data-watch-ok]")) return;
  if (!c.disabled) c.disabled = true;
  if (!c.title.startsWith(WATCH_REASON)) c.title = c.title ? `${WATCH_REASON}\n${c.title}` : WATCH_REASON;
}

/** Mark `el` (and the controls in it) as usable by a watcher: it changes nothing on the server. */
export function watchOk(el) {
  el.dataset.watchOk = "";
  return el;
}

/**
 * A watcher's page (its role comes from the link's token and holds for the page's life): every control in
 * `roots` is disabled with the reason on hover, now and whenever a panel renders or re-enables one.
 * @param {HTMLElement[]} roots
 */
export function lockForWatcher(roots) {
  const lockIn = (node) => {
    if (!(node instanceof Element)) return;
    if (node.matches(CONTROLS)) lock(node);
    for (const c of node.querySelectorAll(CONTROLS)) lock(c);
  };
  const seen = new MutationObserver((records) => {
    for (const r of records) {
      if (r.type === "attributes") lockIn(r.target);
      else r.addedNodes.forEach(lockIn);
    }
  });
  for (const root of roots) {
    lockIn(root);
    seen.observe(root, { subtree: true, childList: true, attributes: true, attributeFilter: ["disabled"] });
  }
}

const TITLE = {
  control: "You control this session (with a server token: you opened the control link).",
  watch: "Watch link: you see the run live and can export it; only the teacher's control link changes it.",
};

/**
 * @param {HTMLElement} pill
 * @param {HTMLButtonElement} button
 * @param {{watchLink:()=>Promise<{path:string, watch_only:boolean}>}} io (for the current session)
 */
export function createRoleView(pill, button, io) {
  let asked = null; // the session whose watch link was asked for
  let link = null;

  /** Show the role of the current session's socket ("control" or "watch"); a controller asks once per
   *  session for its watch link, and the button shows only when the server has one (it runs with --token). */
  function show(role, sid) {
    pill.hidden = false;
    pill.dataset.role = role;
    pill.textContent = role === "watch" ? "watching" : "control";
    pill.title = TITLE[role] || "";
    if (role === "watch") {
      button.hidden = true;
      return;
    }
    if (asked === sid) return;
    asked = sid;
    link = null;
    button.hidden = true;
    io.watchLink().then((l) => {
      if (asked !== sid) return;
      link = l;
      button.hidden = !l.watch_only;
      if (!l.watch_only) pill.title = "This server has no --token: everyone who opens the page controls.";
    }, (e) => notify("error", `No watch link: ${errorText(e)}`, { key: "watch-link" }));
  }

  /** No valid token: say so in the pill; the message itself goes to a toast. */
  function denied() {
    pill.hidden = false;
    pill.dataset.role = "none";
    pill.textContent = "no access";
    pill.title = "This link has no valid token";
    button.hidden = true;
  }

  async function copy() {
    if (!link) return;
    const url = `${location.origin}${link.path}`;
    const note = "Watchers see the run and can export it, nothing more.";
    try {
      await navigator.clipboard.writeText(url);
      notify("ok", `Watch link copied: ${url}. ${note}`, { key: "watch-link", timeout: 10000 });
    } catch {
      // No clipboard (plain http on a LAN address is not a secure context): show it to copy by hand.
      notify("info", `Watch link (copy it): ${url}. ${note}`, { key: "watch-link", timeout: 0 });
    }
  }

  button.title = "Copy the link that lets others watch this session (they cannot change it)";
  button.onclick = (e) => {
    e.currentTarget.blur();
    copy();
  };
  return { show, denied };
}
