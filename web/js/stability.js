// The two explicit-Euler stability ratios of method.md §10, computed in the page so they update while a
// slider is dragged. Pure module: never touches `document`.
//
//   inner loop   dt·λmax(M⁻¹H)   warn ≥ 1, diverges at 2
//   adaptation   dt·γ/h = dt/(Γr·h_min)   warn ≥ 0.5, diverges at 1

export const INNER = { warn: 1, limit: 2 };
export const ADAPT = { warn: 0.5, limit: 1 };

/** Inertia matrix M of eq. (3) from the robot parameters (R, lx, ly, m, Iz, Iw). */
export function inertiaMatrix({ R, lx, ly, m, Iz, Iw }) {
  const Xi = (m * R * R) / 8;
  const Ups = (Iz * R * R) / (16 * (lx + ly) ** 2);
  const d = Iw + Xi + Ups;
  return [
    [d, -Ups, Xi - Ups, Ups],
    [-Ups, d, Ups, Xi - Ups],
    [Xi - Ups, Ups, d, -Ups],
    [Ups, Xi - Ups, -Ups, d],
  ];
}

/** Inverse of a small square matrix by Gauss-Jordan with partial pivoting (null if singular). */
export function invert(A) {
  const n = A.length;
  const a = A.map((row, i) => [...row, ...Array.from({ length: n }, (_, j) => (i === j ? 1 : 0))]);
  for (let c = 0; c < n; c++) {
    let p = c;
    for (let r = c + 1; r < n; r++) if (Math.abs(a[r][c]) > Math.abs(a[p][c])) p = r;
    if (!(Math.abs(a[p][c]) > 1e-300)) return null;
    [a[c], a[p]] = [a[p], a[c]];
    const piv = a[c][c];
    for (let j = 0; j < 2 * n; j++) a[c][j] /= piv;
    for (let r = 0; r < n; r++) {
      if (r === c) continue;
      const f = a[r][c];
      if (f) for (let j = 0; j < 2 * n; j++) a[r][j] -= f * a[c][j];
    }
  }
  return a.map((row) => row.slice(n));
}

/** Eigenvalues of a symmetric matrix (cyclic Jacobi), ascending. */
export function symEigenvalues(S) {
  const n = S.length;
  const a = S.map((r) => [...r]);
  for (let sweep = 0; sweep < 60; sweep++) {
    let off = 0;
    for (let p = 0; p < n; p++) for (let q = p + 1; q < n; q++) off += a[p][q] ** 2;
    if (off < 1e-30) break;
    for (let p = 0; p < n; p++) {
      for (let q = p + 1; q < n; q++) {
        if (Math.abs(a[p][q]) < 1e-300) continue;
        const theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
        const t = Math.sign(theta || 1) / (Math.abs(theta) + Math.sqrt(theta * theta + 1));
        const c = 1 / Math.sqrt(t * t + 1);
        const s = t * c;
        for (let k = 0; k < n; k++) {
          const akp = a[k][p];
          const akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (let k = 0; k < n; k++) {
          const apk = a[p][k];
          const aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
      }
    }
  }
  return a.map((r, i) => r[i]).sort((x, y) => x - y);
}

/** H as a 4-vector (a single number is broadcast). */
export function hVector(H) {
  if (Array.isArray(H)) return H.length === 4 ? H.map(Number) : [0, 1, 2, 3].map((i) => +H[i % H.length]);
  return [+H, +H, +H, +H];
}

/** λmax(M⁻¹H): the eigenvalues of M⁻¹H equal those of the symmetric H^½ M⁻¹ H^½. */
export function lambdaMax(robot, H) {
  const Minv = invert(inertiaMatrix(robot));
  const h = hVector(H);
  if (!Minv || h.some((v) => !(v > 0))) return NaN;
  const r = h.map(Math.sqrt);
  const S = Minv.map((row, i) => row.map((v, j) => r[i] * v * r[j]));
  const ev = symEigenvalues(S);
  return ev[ev.length - 1];
}

/** Classify a ratio against its thresholds: "ok" | "warn" | "unstable". */
export function level(value, { warn, limit }) {
  if (!Number.isFinite(value)) return "unstable";
  if (value >= limit) return "unstable";
  if (value >= warn) return "warn";
  return "ok";
}

/**
 * Both ratios for one lane.
 * @param {{dt:number, robot:object}} scenario
 * @param {{controller:string, H:number|number[], Gamma_r:number}} lane
 */
export function stabilityRatios(scenario, lane) {
  const dt = +scenario.dt;
  const inner = dt * lambdaMax(scenario.robot, lane.H);
  const hmin = Math.min(...hVector(lane.H));
  const hasNet = lane.controller !== "smc";
  const adapt = hasNet ? dt / (+lane.Gamma_r * hmin) : NaN;
  return {
    inner: { value: inner, ...INNER, level: level(inner, INNER) },
    adapt: hasNet ? { value: adapt, ...ADAPT, level: level(adapt, ADAPT) } : null,
  };
}
