// The page loads its modules without an import map (the Content-Security-Policy allows no inline script):
// every import in web/js names a relative path or an absolute one the server serves, relative ones exist, and
// every name imported from one of our modules is exported by it (a missing name fails the whole page).

import { test } from "node:test";
import assert from "node:assert/strict";
import { existsSync, readdirSync, readFileSync, statSync } from "node:fs";
import { dirname, join, relative } from "node:path";
import { fileURLToPath } from "node:url";

const WEB = fileURLToPath(new URL("..", import.meta.url));
const SERVED = ["/vendor/uplot/"]; // mounted by server/main.py from node_modules

function jsFiles(dir) {
  return readdirSync(dir).flatMap((name) => {
    const p = join(dir, name);
    if (statSync(p).isDirectory()) return jsFiles(p);
    return p.endsWith(".js") ? [p] : [];
  });
}

test("every import of web/js resolves in the browser", () => {
  const bad = [];
  for (const file of jsFiles(join(WEB, "js"))) {
    for (const [, spec] of readFileSync(file, "utf8").matchAll(/^\s*(?:import|export)\b[^"']*?from\s+["']([^"']+)["']/gm)) {
      const where = `${relative(WEB, file)}: ${spec}`;
      if (spec.startsWith(".")) {
        if (!existsSync(join(dirname(file), spec))) bad.push(`${where} (no such file)`);
      } else if (!SERVED.some((p) => spec.startsWith(p)) && !(spec.startsWith("/js/") && existsSync(join(WEB, spec)))) {
        bad.push(`${where} (a bare or unserved specifier)`);
      }
    }
  }
  assert.deepEqual(bad, []);
});

/** Names a module exports: declarations, `export { a, b as c }` lists, and "default". */
function exportsOf(text) {
  const names = new Set();
  for (const [, n] of text.matchAll(/^export\s+(?:async\s+)?(?:const|let|var|function\*?|class)\s+([A-Za-z_$][\w$]*)/gm)) names.add(n);
  for (const [, list] of text.matchAll(/^export\s*\{([^}]*)\}/gm)) {
    for (const part of list.split(",")) if (part.trim()) names.add(part.trim().split(/\s+as\s+/).pop());
  }
  if (/^export\s+default\b/m.test(text)) names.add("default");
  return names;
}

test("every name imported from our own modules is exported there", () => {
  const bad = [];
  for (const file of jsFiles(join(WEB, "js"))) {
    const text = readFileSync(file, "utf8");
    for (const [, what, spec] of text.matchAll(/^\s*import\s+([^"';]+?)\s+from\s+["'](\.[^"']+)["']/gm)) {
      const target = join(dirname(file), spec);
      if (!existsSync(target)) continue; // reported by the test above
      const exported = exportsOf(readFileSync(target, "utf8"));
      const named = (what.match(/\{([^}]*)\}/)?.[1] ?? "").split(",").map((p) => p.trim().split(/\s+as\s+/)[0]).filter(Boolean);
      const wanted = [...named, ...(/^[A-Za-z_$][\w$]*/.test(what.trim()) && !what.trim().startsWith("{") ? ["default"] : [])];
      for (const n of wanted) if (!exported.has(n)) bad.push(`${relative(WEB, file)}: ${n} from ${spec}`);
    }
  }
  assert.deepEqual(bad, []);
});
