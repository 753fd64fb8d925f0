// Transport bar: play/pause, step, reset, run to end, speed, seek slider, time readout, keyboard
// shortcuts (space: play/pause, r: reset, →: step), and the scene's error magnification.

import { fmtTime, fmtNum } from "../format.js";
import { WATCH_REASON } from "./role.js";

const $ = (id) => document.getElementById(id);

/** Error gain on a log slider 10^0 … 10^4. */
export const gainFromSlider = (p) => Math.round(10 ** +p);
export const sliderFromGain = (g) => Math.log10(Math.max(1, g));

const NOT_TYPED = new Set(["checkbox", "radio", "button", "submit", "reset", "file", "color"]);

/** Whether a key pressed in `el` belongs to it (typing in a field or a select, moving a slider with the
 *  arrows): then the transport leaves it alone. Buttons, checkboxes and the page itself do not keep it. */
export function typing(el, key) {
  if (!el || el.isContentEditable) return !!el;
  const tag = el.tagName;
  if (tag === "TEXTAREA" || tag === "SELECT") return true;
  if (tag !== "INPUT") return false;
  if (el.type === "range") return key !== " ";
  return !NOT_TYPED.has(el.type);
}

/**
 * @param {{send:(type:string, fields?:object)=>string, state:()=>object, canControl:()=>boolean,
 *   mayDiscard:(action:string, ok:string)=>Promise<boolean>, dropLater:(t:number)=>Promise<boolean>}} io
 *   mayDiscard asks before the run is thrown away; dropLater whether a seek drops the changes recorded after t
 */
export function createTransport(io) {
  const play = $("btn-play");
  const seek = $("seek");
  const time = $("time");
  const speed = $("speed");
  const status = $("status");
  const gain = $("error-gain");
  const gainOut = $("error-gain-out");
  let seeking = false;
  let gainTimer = null;
  const controls = [play, $("btn-step"), $("btn-reset"), $("btn-end"), speed, seek];
  const titles = controls.map((c) => c.title);
  let held = null; // why the page has no run to drive (null: a session's state has arrived)

  /** Hold every transport control disabled, with `why` on hover (waiting for the server, no session); null: let
   *  go, the next update() sets them from the session's state. */
  function hold(why) {
    held = why;
    controls.forEach((c, i) => Object.assign(c, { disabled: why !== null || c.disabled, title: why ?? titles[i] }));
  }

  const running = () => ["running"].includes(io.state().status);
  const toggle = () => io.send(running() ? "pause" : "play");
  const step = () => io.send("step");
  const reset = async () => {
    if (await io.mayDiscard("Reset", "Reset")) io.send("reset");
  };

  // Transport buttons give the focus back so that space always means play/pause.
  const press = (fn) => (e) => {
    fn();
    e.currentTarget.blur();
  };
  play.onclick = press(toggle);
  $("btn-step").onclick = press(step);
  $("btn-reset").onclick = press(reset);
  $("btn-end").onclick = press(() => io.send("run_to_end"));
  speed.onchange = () => io.send("speed", { speed: +speed.value });
  seek.addEventListener("input", () => {
    seeking = true;
    const H = io.state().session?.horizon || 0;
    time.textContent = `→ ${fmtTime((+seek.value / 1000) * H)}`;
  });
  seek.addEventListener("change", async () => {
    seeking = false;
    const H = io.state().session?.horizon || 0;
    const t = +((+seek.value / 1000) * H).toFixed(4);
    io.send("seek", (await io.dropLater(t)) ? { t, drop_later: true } : { t });
  });
  gain.addEventListener("input", () => {
    const g = gainFromSlider(gain.value);
    gainOut.textContent = String(g);
    clearTimeout(gainTimer);
    gainTimer = setTimeout(() => io.send("view", { error_gain: g }), 80);
  });

  const isSpace = (e) => e.key === " " || e.code === "Space";
  document.addEventListener("keydown", (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey || typing(e.target, e.key)) return;
    if (isSpace(e)) e.preventDefault(); // whatever has focus: a focused button is not clicked again by Space
    if (!io.canControl()) return;
    if (isSpace(e)) {
      if (!e.repeat) toggle();
    } else if (e.key === "r" || e.key === "R") {
      e.preventDefault();
      reset();
    } else if (e.key === "ArrowRight") {
      e.preventDefault();
      step();
    }
  });

  // A button activates on Space's keyup: the keydown's preventDefault above stops it, this is the second lock.
  document.addEventListener("keyup", (e) => {
    if (isSpace(e) && !typing(e.target, e.key) && e.target?.tagName === "BUTTON") e.preventDefault();
  });

  /** Refresh the readouts from the state (called once per animation frame at most). */
  function update() {
    const s = io.state();
    const H = s.session?.horizon || 0;
    const isRun = s.status === "running";
    if (play.dataset.icon !== String(isRun)) {
      play.dataset.icon = String(isRun);
      play.querySelector(".icon-play").toggleAttribute("hidden", isRun);
      play.querySelector(".icon-pause").toggleAttribute("hidden", !isRun);
    }
    play.setAttribute("aria-label", isRun ? "Pause" : "Play");
    if (!seeking) {
      seek.value = H ? Math.round((1000 * s.t) / H) : 0;
      const rtf = isRun && Number.isFinite(s.rtf) ? ` · ${fmtNum(s.rtf, 2)}×` : "";
      time.textContent = `${fmtTime(s.t)} / ${fmtTime(H)}${rtf}`;
    }
    if (document.activeElement !== speed && String(+speed.value) !== String(s.speed)) {
      const opt = [...speed.options].find((o) => +o.value === +s.speed);
      if (opt) speed.value = opt.value;
    }
    if (held !== null) return; // the status pill and the controls' titles say why (hold)
    play.title = isRun ? "Pause (space)" : "Play (space)";
    const nDiv = s.lanes.filter((l) => l.status === "diverged").length;
    const diverged = nDiv > 0;
    status.textContent = s.status + (diverged ? ` · ${nDiv} diverged` : "");
    status.title = s.lanes.filter((l) => l.reason).map((l) => `${l.name}: ${l.reason}`).join("\n");
    status.dataset.level = diverged ? "bad" : isRun ? "ok" : s.status === "finished" ? "warn" : "idle";
    const ctl = io.canControl();
    for (const c of controls) c.disabled = !ctl;
    const done = s.status === "finished";
    $("btn-step").disabled = !ctl || isRun || done;
    play.disabled = !ctl || done;
    $("btn-end").disabled = !ctl || done;
    if (done) play.title = "The run is finished: reset (r) or seek back to play again";
    if (!ctl) controls.forEach((c, i) => { c.title = `${WATCH_REASON}\n${i === 0 ? play.title : titles[i]}`; });
  }

  function setGain(g) {
    if (document.activeElement === gain) return;
    gain.value = sliderFromGain(g);
    gainOut.textContent = String(Math.round(g));
  }

  return { update, setGain, hold };
}
