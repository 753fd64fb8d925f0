r"""The one-step stability margin of method.md §10: the spectral radius ρ of the closed-loop step's Jacobian.

The closed-loop step of method.md §11 is a map x_{k+1} = Φ(x_k; t_k). Its state is

- the pose q = (X, Y, θ) and the wheel speeds ω (eqs. (1)-(4), (14)-(16));
- the previous step's ω_d, which enters the backward difference ω̇_d = (ω_d − ω_d,k−1)/dt of the feed-forward
  M ω̇_d in eq. (13) (method.md §4): without it the map is not a function of its state;
- for SOFNN-SMC, the consequents θ of the rules accessed at the current ω (eq. (12)).

The reference is held at t_k and the rule structure is frozen (a rule grown by Alg. 1, step 3 is an event, not
a slope). Linearised, the step reads

.. math::

    \omega_{k+1} = \omega_k + (\omega_{d,k} - \omega_{d,k-1})
                   - dt\,M^{-1}\big(H s_k + F(\omega_k, t_k) - \hat F(\omega_k|\theta_k)\big),

so the inner loop's effective gain is H_eff = H + ∂F/∂ω − ∂F̂/∂ω (method.md §10), and the adaptation
θ_{k+1} = θ_k + dt·γ·s_k·ζ(ω_k) couples through the same ζ. The Jacobian is written as the identity plus one
increment per term, J = I + Σ_t ΔJ_t, with the terms

- ``outer loop``: pose kinematics (§2), the P loop and feed-forward (16) through ω_d and ω̇_d;
- ``inner gain``: −dt M⁻¹ H ∂s/∂x (eq. (13));
- ``F slope``: −dt M⁻¹ ∂F/∂ω (eq. (29), ``dynamics.uncertainty_slope``, plus the optional gyroscopic term);
- ``F̂ slope``: +dt M⁻¹ ∂F̂/∂ω = dt M⁻¹ θᵀζ'(ω) (eq. (11));
- ``adaptation``: the coupling of θ into ω and of s into θ (eq. (12)).
- ``plant change``: where a disturbance has moved the plant's M and Dω away from the controller's nominal ones,
  M_p⁻¹M − I on the feed-forward entries and dt·M_p⁻¹(Dω − Dω,p) on ω (eqs. (4) and (13)); zero otherwise.

θ directions orthogonal to ζ(ω_k) leave F̂(ω_k) unchanged and are left unchanged by the step (eq. (12) only
moves θ along ζ): they form an invariant subspace with eigenvalue exactly 1 (parameter drift, not growth). The
margin is taken on the quotient by that subspace, whose coordinate per wheel is α_i = ζ_iᵀθ_i = F̂_i. The state
of the reduced map is therefore (q, ω, ω_d,k−1, α): 11 entries for SMC, up to 15 for SOFNN-SMC.

ρ < 1: locally contracting; ρ > 1: a perturbation grows. The dominant term is the one whose increment moves
the dominant eigenvalue λ furthest: with right and left eigenvectors v, w of λ, λ = 1 + Σ_t c_t exactly,
c_t = wᴴ ΔJ_t v / wᴴ v, and the term with the largest |c_t| is named.

The engine's live check (compiled in :func:`advance_checked` between kernel segments; :func:`margin_check`
from Python) takes the eigenvalues of the whole reduced state, the pose included, wherever dt·max k ≥
``POSE_KDT`` = 0.005: taken alone the outer loop's modes are 1 − dt·k, but coupled to the inner loop through ω_d
they leave the unit circle once k·dt nears 1 (k = 500 at dt = 2e-3 gives ρ ≈ 1.4). Below that the pose couples
to the ω and α block at O(dt·k) and the check takes that block alone (half the cost; tests/core/test_margin.py
checks on generated states that the full ρ then exceeds the block's by < 1e-3). A check also runs right after every
step that grew a rule (:func:`advance_checked`), where the network changes. The
plant is the lane's as it is now: after a disturbance its M⁻¹ and friction are the plant's and the difference from
the controller's model is the ``plant change`` term. The check returns ρ and the warning's margin ρ̄
(:func:`envelope_numbers`): ρ with the uncertainty's bounded sinusoids at a finite amplitude (their slopes times
``SINE_GAIN`` = 2/π, the secant a perturbation of π/2 rad/s sees) and over their phase, because their slopes
(``dynamics.uncertainty_slope``) sweep their range within a second while a check sees one phase. The page warns
(level ``unstable``, :func:`alarm_at`) when ln ρ̄ exceeds :func:`step_limit` per step (3 % growth per step, or
300 s⁻¹ below dt = 1e-4) at two regular checks in a row, or far exceeds it (benchmarks/stability_skill.py
measures how well that predicts).

Where each part lives (this module gathers the names the engine, the server and the tools use):

- :mod:`omr_core.jacobian`: the Jacobian by term (:func:`jacobian_terms`), its spectrum (:func:`margin_numbers`,
  the live check's :func:`envelope_numbers`, :func:`margin_check`) and :class:`Margin` (:func:`margin_at`);
- :mod:`omr_core.eigen`: the compiled eigensolver, with the reason it exists beside numpy's;
- :mod:`omr_core.alarm`: the alarm policy (:func:`step_limit`, :func:`alarm_at`), the advice texts ``ADVICE`` and a
  lane's series of checks (:class:`MarginSeries`);
- :mod:`omr_core.checked`: the checked stepping loop (:func:`advance_checked`, the birth check and its look-ahead).

References
----------
.. [1] P. Qin, T. Zhao, Y. Zhang, Entropy 25(2):248 (2023), eqs. (1)-(4), (11)-(16), (29); method.md §10-§11.
"""

from __future__ import annotations

from .alarm import (
    ADVICE,
    BAR_IMMEDIATE,
    RATE_LIMIT,
    STEP_LIMIT,
    MarginSeries,
    alarm_at,
    alarm_rho,
    alarms,
    growth_rate,
    over,
    step_limit,
)
from .checked import LOOK_AHEAD, advance_checked, birth_numbers, check_due, escape_ahead, segment
from .eigen import eigenvalues
from .jacobian import (
    FAST,
    N_TERMS,
    N_X,
    POSE_KDT,
    SINE_GAIN,
    T_ADAPT,
    T_F,
    T_FHAT,
    T_INNER,
    T_OUTER,
    T_PLANT,
    TERMS,
    UNIT_TOL,
    X_ALPHA,
    X_OMEGA,
    X_PREV,
    X_Q,
    Margin,
    envelope_numbers,
    jacobian_terms,
    margin_at,
    margin_check,
    margin_numbers,
    network_slope,
    pose_counts,
    spectral_margin,
    step_jacobian,
)

__all__ = [
    "ADVICE", "BAR_IMMEDIATE", "FAST", "LOOK_AHEAD",
    "N_TERMS", "N_X", "POSE_KDT", "RATE_LIMIT", "SINE_GAIN", "STEP_LIMIT", "TERMS", "T_ADAPT", "T_F", "T_FHAT",
    "T_INNER", "T_OUTER", "T_PLANT", "UNIT_TOL", "X_ALPHA", "X_OMEGA", "X_PREV", "X_Q", "Margin", "MarginSeries",
    "advance_checked", "alarm_at", "alarm_rho", "alarms", "birth_numbers", "check_due", "eigenvalues",
    "envelope_numbers", "escape_ahead", "growth_rate", "jacobian_terms", "margin_at", "margin_check",
    "margin_numbers", "network_slope", "over", "pose_counts", "segment", "spectral_margin", "step_jacobian",
    "step_limit",
]  # fmt: skip
