// The tiny Markdown subset of lesson texts: paragraphs (blank line), **bold** and `code`. Pure module: it
// returns tokens; ui/lessons.js builds DOM nodes from them with textContent (never markup).

const SPAN = /(\*\*[^*\n]{1,400}\*\*|`[^`\n]{1,200}`)/;

/**
 * @param {string} text lesson text (bounded by the server to 4000 characters)
 * @returns {{kind:"text"|"b"|"code", text:string}[][]} one token list per paragraph
 */
export function parseLessonText(text) {
  return String(text ?? "").slice(0, 8000).split(/\n\s*\n/).map((p) => p.trim()).filter(Boolean).map((p) =>
    p.split(SPAN).filter((x) => x !== "").map((x) => {
      if (x.length > 4 && x.startsWith("**") && x.endsWith("**")) return { kind: "b", text: x.slice(2, -2) };
      if (x.length > 2 && x.startsWith("`") && x.endsWith("`")) return { kind: "code", text: x.slice(1, -1) };
      return { kind: "text", text: x.replace(/\s*\n\s*/g, " ") };
    }));
}
