// The Disturb panel (issue 13): a kick, a payload or inertia step, an uncertainty or friction step or ramp,
// sensor noise with a seed, applied now to the chosen lanes ("all lanes" by default), so one click gives
// "SMC vs SOFNN-SMC under the same kick". Forms come from the schema (disturbs.js); watchers see it disabled.

import { h } from "./dom.js";
import { checkDisturbance, disturbMessage, disturbanceForms, disturbanceText, targetsText } from "../disturbs.js";
import { notify } from "./toast.js";

/**
 * @param {HTMLElement} root
 * @param {{schema:object, send:(type:string, fields:object)=>string|null, lanes:()=>object[],
 *   events:()=>object[], canControl:()=>boolean}} io
 */
export function createDisturbPanel(root, io) {
  const forms = disturbanceForms(io.schema);
  const kind = h("select", { id: "disturb-kind", ariaLabel: "Disturbance" });
  kind.append(...forms.map((f) => new Option(f.label, f.kind)));
  const about = h("p", { className: "hint disturb-about" });
  const fields = h("div", { className: "disturb-fields" });
  const all = h("input", { type: "checkbox", id: "disturb-all", checked: true });
  const laneBoxes = h("div", { className: "disturb-lanes", role: "group", ariaLabel: "Target lanes" });
  const apply = h("button", { id: "disturb-apply", className: "primary", type: "submit", textContent: "Apply now" });
  const off = h("button", { id: "disturb-noise-off", type: "button", textContent: "Noise off" });
  const note = h("p", { className: "hint disturb-watch", textContent: "Watch link: only the teacher's control link disturbs the run.", hidden: true });
  const recent = h("ol", { className: "disturb-recent", id: "disturb-recent" });
  const box = h("fieldset", { className: "disturb-form" },
    h("label", { className: "teach-field" }, h("span", { textContent: "what" }), kind),
    about, fields,
    h("div", { className: "disturb-targets" }, h("label", { className: "inline" }, all, " all lanes"), laneBoxes),
    h("div", { className: "disturb-actions" }, apply, off));
  const form = h("form", { id: "disturb-form", noValidate: true }, box); // our check names the allowed range
  root.replaceChildren(
    h("h3", { textContent: "Disturb the run" }),
    h("p", { className: "hint", textContent: "Applied before the next step to the plant of the chosen lanes; the controllers keep their nominal model. Recorded in the run, so it replays." }),
    note, form, h("h4", { textContent: "Applied in this run" }), recent);

  const current = () => forms.find((f) => f.kind === kind.value) || forms[0];

  function showFields() {
    const f = current();
    about.textContent = f.description;
    fields.replaceChildren(...f.fields.map((x) => {
      const input = h("input", {
        type: "number", id: `disturb-${x.name}`, name: x.name, value: String(x.value), title: x.description,
        step: x.integer ? "1" : "any",
      });
      if (Number.isFinite(x.min)) input.setAttribute("min", String(x.min));
      if (Number.isFinite(x.max)) input.setAttribute("max", String(x.max));
      const unit = x.unit && x.unit !== "-" ? ` [${x.unit}]` : "";
      return h("label", { className: "teach-field", title: x.description }, h("span", { textContent: `${x.label}${unit}` }), input);
    }));
    off.hidden = f.kind !== "noise";
  }

  function render() {
    const lanes = io.lanes();
    const was = new Set([...laneBoxes.querySelectorAll("input:checked")].map((c) => +c.value));
    laneBoxes.replaceChildren(...lanes.map((l, j) => {
      const c = h("input", { type: "checkbox", value: String(j), checked: was.has(j), disabled: all.checked });
      return h("label", { className: "inline", title: l.controller }, c, ` ${l.name}`);
    }));
    update();
  }

  /** The role and the list of applied disturbances (newest first, at most 8). */
  function update() {
    const control = io.canControl();
    box.disabled = !control;
    note.hidden = control;
    const lanes = io.lanes();
    const name = (j) => lanes[j]?.name ?? `lane ${j}`;
    const done = io.events().filter((e) => e.kind === "disturb").slice(-8).reverse();
    recent.replaceChildren(...done.map((e) => h("li", {
      textContent: `${e.t.toFixed(2)} s · ${disturbanceText(e.disturbance)} · ${targetsText(e.lanes, lanes.length, name)}${e.scheduled ? " · scheduled" : ""}`,
    })));
  }

  function targets() {
    if (all.checked) return null;
    return [...laneBoxes.querySelectorAll("input:checked")].map((c) => +c.value);
  }

  function send(kindName, values) {
    const lanes = targets();
    if (lanes && !lanes.length) return notify("warn", "Pick at least one lane (or all lanes).", { key: "disturb" });
    io.send("disturb", disturbMessage(kindName, values, lanes));
  }

  form.addEventListener("submit", (e) => {
    e.preventDefault();
    const f = current();
    const values = Object.fromEntries(f.fields.map((x) => [x.name, fields.querySelector(`[name="${x.name}"]`).valueAsNumber]));
    const problem = checkDisturbance(f, values);
    if (problem) return notify("error", `Not applied: ${problem}`, { key: "disturb" });
    send(f.kind, values);
  });
  off.addEventListener("click", () => send("noise", { pose: 0, heading: 0, omega: 0, seed: 0 }));
  kind.addEventListener("change", showFields);
  all.addEventListener("change", () => {
    for (const c of laneBoxes.querySelectorAll("input")) c.disabled = all.checked;
  });
  showFields();
  return { render, update };
}
