// Every string from a client or a file (lane and run names, event values, error texts) reaches the DOM as
// text: the page's code never parses markup and never runs code from strings, and index.html carries no
// inline script or handler (the Content-Security-Policy forbids them; see server/api/security.py).

import { test } from "node:test";
import assert from "node:assert/strict";
import { readdirSync, readFileSync, statSync } from "node:fs";
import { join, relative } from "node:path";
import { fileURLToPath } from "node:url";

const WEB = fileURLToPath(new URL("..", import.meta.url));

/** Sinks that parse markup or evaluate code, and `h("a", {innerHTML: …})`-style property bags. */
const SINKS = [
  /\b(innerHTML|srcdoc)\b/,
  /\bouterHTML\s*(=(?!=)|:)/, // setting it; reading it serialises a document built from nodes (the report)
  /\binsertAdjacentHTML\b/,
  /\bcreateContextualFragment\b/,
  /\bDOMParser\b/,
  /\bdocument\.(write|writeln)\b/,
  /\beval\s*\(/,
  /\bnew\s+Function\b/,
  /\bset(Timeout|Interval)\s*\(\s*["'`]/,
  /setAttribute\(\s*["'`]on/i,
  /\.on\w+\s*=\s*["'`]/,
];

function jsFiles(dir) {
  return readdirSync(dir).flatMap((name) => {
    const p = join(dir, name);
    if (statSync(p).isDirectory()) return jsFiles(p);
    return p.endsWith(".js") ? [p] : [];
  });
}

/** The offending lines of a source text, as "file:line: text". */
export function markupSinks(file, text) {
  const out = [];
  text.split("\n").forEach((line, k) => {
    const code = line.replace(/^\s*(\/\/|\*).*$/, "").replace(/\s\/\/\s.*$/, ""); // comments may name the sinks
    if (SINKS.some((re) => re.test(code))) out.push(`${file}:${k + 1}: ${line.trim()}`);
  });
  return out;
}

test("the detector finds each sink (so the scan below can fail)", () => {
  const bad = [
    "el.innerHTML = `<b>${name}</b>`;",
    "el.insertAdjacentHTML('beforeend', s);",
    "a.outerHTML = s;",
    "h('div', { innerHTML: s });",
    "document.write(s);",
    "eval(s);",
    "setTimeout('go()', 5);",
    "new Function(s)();",
    "b.setAttribute('onclick', s);",
    "b.onclick = 'go()';",
    "new DOMParser().parseFromString(s, 'text/html');",
  ];
  for (const line of bad) assert.equal(markupSinks("x.js", line).length, 1, line);
  assert.deepEqual(markupSinks("x.js", "el.textContent = name; // not innerHTML\nb.onclick = () => go();"), []);
});

test("web/js never turns strings into markup or code", () => {
  const hits = jsFiles(join(WEB, "js")).flatMap((f) => markupSinks(relative(WEB, f), readFileSync(f, "utf8")));
  assert.deepEqual(hits, []);
});

test("index.html has no inline script, handler or javascript: URL", () => {
  const html = readFileSync(join(WEB, "index.html"), "utf8");
  const scripts = [...html.matchAll(/<script\b([^>]*)>([\s\S]*?)<\/script>/gi)];
  for (const [, attrs, body] of scripts) {
    assert.match(attrs, /\bsrc="\/[^"]+"/, `script without src: ${attrs}`);
    assert.equal(body.trim(), "");
  }
  assert.doesNotMatch(html, /\son[a-z]+\s*=/i);
  assert.doesNotMatch(html, /javascript:/i);
  assert.doesNotMatch(html, /\sstyle\s*=/i);
});
