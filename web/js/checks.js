// Value checks before anything is sent: a control's own bounds and the cross-field rules the schema sends
// (`x-rules`, omr_core.params.RULES: Mt1 < Mt, the new-rule offset/width rule of method.md §5, record rate ≤ 1/dt).
// Each rule kind is evaluated as omr_core.params evaluates it (web/test/rules.test.js compares the two on
// cases computed by the Python side); the fields, the sentence and every bound come from the schema.
// Pure module: never touches `document`. The server checks again; these give the answer at once.
// An `allowed` here has the shape of the server's (docs/protocol.md §1): min, max, exclusive_min, exclusive_max.

/** Check one value against its control's own bounds. Returns null or {message, allowed}. */
export function checkValue(c, value) {
  const allowed = { min: c.min, max: c.max, exclusive_min: c.exclusiveMin, exclusive_max: c.exclusiveMax };
  const values = c.kind === "vector" && Array.isArray(value) ? value : [value];
  for (const v of values) {
    if (c.kind === "number" || c.kind === "integer" || c.kind === "vector") {
      if (typeof v !== "number" || !Number.isFinite(v)) return { message: `${c.label} needs a number`, allowed };
      if (c.kind === "integer" && !Number.isInteger(v)) return { message: `${c.label} must be a whole number`, allowed };
      const low = c.min !== undefined && (c.exclusiveMin ? v <= c.min : v < c.min);
      const high = c.max !== undefined && (c.exclusiveMax ? v >= c.max : v > c.max);
      if (low || high) return { message: `${c.label} = ${v} is out of range`, allowed };
    } else if (c.kind === "enum" && !c.options.includes(v)) {
      return { message: `${c.label} must be one of ${c.options.join(", ")}`, allowed: { choices: c.options } };
    } else if (c.kind === "text") {
      const s = String(v);
      if ((c.minLength && s.length < c.minLength) || (c.maxLength && s.length > c.maxLength)) {
        return { message: `${c.label} must have ${c.minLength ?? 0}–${c.maxLength ?? "∞"} characters`, allowed: {} };
      }
    }
  }
  return null;
}

const interval = (min, max, exclusive_min, exclusive_max) => ({ min, max, exclusive_min, exclusive_max });

/** Each rule kind of omr_core.params: whether values `v` satisfy it, and the range of one field that does. */
const KINDS = {
  less_than: {
    ok: ([a, b], v) => v[a] < v[b],
    allowed: ([a, b], s, v, B) => (s === a ? interval(B[a].min, v[b], B[a].exclusive_min, true) : interval(v[a], B[b].max, true, B[b].exclusive_max)),
  },
  product_at_most_1: {
    ok: ([a, b], v) => v[a] * v[b] <= 1 + 1e-12,
    allowed: ([a, b], s, v, B) => {
      const cap = 1 / v[s === a ? b : a];
      return cap < B[s].max ? interval(B[s].min, cap, B[s].exclusive_min, false) : interval(B[s].min, B[s].max, B[s].exclusive_min, B[s].exclusive_max);
    },
  },
  matches_own_input: {
    ok: ([o, w, t], v) => Math.abs(v[o]) < v[w] * Math.sqrt(Math.log(1 / v[t])),
    allowed: ([o, w, t], s, v, B) => {
      if (s === o) {
        const b = v[w] * Math.sqrt(Math.log(1 / v[t]));
        return interval(-b, b, true, true);
      }
      if (s === w) return interval(Math.abs(v[o]) / Math.sqrt(Math.log(1 / v[t])), B[w].max, true, B[w].exclusive_max);
      return interval(B[t].min, Math.exp(-((v[o] / v[w]) ** 2)), B[t].exclusive_min, true);
    },
  },
};

/**
 * One schema rule applied to the values `v` (field → number) for the field `subject`:
 * null when satisfied (or when a kind is unknown to this page: the server still checks), else {message, allowed}.
 */
export function applyRule(rule, subject, v) {
  const kind = KINDS[rule.kind];
  if (!kind || rule.fields.some((f) => !Number.isFinite(v[f]))) return null;
  if (kind.ok(rule.fields, v)) return null;
  return { message: rule.text, allowed: kind.allowed(rule.fields, subject, v, rule.bounds) };
}

/**
 * The cross-field rules of control `c` (its `rules`, from the schema), with the other fields taken from
 * `cfg` (a lane config for lane paths, the scenario for scenario paths). Returns null or {message, allowed}.
 */
export function crossCheck(c, value, cfg) {
  for (const rule of c.rules || []) {
    const v = Object.fromEntries(rule.fields.map((f) => [f, f === c.path ? value : +cfg?.[f]]));
    const hit = applyRule(rule, c.path, v);
    if (hit) return hit;
  }
  return null;
}
