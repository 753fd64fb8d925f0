// Schema → control descriptors, value checks and slider mapping. Pure module: never touches `document`.
//
// The page uses the schema as the server sends it (omr_core.config.config_schema, docs/protocol.md §4.1): one
// control per entry of `x-parameters` (its label, unit, bounds, slider span `span`, live flag), the groups
// in the order of `x-groups`, and the cross-field rules of `x-rules` (checks.js applies them). Nothing about a
// parameter is written here a second time. Paths are dotted and relative to the scope.

export { checkValue, crossCheck } from "./checks.js";

/** Lane fields the lane manager owns; the parameter panel does not show them. */
const LANE_META = new Set(["name", "colour", "controller"]);

const KINDS = { number: "number", integer: "integer", array: "vector", boolean: "bool", string: "text" };

function makeControl(p, rules) {
  const kind = p.enum ? "enum" : KINDS[p.type];
  const c = {
    path: p.path, scope: p.scope, group: p.group, kind, key: p.path.split(".").pop(),
    label: p.label, help: p.description || "", unit: p.unit || "", live: p.live, log: p.scale === "log",
    default: p.default,
    rules: rules.filter((r) => r.scope === p.scope && r.fields.includes(p.path)),
  };
  if (kind === "enum") c.options = p.enum;
  if (kind === "vector") c.length = p.items;
  if (p.span) {
    Object.assign(c, { min: p.minimum, max: p.maximum, exclusiveMin: p.exclusive_minimum, exclusiveMax: p.exclusive_maximum });
    [c.sliderMin, c.sliderMax] = p.span;
  }
  if (kind === "text") Object.assign(c, { minLength: p.min_length, maxLength: p.max_length, pattern: p.pattern });
  return c;
}

/**
 * Control descriptors of the schema's `x-parameters`, in the group order of `x-groups` (then schema order).
 * Accepts the `GET /api/schema` answer ({schema: ...}) or the config schema itself. Each control carries the
 * rules of `x-rules` that involve it, with the bounds of every field they name (`rule.bounds[field]`).
 */
export function controlsFromSchema(answer) {
  const schema = answer.schema || answer;
  const params = schema["x-parameters"] || [];
  const groups = schema["x-groups"] || [];
  const bounds = (scope, f) => {
    const p = params.find((q) => q.scope === scope && q.path === f);
    return p && { min: p.minimum, max: p.maximum, exclusive_min: p.exclusive_minimum, exclusive_max: p.exclusive_maximum };
  };
  const rules = (schema["x-rules"] || []).map((r) => ({ ...r, bounds: Object.fromEntries(r.fields.map((f) => [f, bounds(r.scope, f)])) }));
  const shown = params.filter((p) => !(p.scope === "lane" && LANE_META.has(p.path)));
  const rank = (g) => (groups.indexOf(g) < 0 ? groups.length : groups.indexOf(g));
  return shown.map((p, i) => ({ ...makeControl(p, rules), order: i }))
    .sort((a, b) => rank(a.group) - rank(b.group) || a.order - b.order);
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
