// Lane manager: add (SMC or SOFNN-SMC, preview on/off), clone, rename, recolour, hide, remove; restart a
// diverged lane.
// Adding, cloning and removing reset the session: the page says so and asks first.

import { confirmReset } from "./toast.js";
import { divergedLine, blamedTerm } from "./stability.js";

export const PALETTE = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000"];
const NAMES = ["blue", "vermillion", "green", "purple", "orange", "sky blue", "yellow", "black"];
const LABEL = { smc: "SMC", sofnn_smc: "SOFNN-SMC" };

function h(tag, props = {}, ...kids) {
  const e = Object.assign(document.createElement(tag), props);
  e.append(...kids.filter((k) => k !== null && k !== undefined));
  return e;
}

/**
 * @param {HTMLElement} el
 * @param {{lanes:()=>object[], config:()=>object, maxLanes:()=>number, canControl:()=>boolean,
 *          patch:(j:number, body:object)=>Promise, add:(body:object)=>Promise, remove:(j:number)=>Promise,
 *          set:(j:number, path:string, value:any)=>void, restart:(j:number)=>void}} io
 */
const NAME_MAX = 40; // LaneConfig.name's max_length, in characters (code points, as the server counts them)

/** A name field that holds NAME_MAX characters: maxLength counts UTF-16 units, so it cut "🤖…" names at 39. */
function nameField(props) {
  const input = h("input", { type: "text", ...props });
  input.addEventListener("input", () => {
    const chars = [...input.value];
    if (chars.length > NAME_MAX) input.value = chars.slice(0, NAME_MAX).join("");
  });
  return input;
}

export function createLanePanel(el, io) {
  let statusKey = "";

  /** The lanes' statuses on the side panel's "Lanes" tab ("1 diverged"); the rows re-rendered on a change. */
  function update() {
    const lanes = io.lanes();
    const key = lanes.map((l) => `${l.status}|${l.reason}`).join(";");
    if (key === statusKey) return;
    statusKey = key;
    const tab = document.getElementById("lanes-status");
    const bad = lanes.filter((l) => l.status === "diverged");
    const warn = lanes.filter((l) => l.status === "rule capacity reached");
    tab.hidden = !bad.length && !warn.length;
    // The number on the tab's icon, the words for assistive technology (the tab's title names the lanes).
    const [n, what] = bad.length ? [bad.length, "diverged"] : warn.length ? [warn.length, "at capacity"] : ["", ""];
    const words = document.createElement("span");
    words.className = "sr-only";
    words.textContent = what && ` ${what}`;
    tab.replaceChildren(String(n), words);
    tab.classList.toggle("bad", bad.length > 0);
    tab.title = [...bad, ...warn].map((l) => `${l.name}: ${l.reason || l.status}`).join("\n");
    render();
  }

  function render() {
    const lanes = io.lanes();
    const cfg = io.config();
    const ctl = io.canControl();
    el.replaceChildren();
    for (const l of lanes) {
      const lc = cfg?.lanes?.[l.index] || {};
      const row = h("div", { className: `lane-row${l.hidden ? " hidden-lane" : ""}` });
      row.style.setProperty("--lane", l.colour);
      row.dataset.lane = l.index;
      const name = nameField({ value: l.name, disabled: !ctl, title: "Rename (Enter)" });
      name.setAttribute("aria-label", `Name of lane ${l.index + 1}`);
      const rename = () => {
        const v = name.value.trim();
        if (v && v !== l.name) io.patch(l.index, { name: v });
        else name.value = l.name;
      };
      name.addEventListener("keydown", (e) => {
        e.stopPropagation();
        if (e.key === "Enter") name.blur();
      });
      name.addEventListener("blur", rename);
      const colour = h("select", { disabled: !ctl, title: "Lane colour (colour-blind-safe palette)" },
        ...PALETTE.map((c, k) => h("option", { value: c, textContent: `■ ${NAMES[k]}`, selected: c.toLowerCase() === String(l.colour).toLowerCase() })));
      if (!PALETTE.some((c) => c.toLowerCase() === String(l.colour).toLowerCase())) colour.prepend(h("option", { value: l.colour, textContent: `■ ${l.colour}`, selected: true }));
      colour.style.borderLeft = `8px solid ${l.colour}`; // the text stays in the ink colour, readable
      colour.setAttribute("aria-label", `Colour of ${l.name}`);
      colour.onchange = () => io.patch(l.index, { colour: colour.value });
      const kind = h("select", { disabled: !ctl, title: "Controller of this lane (changes live)" },
        ...Object.entries(LABEL).map(([v, t]) => h("option", { value: v, textContent: t, selected: (lc.controller || l.controller) === v })));
      kind.setAttribute("aria-label", `Controller of ${l.name}`);
      kind.onchange = () => io.set(l.index, "controller", kind.value);
      const hide = h("button", { className: "small", textContent: l.hidden ? "show" : "hide", disabled: !ctl, title: "Hide this lane in the scene and the charts (it keeps running)" });
      hide.onclick = () => io.patch(l.index, { hidden: !l.hidden });
      const clone = h("button", { className: "small", textContent: "clone", disabled: !ctl || lanes.length >= io.maxLanes() });
      clone.onclick = async () => {
        if (await confirmReset(`Cloning “${l.name}” adds a lane, which restarts the run at t = 0 for all lanes. Continue?`, "Clone and reset")) {
          io.add({ clone: l.index, name: `${l.name} copy`.slice(0, 40) });
        }
      };
      const rm = h("button", { className: "small", textContent: "remove", disabled: !ctl || lanes.length <= 1, title: lanes.length <= 1 ? "The last lane cannot be removed" : "Remove this lane (resets)" });
      rm.onclick = async () => {
        if (await confirmReset(`Removing “${l.name}” restarts the run at t = 0 for the remaining lanes. Continue?`, "Remove and reset")) io.remove(l.index);
      };
      const status = l.status && l.status !== "ready" ? ` · ${l.status}` : "";
      const diverged = l.status === "diverged" && l.reason;
      const meta = h("div", { className: `meta${l.status === "diverged" ? " bad" : ""}`, textContent: `${lc.preview ? "preview on" : "preview off"}${diverged ? "" : status}${l.reason && !diverged ? ` — ${l.reason}` : ""}` });
      if (diverged) meta.append(h("details", { className: "reason" }, h("summary", { className: "diverged-line", textContent: divergedLine(l.diverged_at, blamedTerm(l.stability, l.margin)) }), h("p", { className: "reason-text", textContent: l.reason })));
      const again = l.status === "diverged" ? h("button", { className: "small restart-lane", textContent: "restart", disabled: !ctl, title: `Restart ${l.name} from its start state at the current time, with its current settings (the other lanes go on)` }) : null;
      if (again) again.onclick = () => io.restart(l.index);
      row.append(h("span", { className: "swatch" }), name, kind, colour, hide, clone, rm, ...(again ? [again] : []), meta); // no "null"
      el.append(row);
    }
    const ctrl = h("select", {}, h("option", { value: "sofnn_smc", textContent: "SOFNN-SMC" }), h("option", { value: "smc", textContent: "SMC" }));
    ctrl.setAttribute("aria-label", "Controller of the new lane");
    const prev = h("input", { type: "checkbox" });
    const nm = nameField({ placeholder: "name" });
    nm.setAttribute("aria-label", "Name of the new lane");
    nm.addEventListener("keydown", (e) => e.stopPropagation());
    const add = h("button", { className: "primary", textContent: "Add lane", disabled: !ctl || lanes.length >= io.maxLanes() });
    add.onclick = async () => {
      const used = new Set(lanes.map((l) => String(l.colour).toLowerCase()));
      const colourNew = PALETTE.find((c) => !used.has(c.toLowerCase())) || PALETTE[lanes.length % PALETTE.length];
      const names = new Set(lanes.map((l) => l.name));
      let name = nm.value.trim() || `${LABEL[ctrl.value]}${prev.checked ? " PS" : ""}`;
      for (let k = 2; names.has(name); k++) name = `${nm.value.trim() || LABEL[ctrl.value]} ${k}`;
      if (await confirmReset(`Adding lane “${name}” restarts the run at t = 0 for all lanes. Continue?`, "Add and reset")) {
        io.add({ config: { name, controller: ctrl.value, preview: prev.checked, colour: colourNew } });
      }
    };
    el.append(
      h("div", { className: "lane-add" }, ctrl, h("label", { className: "inline" }, prev, "preview"), nm, add),
      h("p", { className: "hint", textContent: `Up to ${io.maxLanes()} lanes race in lockstep on the same scenario. Adding, cloning or removing a lane restarts the run; renaming, recolouring and hiding do not.` }),
    );
  }
  return { render, update };
}
