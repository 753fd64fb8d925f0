"""Fig. 15: the preview strategy on the line (31): the Bezier re-plan and the absence of a reversal."""

from omr_core import Simulation, get_preset
from omr_core.checks import v_along

cfg = get_preset("fig15_line_preview")
sc = cfg.scenario.model_copy(update={"horizon": 3.0, "record_rate": 1e4, "sample_cap": 40_000})
sim = Simulation(cfg.model_copy(update={"scenario": sc}))
sim.run_to_end()
plan = sim.lanes[0].plans[0]
print(f"plan: start {plan.p0}, virtual point {plan.p_vir}, entry {plan.p_ety}, tf = {plan.tf:.2f} s")
for j, lane in enumerate(sim.lanes):
    print(f"{lane.config.name:20s} min velocity along the path {v_along(sim, j):+.2f} m/s")
assert v_along(sim, 0) > -0.01 > -0.1 > v_along(sim, 1)  # check P1
