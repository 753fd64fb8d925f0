// Number, time and CSV formatting. Pure module: never touches `document`.

const SUPERSCRIPT = { "-": "⁻", 0: "⁰", 1: "¹", 2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹" };

/** Compact number: 4 significant digits, exponent form for very small/large magnitudes. */
export function fmtNum(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (!Number.isFinite(v)) return v > 0 ? "∞" : "−∞";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) {
    const [m, e] = v.toExponential(digits - 1).split("e");
    const mant = String(+m);
    return `${mant}e${+e}`;
  }
  const s = v.toPrecision(digits);
  return String(+s).replace("-", "−");
}

/**
 * Two numbers with the fewest digits (from `digits` up to 17) at which they read apart when they differ, so a
 * comparison shown in text ("M_max 0.49996 < Mt 0.5") is true as written, not "0.5 < 0.5".
 * @returns {[string, string]}
 */
export function fmtApart(a, b, digits = 4) {
  let d = digits;
  while (d < 17 && a !== b && fmtNum(a, d) === fmtNum(b, d)) d++;
  return [fmtNum(a, d), fmtNum(b, d)];
}

/** Pretty exponent form, e.g. 2e-4 → "2×10⁻⁴" (for labels, not inputs). */
export function fmtSci(v) {
  if (!Number.isFinite(v) || v === 0) return fmtNum(v);
  const e = Math.floor(Math.log10(Math.abs(v)));
  if (e >= -2 && e <= 3) return fmtNum(v);
  const m = +(v / 10 ** e).toPrecision(3);
  const sup = String(e)
    .split("")
    .map((ch) => SUPERSCRIPT[ch])
    .join("");
  return `${m === 1 ? "" : `${m}×`}10${sup}`;
}

/** Value for a numeric <input>: round-trips, no locale, no thousands separators. */
export function fmtInput(v) {
  if (!Number.isFinite(v)) return "";
  if (v !== 0 && (Math.abs(v) < 1e-4 || Math.abs(v) >= 1e6)) return v.toExponential().replace("e+", "e");
  return String(+v.toPrecision(12));
}

/** Parse a user-typed number: accepts "1e-4", "0,5" (decimal comma), "−3" (unicode minus). */
export function parseNum(text) {
  if (typeof text === "number") return text;
  const s = String(text).trim().replace(/\u2212/g, "-").replace(",", ".");
  if (!/^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(s)) return NaN;
  return Number(s);
}

/** Simulation time "12.34 s" or "1:02.5" beyond a minute. */
export function fmtTime(t) {
  if (!Number.isFinite(t)) return "–";
  if (t < 60) return `${t.toFixed(2)} s`;
  const m = Math.floor(t / 60);
  const s = t - 60 * m;
  return `${m}:${s.toFixed(1).padStart(4, "0")}`;
}

/** Metric value with its unit, scaled for readability (m → mm, rad → mrad for small errors). */
export function fmtMetric(v, unit, digits = 3) {
  if (!Number.isFinite(v)) return "–";
  if ((unit === "m" || unit === "rad" || unit === "m·s") && Math.abs(v) < 0.1 && v !== 0) {
    return `${fmtNum(v * 1e3, digits)} m${unit}`;
  }
  return unit ? `${fmtNum(v, digits)} ${unit}` : fmtNum(v, digits);
}

/** Columnar samples {name: number[]} → CSV text (header row, one row per sample, "" for missing). */
export function toCSV(columns, order) {
  const names = order || Object.keys(columns);
  const n = Math.max(0, ...names.map((k) => (columns[k] ? columns[k].length : 0)));
  const rows = [names.map(csvCell).join(",")];
  for (let i = 0; i < n; i++) {
    const r = new Array(names.length);
    for (let j = 0; j < names.length; j++) {
      const v = columns[names[j]]?.[i];
      r[j] = v === null || v === undefined || !Number.isFinite(+v) ? "" : String(v);
    }
    rows.push(r.join(","));
  }
  return rows.join("\n") + "\n";
}

function csvCell(s) {
  const t = String(s);
  return /[",\n]/.test(t) ? `"${t.replace(/"/g, '""')}"` : t;
}

/** "≥ 0 and ≤ 1000 m" style text of a range {min, max, exclusive_min, exclusive_max} (docs/protocol.md §1). */
export function fmtRange(r, unit = "") {
  if (!r) return "";
  const u = unit ? ` ${unit}` : "";
  const has = (x) => x !== undefined && x !== null;
  const lo = has(r.min) ? `${r.exclusive_min ? ">" : "≥"} ${fmtNum(r.min)}` : "";
  const hi = has(r.max) ? `${r.exclusive_max ? "<" : "≤"} ${fmtNum(r.max)}` : "";
  if (lo && hi) return `${lo} and ${hi}${u}`;
  return `${lo || hi}${u}`;
}

/** Sample rate label, e.g. 200 → "200 Hz". */
export const fmtHz = (v) => `${fmtNum(v, 3)} Hz`;

/** Human text for an error's `allowed` (docs/protocol.md §1, omr_core.errors.Allowed; the page's own checks). */
export function fmtAllowed(allowed, unit = "") {
  if (!allowed || typeof allowed !== "object") return "";
  if (allowed.choices) return `allowed: ${allowed.choices.map(String).join(", ")}`;
  if (allowed.states) return `allowed when: ${allowed.states.join(", ")}`;
  if (allowed.max_bytes !== undefined) return `at most ${fmtNum(allowed.max_bytes / 2 ** 20, 3)} MB`;
  if (allowed.max_depth !== undefined) return `at most ${allowed.max_depth} levels of nesting`;
  if (allowed.max_steps !== undefined) return `at most ${fmtNum(allowed.max_steps)} steps`;
  if (allowed.versions) return `supported versions: ${allowed.versions.join(", ")}`;
  const range = fmtRange(allowed, unit);
  if (range) return `allowed: ${range}`;
  return allowed.text ? `allowed: ${allowed.text}` : "";
}
