// The recipe "Add a chart" (docs/architecture.md §4): a module in js/charts/ exporting create…Chart(el, lanes,
// ctx), its entry in PANES of js/chartset.js, a tab and a pane in index.html. Each step left out fails here
// by name; the recipe's signature is checked against the factories it describes.

import { test } from "node:test";
import assert from "node:assert/strict";
import { readdirSync, readFileSync } from "node:fs";
import { join } from "node:path";
import { fileURLToPath } from "node:url";

const WEB = fileURLToPath(new URL("..", import.meta.url));
const read = (p) => readFileSync(join(WEB, p), "utf8");
const chartset = read("js/chartset.js");
const html = read("index.html");
const recipe = readFileSync(join(WEB, "..", "docs", "architecture.md"), "utf8");

/** PANES of chartset.js: name → [element id, factory name]. */
function panes() {
  const body = chartset.match(/const PANES = \{([^}]*)\}/)[1];
  return Object.fromEntries([...body.matchAll(/(\w+): \["([\w-]+)", (\w+)\]/g)].map(([, n, id, f]) => [n, [id, f]]));
}

/** Each factory a chart module exports: name → {file, params}. */
function factories() {
  const out = {};
  for (const file of readdirSync(join(WEB, "js/charts")).filter((f) => f.endsWith(".js"))) {
    const text = read(`js/charts/${file}`);
    for (const [, name, params] of text.matchAll(/^export function (create\w*Chart)\(([^)]*)\)/gm)) {
      out[name] = { file, params: params.split(",").map((p) => p.trim()).filter(Boolean) };
    }
  }
  return out;
}

/** The names of the chart card's tabs (data-tabs="charts") and its panes. */
function card() {
  const tablist = html.match(/data-tabs="charts">([\s\S]*?)<\/nav>/)[1];
  const tabs = [...tablist.matchAll(/data-tab="(\w+)"/g)].map((m) => m[1]);
  const paneIds = {};
  const parts = html.split(/<div class="chart-pane" data-pane="/).slice(1);
  for (const part of parts) {
    const name = part.match(/^(\w+)"/)[1];
    paneIds[name] = [...part.split(/<div class="chart-pane"/)[0].matchAll(/id="([\w-]+)"/g)].map((m) => m[1]);
  }
  return { tabs, paneIds };
}

test("PANES is read from chartset.js (the parse below sees every entry)", () => {
  const p = panes();
  assert.ok(Object.keys(p).length >= 6, JSON.stringify(p));
  assert.deepEqual(p.errors, ["chart-errors", "createErrorsChart"]);
});

test("every pane of PANES has its factory imported from js/charts/, a tab and a pane holding its element", () => {
  const made = factories();
  const { tabs, paneIds } = card();
  for (const [name, [id, factory]] of Object.entries(panes())) {
    assert.ok(made[factory], `${name}: ${factory} is exported by no module of js/charts/`);
    const from = new RegExp(`import \\{[^}]*\\b${factory}\\b[^}]*\\} from "\\./charts/${made[factory].file}"`);
    assert.match(chartset, from, `${name}: chartset.js does not import ${factory} from ./charts/${made[factory].file}`);
    assert.ok(tabs.includes(name), `${name}: no tab data-tab="${name}" in the chart card of index.html`);
    assert.ok(paneIds[name]?.includes(id), `${name}: no <div class="chart-pane" data-pane="${name}"> holding #${id}`);
  }
});

test("every tab of the chart card has a pane, and every pane is built (PANES, or a panel module)", () => {
  const { tabs, paneIds } = card();
  const p = panes();
  for (const name of tabs) assert.ok(paneIds[name], `tab ${name} has no pane`);
  const ui = readdirSync(join(WEB, "js/ui")).map((f) => read(`js/ui/${f}`));
  for (const [name, ids] of Object.entries(paneIds)) {
    const owned = p[name] || ids.some((id) => ui.some((text) => text.includes(`"${id}"`)));
    assert.ok(owned, `pane ${name}: none of ${ids} is built by PANES or by a js/ui module`);
  }
});

test("every chart module's factory is used by the page", () => {
  const ui = readdirSync(join(WEB, "js/ui")).map((f) => read(`js/ui/${f}`));
  const inPanes = new Set(Object.values(panes()).map(([, f]) => f));
  for (const [factory, { file }] of Object.entries(factories())) {
    if (file === "timechart.js") continue; // the time-chart builder the other charts compose
    const called = [chartset, ...ui].some((t) => new RegExp(`\\b${factory}\\(`).test(t));
    assert.ok(inPanes.has(factory) || called, `${factory} (${file}) is in no PANES entry and built by no module`);
  }
});

test("the recipe's factory signature is the factories' (docs/architecture.md §4 Add a chart)", () => {
  const stated = recipe.match(/\*\*Add a chart\.\*\*[\s\S]*?`create\.\.\.Chart\(([^)]*)\)`/);
  assert.ok(stated, "architecture.md's chart recipe states no create...Chart(...) signature");
  const params = stated[1].split(",").map((p) => p.trim());
  const made = factories();
  for (const [, factory] of Object.values(panes())) assert.deepEqual(made[factory].params, params, factory);
});
