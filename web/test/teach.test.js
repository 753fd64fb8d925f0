import { test } from "node:test";
import assert from "node:assert/strict";
import { halfSMS, lyapunovColumns, differentiate } from "../js/teach/lyapunov.js";
import { previewSteps } from "../js/teach/previewsteps.js";
import { parseLessonText } from "../js/teach/markdown.js";
import { createHistory } from "../js/teach/undo.js";
import { diffObject, mergeObject, shareOf, configOf, encodeShare, decodeShare, MAX_SHARE_CHARS } from "../js/teach/share.js";
import { snapshotOf, changesTo, parseSnapshots, addSnapshot } from "../js/teach/snapshots.js";
import { niceTicks, segments, chartSvg } from "../js/teach/svg.js";
import { scriptJson, compareRows } from "../js/teach/report.js";
import { readFileSync as readCatalogue } from "node:fs";

const catalogue = JSON.parse(readCatalogue(new URL("./fixtures/metrics.json", import.meta.url)));

const M = [[2, 0.5, 0, 0.1], [0.5, 3, 0.2, 0], [0, 0.2, 1, 0], [0.1, 0, 0, 4]];

test("eq. (22): ½ sᵀMs equals the explicit double sum and is ≥ 0 for SPD M", () => {
  const s = [0.3, -1.2, 2, 0.05];
  let v = 0;
  for (let a = 0; a < 4; a++) for (let b = 0; b < 4; b++) v += s[a] * M[a][b] * s[b];
  assert.ok(Math.abs(halfSMS(M, s) - v / 2) < 1e-12);
  for (let k = 0; k < 50; k++) assert.ok(halfSMS(M, [Math.sin(k), Math.cos(3 * k), k % 3 - 1, 0.1 * k]) >= 0);
});

test("eq. (27): band = |F − F̂| / λmin(H) and |s| is the Euclidean norm, per sample", () => {
  const cols = { s1: [3, 0], s2: [4, 0], s3: [0, 0], s4: [0, 1], F1: [1, 0], F2: [0, 0], F3: [0, 0], F4: [0, 0],
    F_hat1: [0, 0], F_hat2: [0, 0], F_hat3: [0, 0], F_hat4: [0, 2] };
  const r = lyapunovColumns((n) => cols[n], M, 20);
  assert.deepEqual([...r.sNorm], [5, 1]);
  assert.deepEqual([...r.band], [1 / 20, 2 / 20]);
  assert.ok(Math.abs(r.V[1] - 2) < 1e-12); // ½·M44·1²
  assert.equal(lyapunovColumns((n) => cols[n], M, 20, 1).V.length, 1);
});

test("ṡ by central differences matches d/dt sin t; a non-increasing time gives NaN", () => {
  const t = Array.from({ length: 200 }, (_, k) => k * 0.005);
  const d = differentiate(t, t.map(Math.sin));
  for (let k = 1; k < 199; k++) assert.ok(Math.abs(d[k] - Math.cos(t[k])) < 1e-5);
  const g = differentiate([0, 1, 1, 2], [0, 1, 2, 3]);
  assert.ok(Number.isNaN(g[2]) && Number.isFinite(g[0]));
});

test("preview steps follow eqs. (17)-(21): Pd(t_map), D_e, the curve from P0 to P_ety", () => {
  const plan = { t_start: 0, p0: [0.5, 0.2], p_vir: [0.8, 0], p_ety: [1.0, 0], t_map: 0.5, t_ety: 1.0, tf: 0.5, d_map: 0.2, D_e: 0.5, shift: 0,
    p_map: [0.5, 0], arc: { x: [0.5, 0.75, 1.0], y: [0, 0, 0] } };
  const st = previewSteps(plan, { kappa: 2, D_min: 0.5 });
  assert.equal(st.length, 4);
  assert.deepEqual(st[0].draw.map, [0.5, 0], "the plan's own p_map");
  assert.deepEqual(Array.from(st[1].draw.arc.x), [0.5, 0.75, 1.0], "the plan's own arc");
  assert.match(st[1].lines[0], /= 0\.500 m/);
  const c = st[3].draw.curve;
  assert.deepEqual([c.x[0], c.y[0], c.x.at(-1), c.y.at(-1)], [0.5, 0.2, 1, 0]);
  assert.ok(!st[2].draw.curve && st[2].draw.vir);
});

test("lesson text: paragraphs, **bold**, `code`; markup stays text", () => {
  const p = parseLessonText("a **b** `c`\n\n<img src=x onerror=alert(1)>");
  assert.deepEqual(p[0], [{ kind: "text", text: "a " }, { kind: "b", text: "b" }, { kind: "text", text: " " }, { kind: "code", text: "c" }]);
  assert.deepEqual(p[1], [{ kind: "text", text: "<img src=x onerror=alert(1)>" }]);
});

test("undo/redo: old value back, redo the new one; a slider burst is one entry; a new change clears redo", () => {
  let now = 0;
  const h = createHistory({ now: () => now });
  h.record({ scope: "lane", lane: 1, path: "k1", old: 3, new: 4 });
  now = 100;
  h.record({ scope: "lane", lane: 1, path: "k1", old: 4, new: 5 });
  now = 5000;
  h.record({ scope: "scenario", lane: null, path: "uncertainty.scale", old: 1, new: 2 });
  assert.deepEqual(h.sizes(), { undo: 2, redo: 0 });
  assert.deepEqual(h.undo(), { scope: "scenario", path: "uncertainty.scale", value: 1 });
  assert.deepEqual(h.undo(), { scope: "lane", lane: 1, path: "k1", value: 3 });
  assert.equal(h.undo(), null);
  assert.deepEqual(h.redo(), { scope: "lane", lane: 1, path: "k1", value: 5 });
  h.record({ scope: "lane", lane: 0, path: "k2", old: 3, new: 1 });
  assert.equal(h.redo(), null);
});

test("share: diff, encode, decode and merge give the same config back", () => {
  const base = { scenario: { dt: 1e-4, robot: { m: 10, Iz: 0.3 } }, lanes: [{ name: "A", k1: 3, H: [20, 20, 20, 20] }] };
  const cfg = { scenario: { dt: 1e-4, robot: { m: 12, Iz: 0.3 } }, lanes: [{ name: "A", k1: 5, H: [20, 20, 20, 20] }, { name: "B", k1: 3, H: [1, 2, 3, 4] }] };
  const sh = shareOf(cfg, "fig8_figure_eight", base);
  assert.deepEqual(sh.s, { robot: { m: 12 } });
  const back = configOf(decodeShare(encodeShare(sh)), base);
  assert.deepEqual(back, { ...cfg, preset: "fig8_figure_eight" });
  assert.deepEqual(diffObject({ a: [1, 2] }, { a: [1, 2] }), {});
  assert.deepEqual(mergeObject({ a: { b: 1 } }, { a: { c: 2 } }), { a: { b: 1, c: 2 } });
});

test("share: hostile links are refused with what is allowed", () => {
  const enc = (o) => encodeShare(o);
  const bad = [
    ["", /1 to 8192/], ["x".repeat(MAX_SHARE_CHARS + 1), /1 to 8192/], ["a+b/", /base64url/], [enc([1]), /v = 1/],
    [enc({ v: 1, p: null, s: {}, l: [{}], x: 1 }), /unknown keys/], [enc({ v: 1, p: "../x", s: {}, l: [{}] }), /preset name/],
    [enc({ v: 1, p: null, s: {}, l: [] }), /1 to 8 lane/], [enc({ v: 1, p: null, s: { a: { b: { c: { d: { e: { f: { g: 1 } } } } } } }, l: [{}] }), /deeper/],
    ["_w", /not base64url-encoded UTF-8 JSON/],
  ];
  for (const [s, re] of bad) assert.throws(() => decodeShare(s), re, s.slice(0, 20));
});

test("snapshots: live values only, changes only where they differ, stored text distrusted", () => {
  const lane = { name: "A", k1: 3, H: [20, 20, 20, 20], preview: false };
  const snap = snapshotOf(lane, ["name", "k1", "H", "preview"]);
  assert.deepEqual(snap, { k1: 3, H: [20, 20, 20, 20], preview: false });
  assert.deepEqual(changesTo({ k1: 5, H: [20, 20, 20, 20] }, lane), [{ path: "k1", value: 5 }]);
  assert.deepEqual(parseSnapshots("{bad"), []);
  assert.deepEqual(parseSnapshots(JSON.stringify([{ name: "ok", params: { k1: 1 } }, { name: "x", params: { "__proto__.a": 1 } }, { name: "", params: {} }])), [{ name: "ok", params: { k1: 1 } }]);
  const l = addSnapshot(addSnapshot([], "a", { k1: 1 }), "a", { k1: 2 });
  assert.deepEqual(l, [{ name: "a", params: { k1: 2 } }]);
  assert.throws(() => addSnapshot([], "  ", {}), /name/);
});

test("SVG: ticks cover the range, polylines split at NaN, labels are text nodes", () => {
  assert.deepEqual(niceTicks(0, 1), [0, 0.2, 0.4, 0.6, 0.8, 1]);
  assert.equal(segments([0, 1, 2, 3], [0, NaN, 1, 2], (x) => x, (y) => y).length, 2);
  const tree = chartSvg({ width: 400, height: 300, title: "<b>t</b>", x: { min: 0, max: 1 }, y: { min: -1, max: 1 },
    series: [{ label: "L0", stroke: "#000", xs: [0, 0.5, 1], ys: [0, 1, -1] }] });
  assert.equal(tree.tag, "svg");
  const all = [];
  const walk = (n) => (all.push(n), (n.children || []).forEach(walk));
  walk(tree);
  assert.ok(all.some((n) => n.tag === "text" && n.text === "<b>t</b>"));
  assert.equal(all.filter((n) => n.tag === "polyline").length, 1);
});

test("report: embedded JSON cannot close its script tag and parses back to the same value", () => {
  const v = { a: "</script><script>alert(1)</script>", b: "<!--", c: "\u2028&" };
  const s = scriptJson(v);
  assert.ok(!/[<>&\u2028]/.test(s));
  assert.deepEqual(JSON.parse(s), v);
});

test("compare: ratio live / saved per lane and metric", () => {
  const rows = compareRows([{ name: "A", metrics: { rms_e_p: 2, effort: 1 } }], [{ name: "A0", metrics: { rms_e_p: 4, effort: 0 } }], catalogue, ["rms_e_p", "effort"]);
  assert.equal(rows[0].ratio, 0.5);
  assert.ok(Number.isNaN(rows[1].ratio));
});

test("a share link of a preset keeps the preset's scheduled disturbances", () => {
  const kick = { at: 10, lanes: null, disturbance: { kind: "kick", impulse: 20, direction: 90, yaw_impulse: 0 } };
  const base = { scenario: { dt: 1e-4 }, lanes: [{ name: "A", k1: 3 }], disturbances: [kick] };
  const back = configOf({ p: "fig8_kick", s: {}, l: [{ k1: 4 }] }, base);
  assert.deepEqual(back.disturbances, [kick]);
  assert.equal(back.lanes[0].k1, 4);
  assert.equal(configOf({ s: {}, l: [{}] }, { scenario: {}, lanes: [{}] }).disturbances, undefined);
});
