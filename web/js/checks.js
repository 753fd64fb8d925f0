// Value checks before anything is sent: a control's own bounds (from the schema) and the cross-field rules
// of the config validators (Mt1 < Mt, the new-rule offset/width rule of method.md §5, record rate ≤ 1/dt).
// Pure module: never touches `document`. The server checks again; these give the answer at once.

/** Check one value against its control's own bounds. Returns null or {message, allowed}. */
export function checkValue(c, value) {
  const allowed = { min: c.min, max: c.max, exclusiveMin: c.exclusiveMin, exclusiveMax: c.exclusiveMax };
  const values = c.kind === "vector" && Array.isArray(value) ? value : [value];
  for (const v of values) {
    if (c.kind === "number" || c.kind === "integer" || c.kind === "vector") {
      if (typeof v !== "number" || !Number.isFinite(v)) return { message: `${c.label} needs a number`, allowed };
      if (c.kind === "integer" && !Number.isInteger(v)) return { message: `${c.label} must be a whole number`, allowed };
      const low = c.min !== undefined && (c.exclusiveMin ? v <= c.min : v < c.min);
      const high = c.max !== undefined && (c.exclusiveMax ? v >= c.max : v > c.max);
      if (low || high) return { message: `${c.label} = ${v} is out of range`, allowed };
    } else if (c.kind === "enum" && !c.options.includes(v)) {
      return { message: `${c.label} must be one of ${c.options.join(", ")}`, allowed: { options: c.options } };
    } else if (c.kind === "text") {
      const s = String(v);
      if ((c.minLength && s.length < c.minLength) || (c.maxLength && s.length > c.maxLength)) {
        return { message: `${c.label} must have ${c.minLength ?? 0}–${c.maxLength ?? "∞"} characters`, allowed: {} };
      }
    }
  }
  return null;
}

/**
 * Cross-field rules (method.md §5, config validators), with the other fields taken from `cfg`
 * (a lane config for lane paths, the scenario for scenario paths). Returns null or {message, allowed}.
 */
export function crossCheck(path, value, cfg) {
  const get = (k) => (k === path ? value : +cfg?.[k]);
  if (path === "Mt1" || path === "Mt") {
    if (get("Mt1") >= get("Mt")) {
      return path === "Mt1"
        ? { message: `Mt1 must be below Mt (${get("Mt")})`, allowed: { min: 0, max: get("Mt"), exclusiveMin: true, exclusiveMax: true } }
        : { message: `Mt must be above Mt1 (${get("Mt1")})`, allowed: { min: get("Mt1"), max: 1, exclusiveMin: true, exclusiveMax: true } };
    }
  }
  if (["rule_offset", "rule_width", "Mt"].includes(path)) {
    const off = Math.abs(get("rule_offset"));
    const w = get("rule_width");
    const mt = get("Mt");
    if (Number.isFinite(off) && Number.isFinite(w) && Number.isFinite(mt) && !(off < w * Math.sqrt(Math.log(1 / mt)))) {
      const lim = w * Math.sqrt(Math.log(1 / mt));
      const allowed = path === "rule_offset" ? { min: -lim, max: lim, exclusiveMin: true, exclusiveMax: true }
        : path === "rule_width" ? { min: off / Math.sqrt(Math.log(1 / mt)), exclusiveMin: true }
        : { min: 0, max: Math.exp(-((off / w) ** 2)), exclusiveMin: true, exclusiveMax: true };
      return { message: "a new rule would not match its own input (|offset| must be < width·√ln(1/Mt)): a rule would be added every step", allowed };
    }
  }
  if ((path === "record_rate" || path === "dt") && get("record_rate") * get("dt") > 1 + 1e-9) {
    return { message: "record rate must be ≤ 1/dt", allowed: path === "record_rate" ? { min: 0, max: 1 / get("dt"), exclusiveMin: true } : { max: 1 / get("record_rate") } };
  }
  return null;
}

