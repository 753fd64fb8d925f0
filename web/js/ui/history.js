// Hand it out, part 1: undo / redo of this page's parameter changes (Ctrl+Z, Ctrl+Shift+Z), named
// snapshots of a lane's parameters (localStorage), and a shareable link of the scenario and lanes.

import { h, labelled } from "./dom.js";
import { createHistory } from "../teach/undo.js";
import { snapshotOf, changesTo, parseSnapshots, addSnapshot } from "../teach/snapshots.js";
import { shareOf, encodeShare } from "../teach/share.js";
import { notify } from "./toast.js";
import { watchOk } from "./role.js";

const SNAP_KEY = "omr.snapshots";

/**
 * @param {{bar:HTMLElement, panel:HTMLElement}} els undo bar (parameters tab) and the share panel
 * @param {{send:(type:string, fields:object)=>string|null, isMine:(cid:string)=>boolean, lanes:()=>object[],
 *          config:()=>object, baseline:()=>object|null, preset:()=>string|null, livePaths:()=>string[],
 *          canControl:()=>boolean}} io
 */
export function createHandout(els, io) {
  const hist = createHistory();
  const ours = new Set(); // cids of the undo/redo sets: not recorded again
  const undoBtn = h("button", { className: "small", id: "btn-undo", textContent: "↶ undo", title: "Undo the last parameter change (Ctrl+Z)" });
  const redoBtn = h("button", { className: "small", id: "btn-redo", textContent: "↷ redo", title: "Redo (Ctrl+Shift+Z)" });
  const sizes = h("span", { className: "teach-note", id: "undo-sizes" });
  els.bar.append(undoBtn, redoBtn, sizes);

  function sync() {
    const s = hist.sizes();
    undoBtn.disabled = !s.undo || !io.canControl();
    redoBtn.disabled = !s.redo || !io.canControl();
    sizes.textContent = s.undo || s.redo ? `${s.undo} to undo, ${s.redo} to redo` : "";
  }
  function go(which) {
    const c = which === "undo" ? hist.undo() : hist.redo();
    if (!c) return;
    const cid = io.send("set", c);
    if (cid) ours.add(cid);
    sync();
  }
  undoBtn.onclick = () => go("undo");
  redoBtn.onclick = () => go("redo");
  document.addEventListener("keydown", (e) => {
    if (!(e.ctrlKey || e.metaKey) || e.altKey || e.key.toLowerCase() !== "z" && e.key.toLowerCase() !== "y") return;
    if (e.target.closest?.("input[type=text], input[type=number], textarea, [contenteditable]")) return; // native undo there
    e.preventDefault();
    go(e.key.toLowerCase() === "y" || e.shiftKey ? "redo" : "undo");
  });

  /** Feed every server message: our own applied `set`s become undo entries. */
  function onMessage(m) {
    if (m.type === "hello" && !(m.events || []).length) hist.clear();
    if (m.type === "event" && m.kind === "set" && !m.resets && io.isMine(m.cid)) {
      if (ours.has(m.cid)) ours.delete(m.cid);
      else hist.record(m);
    }
    if (m.type === "error" && ours.has(m.cid)) ours.delete(m.cid);
    sync();
  }

  // Snapshots of a lane's live parameters.
  const laneSel = h("select", { id: "snap-lane" });
  const name = h("input", { type: "text", id: "snap-name", maxLength: 40, placeholder: "snapshot name" });
  name.addEventListener("keydown", (e) => e.stopPropagation());
  const save = h("button", { className: "small primary", id: "snap-save", textContent: "save snapshot" });
  const list = h("div", { id: "snap-list", className: "snap-list" });
  const load = () => parseSnapshots(localStorage.getItem(SNAP_KEY));
  function renderSnaps() {
    const was = laneSel.value; // the lane chosen stays chosen (a snapshot is applied to the lane shown)
    laneSel.replaceChildren(...io.lanes().map((l) => new Option(l.name, l.index)));
    if ([...laneSel.options].some((o) => o.value === was)) laneSel.value = was;
    const snaps = load();
    list.replaceChildren(...(snaps.length ? snaps.map((s) => {
      const apply = h("button", { className: "small", textContent: "apply to lane", disabled: !io.canControl() });
      apply.onclick = () => {
        const j = +laneSel.value;
        const todo = changesTo(s.params, io.config().lanes[j]);
        for (const c of todo) io.send("set", { scope: "lane", lane: j, path: c.path, value: c.value });
        notify("info", todo.length ? `“${s.name}”: ${todo.length} change(s) sent to ${io.lanes()[j]?.name}.` : `${io.lanes()[j]?.name} already has “${s.name}”.`);
      };
      const del = watchOk(h("button", { className: "small", textContent: "delete" })); // this browser's own list
      del.onclick = () => {
        localStorage.setItem(SNAP_KEY, JSON.stringify(load().filter((x) => x.name !== s.name)));
        renderSnaps();
      };
      return h("div", { className: "snap-item" }, h("span", { className: "snap-name", textContent: s.name, title: Object.entries(s.params).map(([k, v]) => `${k} = ${JSON.stringify(v)}`).join(", ") }), apply, del);
    }) : [h("p", { className: "teach-note", textContent: "No snapshots yet." })]));
  }
  save.onclick = () => {
    try {
      const j = +laneSel.value;
      const params = snapshotOf(io.config().lanes[j], io.livePaths());
      localStorage.setItem(SNAP_KEY, JSON.stringify(addSnapshot(load(), name.value || `${io.lanes()[j]?.name} ${new Date().toLocaleTimeString()}`, params)));
      name.value = "";
      renderSnaps();
    } catch (e) {
      notify("error", `Snapshot not saved: ${e.message}`);
    }
  };

  // Share link.
  const out = h("input", { type: "text", id: "share-url", readOnly: true });
  out.setAttribute("aria-label", "Share link");
  const share = h("button", { className: "small primary", id: "btn-share", textContent: "make share link" });
  share.onclick = async () => {
    const code = encodeShare(shareOf(io.config(), io.preset(), io.baseline()));
    out.value = `${location.origin}/?share=${code}`;
    out.select();
    try {
      await navigator.clipboard.writeText(out.value);
      notify("ok", "Share link copied: opening it starts a new session with this scenario and these lanes.");
    } catch {
      notify("info", "Share link ready: copy it from the box.");
    }
  };

  els.panel.append(
    h("section", { className: "teach-section" }, h("h3", { textContent: "Snapshots of a lane" }),
      watchOk(h("div", { className: "teach-row" }, labelled("lane", laneSel), name, save)), list),
    h("section", { className: "teach-section" }, h("h3", { textContent: "Share link" }),
      h("p", { className: "teach-note", textContent: "The scenario and every lane's parameters, as their difference from the preset, in the link itself: no server state is needed to open it." }),
      watchOk(h("div", { className: "teach-row" }, share)), watchOk(out)),
  );
  sync();
  return { onMessage, render: () => (renderSnaps(), sync()) };
}
