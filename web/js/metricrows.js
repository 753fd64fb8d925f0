// The rows of the metrics table and how their numbers are written: one unit per row (chosen from the
// largest value of the row, so "144" and "0.247" both read in mm), compact scientific notation for huge or
// tiny numbers (never a 12-digit string that pushes a column off), ratios against a reference lane.
// Pure module: never touches `document`.

/** Prefixed units per base unit, largest first: [label, factor]. */
const PREFIXES = {
  m: [["m", 1], ["mm", 1e-3], ["µm", 1e-6]],
  rad: [["rad", 1], ["mrad", 1e-3], ["µrad", 1e-6]],
  "m·s": [["m·s", 1], ["mm·s", 1e-3], ["µm·s", 1e-6]],
};

/**
 * The metrics table's rows, from the metric catalogue (GET /api/schema `metrics`): the entries with a `page`
 * position, in that order. `pd` rows (the error to the original reference Pd) exist only when a lane previews
 * (its own reference differs from Pd), and then the e_p rows say that theirs is to P_ref; `list` rows are per
 * wheel; `net` rows are the network's (n/a for SMC).
 * @param {object[]} catalogue
 * @returns {{key:string, label:string, unit:string, note:string, pd:boolean, tag:string|null, list:boolean, net:boolean}[]}
 */
export function metricRows(catalogue) {
  return catalogue
    .filter((m) => Number.isInteger(m.page))
    .sort((a, b) => a.page - b.page)
    .map((m) => {
      const wheels = m.signal === "R" || m.signal === "FR";
      return {
        key: m.name, label: m.label, unit: m.unit, note: m.doc, pd: m.signal === "e_pd",
        tag: m.signal === "e_p" ? "to P_ref" : null, list: wheels, net: wheels,
      };
    });
}

const MINUS = "\u2212";

/** 3 significant digits; "1.26e11" / "4.2e−5" beyond [1e-3, 1e4); "–" for a missing number. */
export function fmtCompact(v, digits = 3) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "–";
  if (v === 0) return "0";
  const a = Math.abs(v);
  let s;
  if (a >= 1e4 || a < 1e-3) {
    const [m, e] = v.toExponential(digits - 1).split("e");
    s = `${+m}e${+e}`;
  } else s = String(+v.toPrecision(digits));
  return s.replace(/-/g, MINUS);
}

/**
 * The unit of a row: the largest prefixed unit in which the row's largest |value| is ≥ 1 (the smallest when
 * every value is tiny). Units without prefixes (N·m, µs, counts) stay as they are.
 * @returns {{label:string, factor:number}}
 */
export function rowUnit(values, unit) {
  const list = PREFIXES[unit];
  if (!list) return { label: unit, factor: 1 };
  let big = 0;
  for (const v of values) if (Number.isFinite(v) && Math.abs(v) > big) big = Math.abs(v);
  if (!(big > 0)) return { label: list[0][0], factor: list[0][1] };
  const hit = list.find(([, f]) => big / f >= 1) || list[list.length - 1];
  return { label: hit[0], factor: hit[1] };
}

/** A value in its row's unit (without the unit: the row header carries it). */
export function fmtIn(v, u) {
  return fmtCompact(Number.isFinite(v) ? v / u.factor : v);
}

/** Per-wheel counts as integers, "3 3 4 2". */
export function fmtList(v) {
  if (Array.isArray(v)) return v.map((x) => (Number.isFinite(+x) ? String(Math.round(+x)) : "–")).join(" ");
  return Number.isFinite(v) ? String(Math.round(v)) : "–";
}

/**
 * A lane's value against the reference lane's: "3.2×" when larger, "1/61" when smaller (so a 61-fold
 * improvement reads as such), "1×" within 0.5 %, "–" when either is missing or the reference is 0.
 */
export function fmtRatio(v, ref) {
  if (!Number.isFinite(v) || !Number.isFinite(ref) || ref === 0) return "–";
  const r = v / ref;
  if (!(r > 0)) return r === 0 ? "0" : "–";
  if (Math.abs(r - 1) < 0.005) return "1×";
  const digits = (k) => (k < 10 || k >= 100 ? 3 : 2); // 1.04×, 51×, 600×
  return r > 1 ? `${fmtCompact(r, digits(r))}×` : `1/${fmtCompact(1 / r, digits(1 / r))}`;
}

/**
 * The window a metrics mode covers at time t.
 * @param {string} mode "window" (chart window W) | "transient" (t ≥ t0) | "half" ([t/2, t]) | "run"
 * @returns {{tMin:number}}
 */
export function modeWindow(mode, t, { window = 0, transient = 0 } = {}) {
  if (mode === "half") return { tMin: t / 2 };
  if (mode === "transient") return { tMin: transient };
  if (mode === "run") return { tMin: 0 };
  return { tMin: window ? t - window : 0 };
}
