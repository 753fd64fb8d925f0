// Shareable links: the scenario and the lanes' parameters as a compact base64url JSON of the RunConfig's
// difference from its preset. Opening one needs no server state: the page fetches the preset, applies the
// difference and creates a session from it (the server validates the config strictly).
// Pure module: never touches `document`.

export const MAX_SHARE_CHARS = 8192;
const MAX_DEPTH = 6;
const MAX_LANES = 8;
const B64URL = /^[A-Za-z0-9_-]+$/;
const PRESET = /^[a-z0-9_]{1,64}$/;

const isObj = (v) => v !== null && typeof v === "object" && !Array.isArray(v);
const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);

/** The fields of `obj` that differ from `base` (nested objects recursively, lists as a whole). */
export function diffObject(obj, base) {
  const out = {};
  for (const [k, v] of Object.entries(obj ?? {})) {
    const b = base?.[k];
    if (isObj(v) && isObj(b)) {
      const d = diffObject(v, b);
      if (Object.keys(d).length) out[k] = d;
    } else if (!same(v, b)) out[k] = v;
  }
  return out;
}

/** `base` with `diff` merged in (a fresh copy; `base` is not changed). */
export function mergeObject(base, diff) {
  const out = structuredClone(base ?? {});
  for (const [k, v] of Object.entries(diff ?? {})) out[k] = isObj(v) && isObj(out[k]) ? mergeObject(out[k], v) : v;
  return out;
}

/** {v, p, s, l}: preset name, scenario difference, one difference per lane (the lane count matters). */
export function shareOf(config, preset, base) {
  return {
    v: 1,
    p: preset || null,
    s: diffObject(config.scenario, base?.scenario),
    l: config.lanes.map((lane, j) => diffObject(lane, base?.lanes?.[j])),
  };
}

/** The RunConfig a share describes, on top of its preset's config (or of the defaults when it has none). */
export function configOf(share, base) {
  const lanes = share.l.map((d, j) => mergeObject(base?.lanes?.[j] ?? base?.lanes?.[0] ?? {}, d));
  const schedule = base?.disturbances?.length ? { disturbances: base.disturbances } : {}; // a preset's scheduled kick
  return { scenario: mergeObject(base?.scenario ?? {}, share.s), lanes, ...(share.p ? { preset: share.p } : {}), ...schedule };
}

export function encodeShare(share) {
  const bytes = new TextEncoder().encode(JSON.stringify(share));
  let bin = "";
  for (const b of bytes) bin += String.fromCharCode(b);
  return btoa(bin).replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, "");
}

function depth(v, d = 0) {
  if (d > MAX_DEPTH) return d;
  if (Array.isArray(v)) return Math.max(d, ...v.map((x) => depth(x, d + 1)));
  if (isObj(v)) return Math.max(d, ...Object.values(v).map((x) => depth(x, d + 1)));
  return d;
}

/**
 * Decode and check a share string; throws an Error saying what is wrong and what is allowed.
 * @param {string} text
 * @returns {{v:1, p:string|null, s:object, l:object[]}}
 */
export function decodeShare(text) {
  const s = String(text ?? "");
  if (!s.length || s.length > MAX_SHARE_CHARS) throw new Error(`the link's config must be 1 to ${MAX_SHARE_CHARS} characters (got ${s.length})`);
  if (!B64URL.test(s)) throw new Error("the link's config must be base64url (A-Z a-z 0-9 - _)");
  let obj;
  try {
    const bin = atob(s.replace(/-/g, "+").replace(/_/g, "/"));
    obj = JSON.parse(new TextDecoder("utf-8", { fatal: true }).decode(Uint8Array.from(bin, (c) => c.charCodeAt(0))));
  } catch {
    throw new Error("the link's config is not base64url-encoded UTF-8 JSON");
  }
  if (!isObj(obj) || obj.v !== 1) throw new Error("the link's config must be an object with v = 1");
  const extra = Object.keys(obj).filter((k) => !["v", "p", "s", "l"].includes(k));
  if (extra.length) throw new Error(`unknown keys in the link's config: ${extra.slice(0, 3).join(", ")} (allowed: v, p, s, l)`);
  if (depth(obj) > MAX_DEPTH) throw new Error(`the link's config is nested deeper than ${MAX_DEPTH}`);
  if (obj.p !== null && !(typeof obj.p === "string" && PRESET.test(obj.p))) throw new Error("p must be null or a preset name (a-z 0-9 _)");
  if (!isObj(obj.s)) throw new Error("s (the scenario difference) must be an object");
  if (!Array.isArray(obj.l) || obj.l.length < 1 || obj.l.length > MAX_LANES || !obj.l.every(isObj)) {
    throw new Error(`l must list 1 to ${MAX_LANES} lane objects`);
  }
  return obj;
}
