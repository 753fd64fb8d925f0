// One editable cell of the parameter panel (one parameter, one lane or the scenario): slider + numeric
// entry (log slider for x-scale: log), checkbox or select; "changed" badge, per-parameter reset,
// refusal of out-of-range entries with the allowed range shown.

import { toSlider, fromSlider, sameValue } from "../controls.js";
import { checkValue, crossCheck } from "../checks.js";
import { fmtInput, parseNum, fmtAllowed } from "../format.js";

const THROTTLE_MS = 120;

function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (v !== undefined && v !== null && v !== false) e.setAttribute(k, v === true ? "" : v);
  }
  for (const k of kids) if (k !== null && k !== undefined) e.append(k);
  return e;
}

/**
 * A press on a slider does not jump its value to the pointer (a 60 px slider spans decades, so a press
 * moved 3 to 0): dragging moves it by the distance dragged, like a knob; `input` and `change` fire as
 * for a native drag (change once, when a moved drag ends). The keyboard works as before.
 * @param {HTMLInputElement} slider a range input with min 0, max 1000
 */
function dragByDistance(slider) {
  let drag = null;
  slider.style.touchAction = "none";
  slider.addEventListener("pointerdown", (e) => {
    if (e.button !== 0) return;
    e.preventDefault(); // no native jump to the pointer
    slider.focus();
    slider.setPointerCapture(e.pointerId);
    drag = { x: e.clientX, pos: +slider.value, moved: false };
  });
  slider.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const pos = Math.round(Math.min(1000, Math.max(0, drag.pos + ((e.clientX - drag.x) * 1000) / Math.max(1, slider.clientWidth))));
    if (pos === +slider.value) return;
    drag.moved = true;
    slider.value = String(pos);
    slider.dispatchEvent(new Event("input"));
  });
  const end = () => {
    const moved = drag?.moved;
    drag = null;
    if (moved) slider.dispatchEvent(new Event("change"));
  };
  slider.addEventListener("pointerup", end);
  slider.addEventListener("pointercancel", end);
}

/**
 * @param {object} c control descriptor (controls.js)
 * @param {{colour?:string, laneIndex?:number, label?:string}} who
 * @param {{get:()=>any, baseline:()=>any, context:()=>object, commit:(v:any, final:boolean)=>void, preview:(v:any)=>void}} io
 */
export function createCell(c, who, io) {
  const root = el("div", { class: "cell", "data-path": c.path, "data-lane": who.laneIndex ?? "" });
  if (who.colour) root.style.setProperty("--lane", who.colour);
  const err = el("div", { class: "err", role: "alert", hidden: true });
  const reset = el("button", { class: "reset small", title: "Reset to the preset value", "aria-label": `Reset ${c.label}`, hidden: true }, "↺");
  const aria = `${c.label}${who.label ? ` (${who.label})` : ""}`;
  let editing = false;
  let last = 0;
  let timer = null;
  let inputs = [];
  let slider = null;

  function showError(e) {
    if (!e) {
      root.classList.remove("invalid");
      err.hidden = true;
      err.textContent = "";
      return;
    }
    root.classList.add("invalid");
    err.hidden = false;
    const allowed = fmtAllowed(e.allowed, c.unit);
    err.textContent = `${e.message}${allowed ? ` — ${allowed}` : ""}`;
  }

  function validate(v) {
    return checkValue(c, v) || crossCheck(c, Array.isArray(v) ? v[0] : v, io.context());
  }

  function submit(v, final) {
    const e = validate(v);
    showError(e);
    if (e) return false;
    io.preview(v);
    const now = performance.now();
    clearTimeout(timer);
    if (final || !c.live) {
      if (final) io.commit(v, true);
      return true;
    }
    const send = () => {
      last = performance.now();
      io.commit(v, false);
    };
    if (now - last >= THROTTLE_MS) send();
    else timer = setTimeout(send, THROTTLE_MS - (now - last));
    return true;
  }

  const numeric = c.kind === "number" || c.kind === "integer" || c.kind === "vector";
  if (numeric) {
    slider = el("input", { type: "range", min: 0, max: 1000, step: 1, "aria-label": `${aria} slider` });
    const scalarOf = (v) => (Array.isArray(v) ? +v[0] : +v);
    const wrap = (x) => (c.kind === "vector" ? [x, x, x, x] : x);
    dragByDistance(slider);
    slider.addEventListener("focus", () => (editing = true));
    slider.addEventListener("blur", () => {
      editing = false;
      update();
    });
    slider.addEventListener("input", () => {
      editing = true;
      const v = fromSlider(c, +slider.value);
      inputs[0].value = fmtInput(v);
      if (c.live) submit(wrap(v), false);
      else io.preview(wrap(v));
    });
    slider.addEventListener("change", () => {
      editing = document.activeElement === slider;
      submit(wrap(fromSlider(c, +slider.value)), true);
    });
    const box = el("input", { type: "text", inputmode: "decimal", "aria-label": aria, spellcheck: "false", autocomplete: "off" });
    const enter = () => {
      const v = parseNum(box.value);
      if (submit(wrap(v), true)) slider.value = toSlider(c, v);
    };
    box.addEventListener("focus", () => (editing = true));
    box.addEventListener("blur", () => {
      editing = false;
      if (parseNum(box.value) !== scalarOf(io.get())) enter();
      else showError(null);
    });
    box.addEventListener("keydown", (e) => {
      if (e.key === "Enter") enter();
      if (e.key === "Escape") {
        showError(null);
        box.value = fmtInput(scalarOf(io.get()));
      }
      e.stopPropagation();
    });
    inputs = [box];
    root.append(el("div", { class: "row" }, slider, box, reset));
    if (c.kind === "vector") {
      const per = el("div", { class: "vec", hidden: true });
      const wheelBoxes = [0, 1, 2, 3].map((i) => {
        const b = el("input", { type: "text", inputmode: "decimal", "aria-label": `${aria} wheel ${i + 1}`, title: `wheel ${i + 1}` });
        b.addEventListener("focus", () => (editing = true));
        b.addEventListener("keydown", (e) => e.stopPropagation());
        b.addEventListener("change", () => {
          editing = false;
          submit(wheelBoxes.map((x) => parseNum(x.value)), true);
        });
        return b;
      });
      per.append(...wheelBoxes);
      const toggle = el("button", { class: "link", type: "button" }, "per wheel");
      toggle.onclick = () => (per.hidden = !per.hidden);
      root.append(toggle, per);
      inputs.push(...wheelBoxes);
    }
  } else if (c.kind === "bool") {
    const cb = el("input", { type: "checkbox", "aria-label": aria });
    cb.addEventListener("change", () => submit(cb.checked, true));
    inputs = [cb];
    root.append(el("label", { class: "row" }, cb, el("span", {}, "on"), reset));
  } else if (c.kind === "enum") {
    const sel = el("select", { "aria-label": aria }, ...c.options.map((o) => el("option", { value: o }, String(o))));
    sel.addEventListener("change", () => submit(sel.value, true));
    inputs = [sel];
    root.append(el("div", { class: "row" }, sel, reset));
  }
  root.append(err);

  reset.onclick = () => {
    const b = io.baseline();
    if (b !== undefined) submit(b, true);
  };

  /** Refresh from the current config (skipped while the user edits this cell). */
  function update(force = false) {
    if (editing && !force) return;
    const v = io.get();
    if (numeric) {
      const s = Array.isArray(v) ? +v[0] : +v;
      slider.value = toSlider(c, s);
      inputs[0].value = fmtInput(s);
      if (c.kind === "vector" && Array.isArray(v)) v.forEach((x, i) => (inputs[i + 1].value = fmtInput(+x)));
    } else if (c.kind === "bool") inputs[0].checked = !!v;
    else if (c.kind === "enum") inputs[0].value = v;
    const b = io.baseline();
    const changed = b !== undefined && v !== undefined && !sameValue(v, b);
    reset.hidden = !changed;
    root.classList.toggle("changed", changed);
    return changed;
  }

  return { el: root, update, showError, get editing() { return editing; } };
}
