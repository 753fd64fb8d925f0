"""The measured values behind the figure checks T1-T5 and P1-P4 (method.md §13), for the README.

Run: ``python benchmarks/figures.py``. Thresholds are asserted in tests/core/test_figures.py; this prints the
numbers themselves next to method.md's indicative values.
"""

from __future__ import annotations

import numpy as np

from omr_core.checks import approximation_error, peak_torque, turning, v_along
from omr_core.config import RunConfig
from omr_core.engine import Simulation, warm
from omr_core.scenarios import get_preset


def run(name: str, **scenario: object) -> Simulation:
    cfg = get_preset(name)
    cfg = RunConfig.model_validate({**cfg.model_dump(), "scenario": {**cfg.scenario.model_dump(), **scenario}})
    sim = Simulation(cfg)
    sim.run_to_end()
    return sim


def main() -> None:
    warm()
    for name, eq in (("fig8_figure_eight", "(28)"), ("fig12_large_figure_eight", "(30)")):
        sim = run(name)
        T = sim.config.scenario.horizon
        smc, sofnn = sim.metrics(0, T / 2), sim.metrics(1, T / 2)
        print(
            f"eq. {eq}: RMS_w e_p SMC {smc['rms_e_p'] * 1e3:.3f} mm, SOFNN-SMC {sofnn['rms_e_p'] * 1e3:.4f} mm "
            f"(ratio {smc['rms_e_p'] / sofnn['rms_e_p']:.0f}); RMS_w (e_x, e_y, e_θ) SMC "
            f"({smc['rms_e_x']:.2e}, {smc['rms_e_y']:.2e}, {smc['rms_e_theta']:.2e}), SOFNN-SMC "
            f"({sofnn['rms_e_x']:.2e}, {sofnn['rms_e_y']:.2e}, {sofnn['rms_e_theta']:.2e})"
        )
        births = [max(rb["born"]) * sim.dt for rb in sim.rule_bases(1)]
        print(
            f"  T4 ‖F−F̂‖/‖F‖ per wheel {np.round(approximation_error(sim, 1), 3).tolist()}; rules R_i(T) "
            f"{sofnn['rules']}, peak FR_i {sofnn['firing_peak']}, last rule born at {max(births):.2f} s"
        )
    for name in ("fig15_line_preview", "fig16_circle_preview", "fig16_entry_sweep"):
        sim = run(name, horizon=3.0, record_rate=1e4, sample_cap=40_000)
        for j, lane in enumerate(sim.lanes):
            print(
                f"{name} {lane.config.name:24s} min v_along {v_along(sim, j):+.2f} m/s, turning "
                f"{turning(sim, j):5.0f}°, peak |τ| {peak_torque(sim, j):6.0f} N·m"
            )


if __name__ == "__main__":
    main()
