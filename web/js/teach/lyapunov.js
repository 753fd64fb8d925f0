// What can be measured of the Lyapunov argument of method.md §8: the first term of V, eq. (22), the
// sliding variable's norm against the band eq. (27) implies, and ṡ for the phase portrait.
// Pure module: never touches `document`.
//
// symbol table: s → s (sliding variable, eq. (6)) [rad/s], (4,) per sample; M → M (nominal inertia, eq. (4))
// [kg·m²], (4, 4); F, F_hat → F, F̂ [N·m], (4,); lamH → λmin(H) [N·m·s/rad]; V → ½ sᵀMs [J].

/** ½ sᵀ M s for one sample, the measurable first term of V in eq. (22) [J]. */
export function halfSMS(M, s) {
  let v = 0;
  for (let a = 0; a < 4; a++) {
    let row = 0;
    for (let b = 0; b < 4; b++) row += M[a][b] * s[b];
    v += s[a] * row;
  }
  return 0.5 * v;
}

/**
 * Per sample of one lane: V = ½ sᵀMs (22), |s| and the band |F − F̂| / λmin(H) of (27).
 * From (27), V̇ ≤ −λmin(H)|s|² + |s||φ|, so V decreases whenever |s| exceeds |φ|/λmin(H); here the
 * measured F − F̂ stands in for φ (it also holds θ̃ᵀζ, which (12) cancels in V̇ but not in F − F̂).
 *
 * @param {(name:string)=>ArrayLike<number>} col column getter for this lane's wheel names ("s1", "F1", "F_hat1", …)
 * @param {number[][]} M nominal inertia matrix (4 × 4)
 * @param {number} lamH λmin(H) > 0
 * @param {number} [i0] first row
 * @returns {{V: Float64Array, sNorm: Float64Array, band: Float64Array}}
 */
export function lyapunovColumns(col, M, lamH, i0 = 0) {
  const S = [1, 2, 3, 4].map((i) => col(`s${i}`));
  const F = [1, 2, 3, 4].map((i) => col(`F${i}`));
  const Fh = [1, 2, 3, 4].map((i) => col(`F_hat${i}`));
  const n = Math.max(0, S[0].length - i0);
  const V = new Float64Array(n);
  const sNorm = new Float64Array(n);
  const band = new Float64Array(n);
  const s = [0, 0, 0, 0];
  for (let k = 0; k < n; k++) {
    let ss = 0;
    let ff = 0;
    for (let i = 0; i < 4; i++) {
      s[i] = S[i][i0 + k];
      ss += s[i] * s[i];
      const d = F[i][i0 + k] - Fh[i][i0 + k];
      ff += d * d;
    }
    V[k] = halfSMS(M, s);
    sNorm[k] = Math.sqrt(ss);
    band[k] = lamH > 0 ? Math.sqrt(ff) / lamH : NaN;
  }
  return { V, sNorm, band };
}

/**
 * ṡ by differencing samples: central differences inside, one-sided at the ends; NaN where a
 * neighbour is missing (NaN) or the times do not increase (a gap after a seek or reset).
 * @param {ArrayLike<number>} t sample times [s]
 * @param {ArrayLike<number>} s sliding variable of one wheel
 * @returns {Float64Array}
 */
export function differentiate(t, s) {
  const n = Math.min(t.length, s.length);
  const out = new Float64Array(n).fill(NaN);
  for (let k = 0; k < n; k++) {
    const a = k > 0 ? k - 1 : k;
    const b = k < n - 1 ? k + 1 : k;
    const ok = b > a && (a === k || t[k] > t[a]) && (b === k || t[b] > t[k]);
    if (ok) out[k] = (s[b] - s[a]) / (t[b] - t[a]);
  }
  return out;
}
