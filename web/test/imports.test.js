// The page loads its modules without an import map (the Content-Security-Policy allows no inline script):
// every import in web/js names a relative path or an absolute one the server serves, and relative ones exist.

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
