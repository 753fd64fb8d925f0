// The lesson panel: lessons/*.json served by GET /api/lessons, one at a time (previous / next), each with
// "load this preset" and "apply this change". Lesson text is data: it is built with DOM nodes only.

import { h } from "./dom.js";
import { parseLessonText } from "../teach/markdown.js";
import { notify, errorText, confirmReset } from "./toast.js";
import { watchOk } from "./role.js";

const KEY = "omr.lesson";

function paragraphs(text) {
  return parseLessonText(text).map((tokens) => h("p", {}, ...tokens.map((t) =>
    t.kind === "b" ? h("strong", { textContent: t.text }) : t.kind === "code" ? h("code", { textContent: t.text }) : document.createTextNode(t.text))));
}

/**
 * @param {HTMLElement} el
 * @param {{api:object, preset:()=>string|null, laneName:(j:number)=>string, running:()=>{t:number, events:number}, loadPreset:(name:string)=>Promise<void>,
 *          set:(change:object)=>void, showChart:(name:string)=>void, canControl:()=>boolean}} io
 */
export function createLessonPanel(el, io) {
  let lessons = [];
  let k = Math.max(0, +(localStorage.getItem(KEY) || 0) || 0);
  const body = h("div", { className: "lesson-body", id: "lesson-body" });
  const pick = h("select", { id: "lesson-pick" });
  pick.setAttribute("aria-label", "Lesson");
  const prev = h("button", { className: "small", textContent: "◀ previous", id: "lesson-prev" });
  const next = h("button", { className: "small", textContent: "next ▶", id: "lesson-next" });
  const problems = h("div", { className: "lesson-problems", id: "lesson-problems" });
  el.append(watchOk(h("div", { className: "lesson-nav" }, prev, pick, next)), body, problems); // reading is for everyone

  async function load() {
    try {
      const res = await io.api.lessons();
      lessons = res.lessons;
      problems.replaceChildren(...res.problems.map((p) => h("p", { className: "teach-warn", textContent: `lessons/${p.file} was left out: ${p.message}` })));
    } catch (e) {
      body.replaceChildren(h("p", { textContent: `The lessons are unavailable: ${errorText(e)}` }));
      return;
    }
    pick.replaceChildren(...lessons.map((l, i) => new Option(`${i + 1}. ${l.figure ? `${l.figure}: ` : ""}${l.title}`, i)));
    show(Math.min(k, lessons.length - 1));
  }

  async function loadPreset(l) {
    const r = io.running();
    if ((r.t > 0 || r.events) && !(await confirmReset(`Load the preset “${l.preset}” for this lesson? The current run (t = ${r.t.toFixed(2)} s) is not saved.`, "Load preset"))) return;
    await io.loadPreset(l.preset);
    if (l.chart) io.showChart(l.chart);
  }

  function show(i) {
    if (!lessons.length) {
      body.replaceChildren(h("p", { textContent: "No lessons: add JSON files to the lessons/ folder (README, “Lessons”)." }));
      return;
    }
    k = Math.max(0, Math.min(i, lessons.length - 1));
    localStorage.setItem(KEY, String(k));
    pick.value = String(k);
    prev.disabled = k === 0;
    next.disabled = k === lessons.length - 1;
    const l = lessons[k];
    const here = io.preset() === l.preset;
    const loadBtn = h("button", { className: here ? "small" : "small primary", id: "lesson-load", textContent: here ? "reload this preset" : "load this preset" });
    loadBtn.disabled = !io.canControl();
    const c = l.change;
    const apply = c && h("button", { className: "small primary", id: "lesson-apply", textContent: "apply this change", disabled: !here || !io.canControl(),
      title: here ? "Send this change to the running session" : "Load the lesson's preset first" });
    loadBtn.onclick = () => {
      if (apply) apply.disabled = true; // until the new session is shown (a change now would go to the old one)
      loadPreset(l).catch((e) => notify("error", `Could not load the preset: ${errorText(e)}`)).finally(() => show(k));
    };
    if (apply) apply.onclick = () => {
      io.set(c);
      if (l.chart) io.showChart(l.chart);
    };
    const exact = c ? `${c.scope === "lane" ? `lane ${c.lane} (${io.laneName(c.lane)}) · ` : "scenario · "}${c.path} = ${JSON.stringify(c.value)}` : "";
    body.replaceChildren(
      h("h3", { textContent: l.title }),
      h("p", { className: "lesson-meta", textContent: `${l.figure || ""} · preset ${l.preset}${here ? " (loaded)" : ""}` }),
      h("div", { className: "lesson-actions" }, loadBtn),
      ...paragraphs(l.text),
      c ? h("section", { className: "lesson-step" }, h("h4", { textContent: "What to change" }),
        c.label ? h("p", { textContent: c.label }) : null, h("p", {}, h("code", { textContent: exact })), apply) : null,
      l.question ? h("section", { className: "lesson-step" }, h("h4", { textContent: "Question" }), ...paragraphs(l.question)) : null,
      l.expect || l.claim_texts?.length ? h("details", { className: "lesson-step" }, h("summary", { textContent: "What the class should see" }), ...paragraphs(l.expect || ""),
        l.claim_texts?.length ? h("p", { className: "teach-note", textContent: "Measured on the engine by the lesson's test (README “Lessons”):" }) : null,
        l.claim_texts?.length ? h("ul", { className: "lesson-claims" }, ...l.claim_texts.map((t) => h("li", { textContent: t }))) : null) : null,
    );
  }
  prev.onclick = () => show(k - 1);
  next.onclick = () => show(k + 1);
  pick.onchange = () => show(+pick.value);
  return { load, refresh: () => show(k) };
}
