// Undo and redo of parameter changes (the page's own `set` events). Pure module: it keeps the two stacks;
// ui/history.js sends the values back through the normal `set` path.

const MERGE_MS = 800;

const key = (c) => `${c.scope}|${c.lane ?? ""}|${c.path}`;

/**
 * @param {{limit?:number, now?:()=>number}} [o]
 * @returns {{record(e:object):void, undo():object|null, redo():object|null, clear():void, sizes():{undo:number, redo:number}}}
 *   undo()/redo() return the `set` to send: {scope, lane, path, value}
 */
export function createHistory({ limit = 200, now = () => Date.now() } = {}) {
  let past = [];
  let future = [];
  let lastAt = -Infinity;

  /** A change this page made ({scope, lane, path, old, new}); a burst on one path (a slider drag) is one entry. */
  function record(e) {
    const c = { scope: e.scope, lane: e.scope === "lane" ? e.lane : null, path: e.path, old: e.old, new: e.new };
    const top = past[past.length - 1];
    const t = now();
    if (top && key(top) === key(c) && t - lastAt < MERGE_MS) top.new = c.new;
    else past.push(c);
    lastAt = t;
    if (past.length > limit) past = past.slice(-limit);
    future = [];
  }
  const out = (c, value) => ({ scope: c.scope, ...(c.scope === "lane" ? { lane: c.lane } : {}), path: c.path, value });
  function undo() {
    const c = past.pop();
    if (!c) return null;
    future.push(c);
    lastAt = -Infinity;
    return out(c, c.old);
  }
  function redo() {
    const c = future.pop();
    if (!c) return null;
    past.push(c);
    lastAt = -Infinity;
    return out(c, c.new);
  }
  function clear() {
    past = [];
    future = [];
  }
  return { record, undo, redo, clear, sizes: () => ({ undo: past.length, redo: future.length }) };
}
