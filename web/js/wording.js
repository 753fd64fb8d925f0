// Pure wording shared by several panels: the replay verdict and the "this discards the run" prompt.

/**
 * The replay verdict in one sentence: the mark, then the server's reason (which already says
 * "reproduces: …" or "does not reproduce: …"), then the digests.
 * @param {{matches:boolean, reason?:string, digest?:string, expected?:string}} r
 */
export function replayVerdict(r) {
  const short = (d, n) => `${String(d ?? "–").slice(0, n)}…`;
  const reason = r.reason || (r.matches ? "reproduces" : "does not reproduce");
  return r.matches
    ? `Replay ✓ ${reason} (digest ${short(r.digest, 12)})`
    : `Replay ✗ ${reason} (digest got ${short(r.digest, 10)}, expected ${short(r.expected, 10)})`;
}

/**
 * The question to ask before an action that throws the current run away, or null when there is
 * nothing to lose (t = 0 and no changes). One rule for reset (button and `r`) and for loading a preset.
 * @param {{t:number, events:object[]}} s the page state (its events are the applied changes)
 * @param {string} action what happens, e.g. "Reset" or "Load “Figure eight”"
 * @returns {string|null}
 */
export function discardPrompt(s, action) {
  const changes = s.events.length; // the page keeps the set events only (state.js)
  if (!(s.t > 0) && changes === 0) return null;
  return `${action}? This starts a new run; the current one (t = ${s.t.toFixed(2)} s, ${changes} change${changes === 1 ? "" : "s"}) is not saved: use Runs → Save or Export first to keep it.`;
}

/**
 * The question asked where a seek happens when changes were recorded at or after its target: they are
 * replayed at their times on play (docs/protocol.md), unless dropped. Null when there are none.
 * @param {{t:number, path:string}[]} events the recorded changes
 * @param {number} t the seek target [s]
 * @param {(e:object)=>string} label the parameter's label
 * @returns {string|null}
 */
export function seekPrompt(events, t, label) {
  const later = events.filter((e) => e.t >= t - 1e-9);
  if (!later.length) return null;
  const named = later.slice(0, 3).map((e) => `${label(e)} at ${e.t.toFixed(2)} s`).join(", ");
  const more = later.length > 3 ? `, and ${later.length - 3} more` : "";
  const n = later.length === 1 ? "1 change was" : `${later.length} changes were`;
  return `Seeking to ${t.toFixed(2)} s: ${n} recorded after it (${named}${more}). Kept, they are re-applied at their times when you play; dropped, the run goes on without them (a new change made after the seek drops them too).`;
}

/**
 * What the page says while the server compiles its kernels, from /api/health's `warmup` (measured by the
 * server: the stage, its compiled functions and source lines done, the seconds so far and the time left
 * estimated from them). `waited` is how long this page has waited [s].
 * @param {{stage?:string, what?:string, step?:number, steps?:number, functions_done?:number, functions?:number,
 *   fraction?:number, elapsed_s?:number, remaining_s?:number|null}|undefined} w
 * @param {number} waited
 * @returns {{pill:string, text:string}}
 */
export function compileWait(w, waited) {
  if (!w || typeof w.fraction !== "number" || !Number.isFinite(w.fraction)) {
    return { pill: `starting… ${waited} s`, text: `The server is starting (${waited} s so far); the dashboard opens when it is ready.` };
  }
  const pct = Math.round(100 * Math.min(1, Math.max(0, w.fraction)));
  const left = Number.isFinite(w.remaining_s) ? `about ${Math.max(1, Math.round(w.remaining_s))} s left (estimated from the part done)` : "time left not known yet";
  const stage = w.steps > 1 ? ` (step ${w.step} of ${w.steps})` : "";
  return {
    pill: `compiling kernels ${pct} % · ${waited} s`,
    text: `The server is ${w.what || "compiling its simulation kernels"}${stage}, once after an install: `
      + `${w.functions_done} of ${w.functions} functions, ${pct} % of their code, ${Math.round(w.elapsed_s ?? waited)} s so far, ${left}. `
      + "Play starts when it is ready.",
  };
}
