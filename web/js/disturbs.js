// Disturbances (issue 13), pure: the forms the Disturb panel shows, read from the config schema's $defs (the
// pydantic models in omr_core/disturbances.py are the one source of kinds, fields, bounds, units and
// defaults), a check of the values against those bounds, the message to send, and one line of text per
// applied disturbance (log, chart markers). Never touches `document` (node --test).

import { fmtNum } from "./format.js";

/** What the panel calls each kind (the schema names the models, not the action). */
export const KIND_LABEL = {
  kick: "Kick",
  mass: "Payload (mass step)",
  inertia: "Yaw inertia step",
  scale: "Uncertainty scale (step / ramp)",
  friction: "Friction (step / ramp)",
  noise: "Sensor noise",
};

/**
 * The disturbance forms of a config schema, in the order of the schema's union.
 * @param {object} schema the JSON schema of RunConfig (GET /api/schema → .schema)
 * @returns {{kind:string, label:string, description:string, fields:{name:string, label:string, unit:string,
 *   min:number, max:number, exclusiveMin:boolean, integer:boolean, value:number, description:string}[]}[]}
 */
export function disturbanceForms(schema) {
  const defs = schema?.$defs || {};
  const union = defs.ScheduledDisturbance?.properties?.disturbance;
  return (union?.oneOf || []).map(({ $ref }) => {
    const model = defs[String($ref).split("/").pop()] || {};
    const kind = model.properties?.kind?.const;
    return { kind, label: KIND_LABEL[kind] || kind, description: model.description || "", fields: modelFields(model) };
  });
}

/**
 * The numeric fields of one disturbance model's JSON schema (its `kind` left out): name, label, unit, bounds,
 * default. The Tune view reads the noise σ fields of a robustness job with it too (GET /api/tune/options).
 * @param {object} model a model's JSON schema (`properties` with `title`, `x-unit`, bounds, `default`)
 */
export function modelFields(model) {
  return Object.entries(model?.properties || {})
    .filter(([name]) => name !== "kind")
    .map(([name, p]) => ({
      name,
      label: p.title || name,
      unit: p["x-unit"] || "",
      min: p.minimum ?? p.exclusiveMinimum ?? -Infinity,
      max: p.maximum ?? p.exclusiveMaximum ?? Infinity,
      exclusiveMin: p.exclusiveMinimum !== undefined,
      integer: p.type === "integer",
      value: p.default,
      description: p.description || "",
    }));
}

/**
 * Check a form's values; the first problem as text (with what is allowed), or null.
 * @param {{fields:object[]}} form
 * @param {Record<string, number>} values
 */
export function checkDisturbance(form, values) {
  for (const f of form.fields) {
    const v = values[f.name];
    const range = `${f.exclusiveMin ? "(" : "["}${fmtNum(f.min)}, ${fmtNum(f.max)}]${f.unit && f.unit !== "-" ? ` ${f.unit}` : ""}`;
    if (typeof v !== "number" || !Number.isFinite(v)) return `${f.label}: a number is needed (allowed ${range})`;
    if (f.integer && !Number.isInteger(v)) return `${f.label} must be a whole number (allowed ${range})`;
    if (v < f.min || v > f.max || (f.exclusiveMin && v === f.min)) return `${f.label}: ${fmtNum(v)} is outside ${range}`;
  }
  return null;
}

/**
 * The websocket message fields of a disturbance (send("disturb", …)).
 * @param {string} kind
 * @param {Record<string, number>} values
 * @param {number[]|null} lanes the target lanes, null for all
 */
export function disturbMessage(kind, values, lanes) {
  return { lanes: lanes && lanes.length ? [...lanes] : null, disturbance: { kind, ...values } };
}

const ramp = (d) => (d.ramp > 0 ? ` over ${fmtNum(d.ramp)} s` : "");

/** One line for an applied disturbance, e.g. "kick 20 N·s at 90°", "mass → 20 kg", "noise off". */
export function disturbanceText(d) {
  switch (d?.kind) {
    case "kick":
      return `kick ${fmtNum(d.impulse)} N·s at ${fmtNum(d.direction)}°${d.yaw_impulse ? `, ${fmtNum(d.yaw_impulse)} N·m·s yaw` : ""}`;
    case "mass": return `mass → ${fmtNum(d.m)} kg`;
    case "inertia": return `Iz → ${fmtNum(d.Iz)} kg·m²`;
    case "scale": return `uncertainty ×${fmtNum(d.factor)}${ramp(d)}`;
    case "friction": return `friction μ → ${fmtNum(d.mu)} N·m·s/rad${ramp(d)}`;
    case "noise":
      if (!d.pose && !d.heading && !d.omega) return "noise off";
      return `noise σ ${fmtNum(d.pose)} m, ${fmtNum(d.heading)} rad, ${fmtNum(d.omega)} rad/s (seed ${d.seed})`;
    default: return "disturbance";
  }
}

/** Which lanes an applied disturbance hit, as text ("all lanes" when it hit every lane). */
export function targetsText(lanes, nLanes, laneName) {
  if (!lanes || lanes.length === nLanes) return "all lanes";
  return lanes.map(laneName).join(", ");
}
