// Report helpers: JSON safe inside <script type="application/json">, and the comparison of a saved run's
// metrics with the live ones. Pure module: never touches `document`.

/** JSON text that cannot close its <script> element nor start a comment: < > & U+2028 U+2029 escaped. */
export function scriptJson(value) {
  return JSON.stringify(value).replace(/[<>&\u2028\u2029]/g, (c) => `\\u${c.charCodeAt(0).toString(16).padStart(4, "0")}`);
}

export const COMPARE_KEYS = ["rms_e_p", "max_e_p", "rms_e_x", "rms_e_y", "rms_e_theta", "effort", "chattering"];

/**
 * Rows of live against saved metrics per lane (matched by index), with the ratio live / saved.
 * @param {{name:string, metrics:object}[]} live
 * @param {{name:string, metrics:object}[]} saved
 * @returns {{lane:string, saved:string, key:string, live:number, ref:number, ratio:number}[]}
 */
export function compareRows(live, saved, keys = COMPARE_KEYS) {
  const rows = [];
  live.forEach((l, j) => {
    const s = saved[j];
    if (!s) return;
    for (const key of keys) {
      const a = l.metrics?.[key];
      const b = s.metrics?.[key];
      if (typeof a !== "number" || typeof b !== "number") continue;
      rows.push({ lane: l.name, saved: s.name, key, live: a, ref: b, ratio: b !== 0 ? a / b : NaN });
    }
  });
  return rows;
}
