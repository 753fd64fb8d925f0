// Columnar Float64Array ring buffers for streaming chart data.
//
// Each column is stored twice (a "mirrored" ring of length 2·cap): a value written at slot i is also
// written at i + cap, so the last n values are always one contiguous subarray. Views handed to uPlot are
// therefore zero-copy and the memory is bounded by the capacity whatever the run length.
// Pure module: never touches `document`.

/**
 * Create a columnar ring.
 * @param {string[]} names column names (the first is usually "t")
 * @param {number} cap capacity in samples
 */
export function createRing(names, cap) {
  if (!(cap > 0)) throw new RangeError("ring capacity must be > 0");
  const cols = new Map();
  for (const n of names) cols.set(n, new Float64Array(2 * cap).fill(NaN));
  let head = 0; // next write slot in [0, cap)
  let len = 0; // number of valid samples, <= cap
  let total = 0; // samples ever pushed

  function ensure(name) {
    let c = cols.get(name);
    if (!c) {
      c = new Float64Array(2 * cap).fill(NaN);
      cols.set(name, c);
    }
    return c;
  }

  /**
   * Append a columnar batch: {name: ArrayLike<number>}. Every column is aligned to the batch length
   * of `lengthKey` (default: the first name); missing columns get NaN (uPlot draws a gap).
   */
  function push(batch, lengthKey = names[0]) {
    const ref = batch[lengthKey];
    const n = ref ? ref.length : 0;
    if (!n) return 0;
    const start = n > cap ? n - cap : 0; // only the last cap samples can be kept
    for (const [name, c] of cols) {
      const src = batch[name];
      let h = head;
      for (let k = start; k < n; k++) {
        const v = src && k < src.length && src[k] !== null ? +src[k] : NaN;
        c[h] = v;
        c[h + cap] = v;
        h = h + 1 === cap ? 0 : h + 1;
      }
    }
    const kept = n - start;
    head = (head + kept) % cap;
    len = Math.min(cap, len + kept);
    total += n;
    return n;
  }

  /** Contiguous zero-copy view of the last `len` values of a column (oldest first). */
  function view(name) {
    const c = ensure(name);
    const from = (head - len + cap) % cap;
    return c.subarray(from, from + len);
  }

  /** Index range [i0, length) of samples with t >= tMin in the views (t column sorted ascending). */
  function windowStart(tMin, tName = names[0]) {
    const t = view(tName);
    let lo = 0;
    let hi = t.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (t[mid] < tMin) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }

  function last(name) {
    if (!len) return NaN;
    const c = cols.get(name);
    if (!c) return NaN;
    return c[(head - 1 + cap) % cap];
  }

  function clear() {
    for (const c of cols.values()) c.fill(NaN);
    head = 0;
    len = 0;
    total = 0;
  }

  /** Drop samples with t > tMax (used after a seek backwards). */
  function truncateAfter(tMax, tName = names[0]) {
    const t = view(tName);
    let keep = t.length;
    while (keep > 0 && !(t[keep - 1] <= tMax)) keep--;
    const drop = len - keep;
    if (drop <= 0) return 0;
    head = (head - drop + cap) % cap;
    len = keep;
    return drop;
  }

  return {
    push,
    view,
    windowStart,
    last,
    clear,
    truncateAfter,
    get length() {
      return len;
    },
    get total() {
      return total;
    },
    get capacity() {
      return cap;
    },
    get names() {
      return [...cols.keys()];
    },
  };
}
