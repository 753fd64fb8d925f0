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
