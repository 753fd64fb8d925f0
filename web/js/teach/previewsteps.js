// The preview strategy of method.md §7 step by step, in the order eqs. (17)-(21) compute it: the mapping
// point, the entry point, the virtual point, the Bezier curve. Pure module: never touches `document`.
// The numbers and the points of Pd (p_map, arc) are the plan message's (docs/protocol.md `plan`); only the
// Bezier curve is evaluated here.

import { bezierPoints } from "../geometry.js";

const f = (v, d = 3) => (Number.isFinite(v) ? (+v).toFixed(d) : "–");
const pt = (p) => `(${f(p?.[0])}, ${f(p?.[1])}) m`;

/**
 * The four steps of one plan: what each adds to the drawing and the numbers behind it.
 * @param {object} plan {t_start, p0, p_vir, p_ety, t_map, t_ety, tf, d_map, D_e, shift, p_map, arc: {x, y}}
 * @param {{kappa:number, D_min:number}} lane the lane's preview parameters
 * @returns {{title:string, eq:string, lines:string[], draw:object}[]} draw: {map?, ety?, vir?, arc?, curve?}
 */
export function previewSteps(plan, lane) {
  const pMap = plan.p_map;
  const arc = { x: Float64Array.from(plan.arc.x), y: Float64Array.from(plan.arc.y) };
  const curve = bezierPoints(plan.p0, plan.p_vir, plan.p_ety, 80);
  const De = Math.max(lane.kappa * plan.d_map, lane.D_min);
  return [
    {
      title: "1. Mapping point",
      eq: "§7 step 2: t_map = argmin |Pd(t) − P_r|",
      lines: [`robot P0 = ${pt(plan.p0)} at t = ${f(plan.t_start)} s`, `t_map = ${f(plan.t_map)} s, Pd(t_map) = ${pt(pMap)}`,
        `d_map = |P0 − Pd(t_map)| = ${f(plan.d_map)} m`],
      draw: { map: pMap },
    },
    {
      title: "2. Entry point",
      eq: "§7 step 3: arc length from t_map = D_e = max(κ·d_map, D_min)",
      lines: [`D_e = max(${f(lane.kappa, 2)} × ${f(plan.d_map)}, ${f(lane.D_min)}) = ${f(De)} m (plan: ${f(plan.D_e)} m)`,
        `t_ety = ${f(plan.t_ety)} s, P_ety = Pd(t_ety) = ${pt(plan.p_ety)}`],
      draw: { map: pMap, arc, ety: plan.p_ety },
    },
    {
      title: "3. Virtual point",
      eq: "eq. (21): P_vir = P_ety − (tf/2)·Ṗd(t_ety), tf = max(t_ety − t_map, tf_floor)",
      lines: [`tf = ${f(plan.tf)} s`, `P_vir = ${pt(plan.p_vir)}`, `time shift after the curve = ${f(plan.shift)} s`],
      draw: { map: pMap, arc, ety: plan.p_ety, vir: plan.p_vir },
    },
    {
      title: "4. Bezier curve",
      eq: "eqs. (17)-(19): P(u) = (1−u)²P0 + 2u(1−u)P_vir + u²P_ety, u = (t − t_start)/tf",
      lines: [`from ${pt(plan.p0)} to ${pt(plan.p_ety)} in ${f(plan.tf)} s`, `eq. (20): Ṗ(tf) = Ṗd(t_ety), velocity continuous at entry`],
      draw: { map: pMap, arc, ety: plan.p_ety, vir: plan.p_vir, curve },
    },
  ];
}
