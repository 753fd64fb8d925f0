// Named snapshots of a lane's live parameters, kept in localStorage. Pure module: the storage text is
// parsed and checked here (it is data another page or an extension could have written).

export const MAX_SNAPSHOTS = 50;
const MAX_NAME = 40;

const okValue = (v) => (typeof v === "number" && Number.isFinite(v)) || typeof v === "boolean"
  || (typeof v === "string" && v.length <= 40) || (Array.isArray(v) && v.length <= 8 && v.every((x) => typeof x === "number" && Number.isFinite(x)));

const getPath = (obj, path) => path.split(".").reduce((o, k) => (o === undefined || o === null ? undefined : o[k]), obj);

/** The lane's values of the given live paths (name, colour and controller are left out). */
export function snapshotOf(laneConfig, paths) {
  const params = {};
  for (const p of paths) {
    if (p === "name" || p === "colour" || p === "controller") continue;
    const v = getPath(laneConfig, p);
    if (okValue(v)) params[p] = structuredClone(v);
  }
  return params;
}

/** The `set`s that bring a lane to a snapshot: only the paths whose values differ. */
export function changesTo(params, laneConfig) {
  return Object.entries(params).filter(([p, v]) => JSON.stringify(getPath(laneConfig, p)) !== JSON.stringify(v))
    .map(([path, value]) => ({ path, value }));
}

/** Parse the stored list; anything malformed is dropped, never trusted. */
export function parseSnapshots(text) {
  let list;
  try {
    list = JSON.parse(text ?? "[]");
  } catch {
    return [];
  }
  if (!Array.isArray(list)) return [];
  return list.slice(0, MAX_SNAPSHOTS).filter((s) => s && typeof s.name === "string" && s.name.length >= 1 && s.name.length <= MAX_NAME
    && s.params && typeof s.params === "object" && !Array.isArray(s.params)
    && Object.entries(s.params).every(([k, v]) => /^[A-Za-z][A-Za-z0-9_]*(\.[A-Za-z][A-Za-z0-9_]*)*$/.test(k) && k.length <= 80 && okValue(v)))
    .map((s) => ({ name: s.name, params: s.params }));
}

/** The list with `snap` added (a snapshot of the same name is replaced; the oldest drop past the limit). */
export function addSnapshot(list, name, params) {
  const n = String(name).trim().slice(0, MAX_NAME);
  if (!n) throw new Error(`a snapshot needs a name (1 to ${MAX_NAME} characters)`);
  return [...list.filter((s) => s.name !== n), { name: n, params }].slice(-MAX_SNAPSHOTS);
}
