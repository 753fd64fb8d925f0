// Schema → control descriptors, value checks and slider mapping. Pure module: never touches `document`.
//
// The server's config schema is pydantic's JSON schema with annotations (design.md §2): x-group, x-scope
// (scenario | lane), x-live, x-unit, x-scale: log. Paths are dotted and relative to the scope.

export { checkValue, crossCheck } from "./checks.js";

export const GROUPS = [
  "robot", "outer loop", "inner loop", "fuzzy network", "preview", "uncertainty", "trajectory",
  "initial pose", "simulation",
];

const SYMBOLS = {
  Gamma_r: "Γr", Mt: "Mt", Mt1: "Mt1", mu: "μ", Iz: "Iz", Iw: "Iw", theta: "θ", kappa: "κ", D_min: "D_min",
  eps_lag: "ε_lag", tf_floor: "t_f floor", H: "H", k1: "k1", k2: "k2", k3: "k3", lx: "lx", ly: "ly",
  rule_offset: "new-rule offset", rule_width: "new-rule width σ", rule_capacity: "rule capacity",
};

/** Lane fields the lane manager owns; the parameter panel does not show them. */
export const LANE_META = new Set(["name", "colour", "color", "controller"]);

function resolve(root, node) {
  let n = node;
  for (let guard = 0; n && n.$ref && guard < 20; guard++) {
    const parts = n.$ref.replace(/^#\//, "").split("/");
    let target = root;
    for (const p of parts) target = target?.[p];
    const { $ref, ...rest } = n;
    n = { ...target, ...rest };
  }
  if (n && Array.isArray(n.allOf) && n.allOf.length === 1) {
    const { allOf, ...rest } = n;
    n = { ...resolve(root, allOf[0]), ...rest };
  }
  return n;
}

function ann(node, key) {
  return node[`x-${key}`] ?? node.json_schema_extra?.[`x-${key}`];
}

function leafKind(root, node) {
  const variants = (node.anyOf || node.oneOf || [node]).map((v) => resolve(root, v));
  const vec = variants.find((v) => v.type === "array");
  if (vec) return { kind: "vector", base: variants.find((v) => v.type === "number") || resolve(root, vec.items || {}), vec };
  const v = variants.find((x) => x.type && x.type !== "null") || variants[0];
  if (v.enum || v.const !== undefined) return { kind: "enum", base: v };
  if (v.type === "boolean") return { kind: "bool", base: v };
  if (v.type === "integer") return { kind: "integer", base: v };
  if (v.type === "number") return { kind: "number", base: v };
  return { kind: "text", base: v };
}

function humanise(key) {
  return SYMBOLS[key] || key.replace(/_/g, " ");
}

function makeControl(root, node, path, scope, group) {
  const { kind, base, vec } = leafKind(root, node);
  const key = path.split(".").pop();
  const pick = (k) => node[k] ?? base[k];
  const c = {
    path, scope, group, kind, key,
    label: SYMBOLS[key] || node.title || humanise(key),
    help: node.description || base.description || "",
    unit: ann(node, "unit") ?? node.unit ?? base["x-unit"] ?? "",
    live: ann(node, "live") !== false,
    log: ann(node, "scale") === "log",
    default: node.default,
  };
  if (kind === "enum") c.options = base.enum || [base.const];
  if (kind === "vector") c.length = vec.minItems || vec.maxItems || 4;
  if (kind === "number" || kind === "integer" || kind === "vector") {
    const gt = pick("exclusiveMinimum");
    const lt = pick("exclusiveMaximum");
    c.min = gt ?? pick("minimum");
    c.max = lt ?? pick("maximum");
    c.exclusiveMin = gt !== undefined;
    c.exclusiveMax = lt !== undefined;
    Object.assign(c, sliderRange(c));
  }
  if (kind === "text") {
    c.minLength = base.minLength;
    c.maxLength = base.maxLength;
    c.pattern = base.pattern;
  }
  return c;
}

/** Slider span: the allowed range, narrowed around the default when it spans decades on a linear scale. */
export function sliderRange(c) {
  const d = Array.isArray(c.default) ? +c.default[0] : +c.default;
  let lo = Number.isFinite(c.min) ? c.min : Number.isFinite(d) ? Math.min(0, d) : 0;
  let hi = Number.isFinite(c.max) ? c.max : Number.isFinite(d) && d !== 0 ? Math.abs(d) * 10 : 1;
  if (c.log) {
    if (!(lo > 0)) lo = Number.isFinite(d) && d > 0 ? d / 1e4 : 1e-6;
    return { sliderMin: lo, sliderMax: hi };
  }
  if (Number.isFinite(d) && d > 0 && lo >= 0 && hi / d > 50) hi = Math.max(10 * d, lo + 1);
  if (Number.isFinite(d) && d < 0 && lo / d > 50) lo = 10 * d;
  return { sliderMin: lo, sliderMax: hi };
}

/**
 * Walk the schema and return control descriptors, ordered by group.
 * Accepts a RunConfig schema (properties.scenario + properties.lanes) or {scenario, lane} sub-schemas.
 */
export function controlsFromSchema(schema) {
  const root = schema.schema || schema;
  const out = [];
  function walk(node, prefix, scope, group) {
    const n = resolve(root, node);
    const g = ann(n, "group") ?? group;
    const s = ann(n, "scope") ?? scope;
    if (n.type === "object" || n.properties) {
      for (const [k, child] of Object.entries(n.properties || {})) {
        walk(child, prefix ? `${prefix}.${k}` : k, s, g);
      }
      return;
    }
    if (s === "lane" && LANE_META.has(prefix)) return;
    if (!g || prefix === "preset") return;
    out.push(makeControl(root, n, prefix, s, g));
  }
  const props = root.properties || {};
  if (props.scenario && props.lanes) {
    walk(props.scenario, "", "scenario", undefined);
    const lanes = resolve(root, props.lanes);
    walk(lanes.items || lanes, "", "lane", undefined);
  } else if (schema.scenario || schema.lane) {
    if (schema.scenario) walk(schema.scenario, "", "scenario", undefined);
    if (schema.lane) walk(schema.lane, "", "lane", undefined);
  } else {
    walk(root, "", "scenario", undefined);
  }
  const rank = (g) => (GROUPS.indexOf(g) < 0 ? GROUPS.length : GROUPS.indexOf(g));
  return out.map((c, i) => ({ ...c, order: i })).sort((a, b) => rank(a.group) - rank(b.group) || a.order - b.order);
}

/** Controls grouped for display: [{group, controls}] in GROUPS order. */
export function groupControls(controls) {
  const m = new Map();
  for (const c of controls) {
    if (!m.has(c.group)) m.set(c.group, []);
    m.get(c.group).push(c);
  }
  return [...m].map(([group, cs]) => ({ group, controls: cs }));
}

/** Slider position in [0, 1000] for a value (log or linear). */
export function toSlider(c, v) {
  const lo = c.sliderMin;
  const hi = c.sliderMax;
  if (!Number.isFinite(v)) return 0;
  const f = c.log ? (Math.log(Math.max(v, lo)) - Math.log(lo)) / (Math.log(hi) - Math.log(lo)) : (v - lo) / (hi - lo);
  return Math.round(1000 * Math.min(1, Math.max(0, f)));
}

/** Value for a slider position, rounded to 3 significant digits (whole numbers for integers). */
export function fromSlider(c, pos) {
  const f = pos / 1000;
  const lo = c.sliderMin;
  const hi = c.sliderMax;
  let v = c.log ? Math.exp(Math.log(lo) + f * (Math.log(hi) - Math.log(lo))) : lo + f * (hi - lo);
  if (c.kind === "integer") return Math.round(v);
  if (v !== 0) v = +v.toPrecision(3);
  if (c.exclusiveMin && v <= c.min) v = c.min + (hi - lo) * 1e-3;
  if (c.exclusiveMax && v >= c.max) v = c.max - (hi - lo) * 1e-3;
  return v;
}

/** Read a dotted path from a config object. */
export function getPath(obj, path) {
  return path.split(".").reduce((o, k) => (o === undefined || o === null ? undefined : o[k]), obj);
}

/** Deep-equal for the "changed" badge (numbers compared to 12 digits). */
export function sameValue(a, b) {
  if (Array.isArray(a) || Array.isArray(b)) {
    const A = Array.isArray(a) ? a : [a, a, a, a];
    const B = Array.isArray(b) ? b : [b, b, b, b];
    return A.length === B.length && A.every((x, i) => sameValue(x, B[i]));
  }
  if (typeof a === "number" && typeof b === "number") return Math.abs(a - b) <= 1e-12 * Math.max(1, Math.abs(a), Math.abs(b));
  return a === b;
}
