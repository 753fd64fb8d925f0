"""A hand-written reference of the closed-loop step: one flat numba function, for ``core_speed.py`` only.

It takes the arguments of :func:`omr_core._kernel.advance_lane` and computes the same step with the same
operation order (so the same digest, which ``core_speed.py`` checks), the same recording and the same
full-rate (q, ω) buffer, but with every equation written inline on local scalars and a few 4-vectors
allocated once per call: no helper calls, no views, no tuples. It is what the composed kernel is measured
against (issue 12, "How fast: the kernel"); it is not part of the package and only the benchmarks use it
(:func:`kernel_rate` times it, or the package's kernel, alone inside the engine).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from unittest import mock

import numpy as np
from numba import njit

from omr_core import _kernel as K
from omr_core.config import RunConfig
from omr_core.engine import Simulation
from omr_core.preview import PL_ACTIVE, PL_SHIFT, PL_T0, PL_TF, PL_X0, PL_XE, PL_XV, PL_Y0, PL_YE, PL_YV
from omr_core.trajectories import AX, AY, CX, CY, PHX, PHY, TH0, VX, WX, WY

_SLACK = 1e-9  # fuzzy._WINDOW_SLACK


@njit(cache=True, nogil=True)
def reference_advance_lane(k0, n, decim, lane, noise, qw_out, samp_out):
    """``advance_lane`` written flat (see the module docstring); same arguments and return value.

    Without disturbances only: exact measurements (``noise`` has no rows) and the plant's friction equal to the
    nominal ``D_omega`` (what the benchmark runs). The lane (``K.LaneArgs``) is unpacked once, on entry.
    """
    dt, traj, scen, M, M_inv, D_omega, J_plus, lp, plan, state, omega_d_prev, tau_prev, acc, rules = lane
    centres, widths, theta, rule_id, born, n_rules, sigma_max, acc_idx, acc_zeta, acc_n = rules
    R, L = scen[K.SC_R], scen[K.SC_L]
    reading = int(scen[K.SC_READING])
    scale, gyro_on, mass = scen[K.SC_SCALE], scen[K.SC_GYRO] != 0.0, scen[K.SC_MASS]
    k1, k2, k3 = lp[K.LP_K1], lp[K.LP_K2], lp[K.LP_K3]
    Mt, Mt1, offset, width = lp[K.LP_MT], lp[K.LP_MT1], lp[K.LP_OFFSET], lp[K.LP_WIDTH]
    gamma_dt, sofnn = lp[K.LP_GAMMA_DT], lp[K.LP_SOFNN] != 0.0
    Mt_w = min(Mt, Mt1)
    ln_w = math.sqrt(-math.log(Mt_w)) if 0.0 < Mt_w < 1.0 else 0.0
    X, Y, th = state[0], state[1], state[2]
    w = state[3:7].copy()
    od, odd, s, F_hat, tau, F = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    status = 0
    n_samp = 0
    for j in range(n):
        k = k0 + j
        t = k * dt
        # reference, eqs. (19)-(20) or Pd(t + shift)
        t0p, tfp = plan[PL_T0], plan[PL_TF]
        if plan[PL_ACTIVE] != 0.0 and t >= t0p and t < t0p + tfp:
            u = (t - t0p) / tfp
            a0, a1, a2 = (1.0 - u) * (1.0 - u), 2.0 * (1.0 - u) * u, u * u
            xr = a0 * plan[PL_X0] + a1 * plan[PL_XV] + a2 * plan[PL_XE]
            yr = a0 * plan[PL_Y0] + a1 * plan[PL_YV] + a2 * plan[PL_YE]
            g0, g1, g2 = (2.0 / tfp) * (u - 1.0), (2.0 / tfp) * (1.0 - 2.0 * u), (2.0 / tfp) * u
            dxr = g0 * plan[PL_X0] + g1 * plan[PL_XV] + g2 * plan[PL_XE]
            dyr = g0 * plan[PL_Y0] + g1 * plan[PL_YV] + g2 * plan[PL_YE]
            thr, dthr = traj[TH0], 0.0
        else:
            tt = t + plan[PL_SHIFT]
            ax_ = traj[WX] * tt + traj[PHX]
            ay_ = traj[WY] * tt + traj[PHY]
            xr = traj[CX] + traj[VX] * tt + traj[AX] * math.sin(ax_)
            yr = traj[CY] + traj[AY] * math.sin(ay_)
            thr = traj[TH0]
            dxr = traj[VX] + traj[AX] * traj[WX] * math.cos(ax_)
            dyr = traj[AY] * traj[WY] * math.cos(ay_)
            dthr = 0.0
        # errors (14)-(15), outer loop (16), wheel speeds (1)
        EX, EY, ETH = xr - X, yr - Y, thr - th
        c, sn = math.cos(th), math.sin(th)
        ex = c * EX + sn * EY
        ey = -sn * EX + c * EY
        eth = ETH
        vxc = (c * dxr + sn * dyr) + k1 * ex
        vyc = (-sn * dxr + c * dyr) + k2 * ey
        wc = dthr + k3 * eth
        a, b, cc = vxc / R, vyc / R, L * wc / R
        od0, od1, od2, od3 = a - b - cc, a + b + cc, a - b + cc, a + b - cc
        if k == 0:
            odd[0] = odd[1] = odd[2] = odd[3] = 0.0
        else:
            odd[0] = (od0 - omega_d_prev[0]) / dt
            odd[1] = (od1 - omega_d_prev[1]) / dt
            odd[2] = (od2 - omega_d_prev[2]) / dt
            odd[3] = (od3 - omega_d_prev[3]) / dt
        od[0], od[1], od[2], od[3] = od0, od1, od2, od3
        omega_d_prev[0], omega_d_prev[1], omega_d_prev[2], omega_d_prev[3] = od0, od1, od2, od3
        for i in range(4):
            s[i] = od[i] - w[i]
        if sofnn:  # Alg. 1 per wheel
            for i in range(4):
                x = w[i]
                acc_n[i] = 0
                F_hat[i] = 0.0
                if not math.isfinite(x):
                    continue
                nr = n_rules[i]
                W = 0.0 if Mt_w >= 1.0 else (math.inf if Mt_w <= 0.0 else sigma_max[i] * ln_w)
                W += _SLACK * (W + abs(x))
                lo, hi_ = 0, nr
                v = x - W
                while lo < hi_:
                    mid = (lo + hi_) >> 1
                    if centres[i, mid] < v:
                        lo = mid + 1
                    else:
                        hi_ = mid
                kk = lo
                hi = x + W
                M_max = 0.0
                m = 0
                while kk < nr and centres[i, kk] <= hi:
                    d = (x - centres[i, kk]) / widths[i, kk]
                    mu = math.exp(-d * d)
                    if mu > M_max:
                        M_max = mu
                    if mu > Mt1:
                        acc_idx[i, m] = kk
                        acc_zeta[i, m] = mu
                        m += 1
                    kk += 1
                if M_max < Mt:
                    if nr >= centres.shape[1]:
                        status |= K.ST_RULES_FULL
                    else:
                        cn = x + offset
                        lo, hi_ = 0, nr
                        while lo < hi_:
                            mid = (lo + hi_) >> 1
                            if centres[i, mid] < cn:
                                lo = mid + 1
                            else:
                                hi_ = mid
                        p = lo
                        for q in range(nr, p, -1):
                            centres[i, q] = centres[i, q - 1]
                            widths[i, q] = widths[i, q - 1]
                            theta[i, q] = theta[i, q - 1]
                            rule_id[i, q] = rule_id[i, q - 1]
                            born[i, q] = born[i, q - 1]
                        centres[i, p] = cn
                        widths[i, p] = width
                        theta[i, p] = 0.0
                        rule_id[i, p] = nr
                        born[i, p] = k
                        n_rules[i] = nr + 1
                        if width > sigma_max[i]:
                            sigma_max[i] = width
                        d = (x - centres[i, p]) / widths[i, p]
                        mu_new = math.exp(-d * d)
                        fires = mu_new > Mt1
                        q = m - 1
                        while q >= 0 and acc_idx[i, q] >= p:
                            if fires:
                                acc_idx[i, q + 1] = acc_idx[i, q] + 1
                                acc_zeta[i, q + 1] = acc_zeta[i, q]
                            else:
                                acc_idx[i, q] += 1
                            q -= 1
                        if fires:
                            acc_idx[i, q + 1] = p
                            acc_zeta[i, q + 1] = mu_new
                            m += 1
                total = 0.0
                for q in range(m):
                    total += acc_zeta[i, q]
                fh = 0.0
                for q in range(m):
                    acc_zeta[i, q] /= total
                    fh += theta[i, acc_idx[i, q]] * acc_zeta[i, q]
                acc_n[i] = m
                F_hat[i] = fh
        # torque (13), uncertainty (29), body velocity (2)
        for i in range(4):
            inertial = M[i, 0] * odd[0] + M[i, 1] * odd[1] + M[i, 2] * odd[2] + M[i, 3] * odd[3]
            tau[i] = inertial + D_omega[i] * w[i] + F_hat[i] + lp[K.LP_H1 + i] * s[i]
        w1, w2, w3, w4 = w[0], w[1], w[2], w[3]
        if reading == 1:
            F[0], F[1], F[2], F[3] = 10.0 * math.sin(w1 + 10.0 * t), 10.0 * math.cos(w2 + 5.0 * t), 4.0 * w3, 2.0 * w4
        elif reading == 2:
            F[0], F[1], F[2], F[3] = 10.0 * math.sin(w1) + 10.0 * t, 10.0 * math.cos(w2) + 5.0 * t, 4.0 * w3, 2.0 * w4
        elif reading == 3:
            F[0], F[1], F[2], F[3] = 10.0 * math.sin(w1 + 10.0 * t), 10.0 * math.cos(w2 + 5.0 * t), 4.0 * w3 * w3, w4
        else:
            F[0] = F[1] = F[2] = F[3] = 0.0
        for i in range(4):
            F[i] *= scale
        Vx = 0.25 * R * (w1 + w2 + w3 + w4)
        Vy = 0.25 * R * (-w1 + w2 - w3 + w4)
        Vz = 0.25 * R / L * (-w1 + w2 + w3 - w4)
        if gyro_on:
            cx, cy = -mass * Vz * Vy, mass * Vz * Vx
            for i in range(4):
                F[i] += J_plus[0, i] * cx + J_plus[1, i] * cy
        for i in range(4):
            if not (math.isfinite(tau[i]) and math.isfinite(F[i])):
                state[0], state[1], state[2] = X, Y, th
                state[3], state[4], state[5], state[6] = w1, w2, w3, w4
                return j, n_samp, status | K.ST_DIVERGED
        if decim > 0 and k % decim == 0:  # one sample row: signals of step k, accumulators before it
            row = samp_out[n_samp]
            ca, sa = traj[WX] * t + traj[PHX], traj[WY] * t + traj[PHY]
            row[K.C_T] = t
            row[K.C_X], row[K.C_Y], row[K.C_TH] = X, Y, th
            row[K.C_XD] = traj[CX] + traj[VX] * t + traj[AX] * math.sin(ca)
            row[K.C_YD] = traj[CY] + traj[AY] * math.sin(sa)
            row[K.C_THD] = traj[TH0]
            row[K.C_XREF], row[K.C_YREF], row[K.C_THREF] = xr, yr, thr
            row[K.C_EX_W], row[K.C_EY_W], row[K.C_ETH_W] = EX, EY, ETH
            row[K.C_EX], row[K.C_EY], row[K.C_ETH] = ex, ey, eth
            for i in range(4):
                row[K.C_OMEGA_D + i] = od[i]
                row[K.C_OMEGA + i] = w[i]
                row[K.C_S + i] = s[i]
                row[K.C_TAU + i] = tau[i]
                row[K.C_F + i] = F[i]
                row[K.C_F_HAT + i] = F_hat[i]
                row[K.C_R + i] = n_rules[i]
                row[K.C_FR + i] = acc_n[i]
            for q in range(K.N_ACC):
                row[K.N_SIG + q] = acc[q]
            for q in range(8):
                acc[K.A_MAX_E + q] = 0.0
            n_samp += 1
        # accumulators (method.md §13)
        e_p = math.sqrt(ex * ex + ey * ey)
        for q in range(4):
            ae = abs(ex) if q == 0 else (abs(ey) if q == 1 else (abs(eth) if q == 2 else e_p))
            acc[K.A_ISE + q] += ae * ae * dt
            acc[K.A_IAE + q] += ae * dt
            acc[K.A_ITAE + q] += t * ae * dt
            if ae > acc[K.A_MAX_E + q]:
                acc[K.A_MAX_E + q] = ae
            if acc_n[q] > acc[K.A_MAX_FR + q]:
                acc[K.A_MAX_FR + q] = acc_n[q]
        for i in range(4):
            acc[K.A_EFFORT] += tau[i] * tau[i] * dt
            if k != 0:
                acc[K.A_CHATTER] += abs(tau[i] - tau_prev[i])
            tau_prev[i] = tau[i]
        # wheels (4) and pose, explicit Euler
        r0 = tau[0] - D_omega[0] * w1 - F[0]
        r1 = tau[1] - D_omega[1] * w2 - F[1]
        r2 = tau[2] - D_omega[2] * w3 - F[2]
        r3 = tau[3] - D_omega[3] * w4 - F[3]
        for i in range(4):
            w[i] += dt * (M_inv[i, 0] * r0 + M_inv[i, 1] * r1 + M_inv[i, 2] * r2 + M_inv[i, 3] * r3)
        nX = X + dt * (c * Vx - sn * Vy)
        nY = Y + dt * (sn * Vx + c * Vy)
        nth = th + dt * Vz
        sane = abs(nX) < K.POSITION_BOUND and abs(nY) < K.POSITION_BOUND and math.isfinite(nth)
        for i in range(4):
            sane = sane and abs(w[i]) < K.OMEGA_BOUND
        if not sane:
            state[0], state[1], state[2] = X, Y, th
            state[3], state[4], state[5], state[6] = w1, w2, w3, w4
            return j, n_samp, status | K.ST_DIVERGED
        X, Y, th = nX, nY, nth
        if sofnn:  # eq. (12)
            for i in range(4):
                g = gamma_dt * s[i]
                for q in range(acc_n[i]):
                    theta[i, acc_idx[i, q]] += g * acc_zeta[i, q]
        qw_out[j, 0], qw_out[j, 1], qw_out[j, 2] = X, Y, th
        for i in range(4):
            qw_out[j, 3 + i] = w[i]
    state[0], state[1], state[2] = X, Y, th
    for i in range(4):
        state[3 + i] = w[i]
    return n, n_samp, status


def kernel_rate(cfg: RunConfig, kernel: Callable) -> tuple[float, str]:
    """One run with ``kernel`` in place of the package's: CPU seconds per step spent in the kernel, and the digest.

    The run defers its live checks (the engine then calls ``_kernel.advance_lane`` from Python between check
    steps, which is what lets ``kernel`` stand in for it), so only the kernel's own CPU is counted.
    """
    cpu = [0.0]

    def timed(*args):
        t0 = time.thread_time()
        out = kernel(*args)
        cpu[0] += time.thread_time() - t0
        return out

    with mock.patch.object(K, "advance_lane", timed):
        sim = Simulation(cfg)
        sim._defer = True  # the plain kernel between checks (engine._CheckedLoop), called through K.advance_lane
        sim.run_to_end()
    return cpu[0] / sim.lanes[0].kernel_steps, sim.digest()
