"""Change a gain while the robot moves, as the dashboard does, and replay the run from its record."""

from omr_core import Simulation, export_run, get_preset, load_run, replay
from omr_core.runs import dumps

cfg = get_preset("fig8_figure_eight")
sim = Simulation(cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"horizon": 2.0})}))
sim.advance(10_000)  # 1 s
event = sim.set(1, "k1", 8.0)  # lane 1 (SOFNN-SMC): outer gain k1 from 3 to 8 s⁻¹
sim.run_to_end()
print(f"applied at step {event.step}: {event.path} {event.old} → {event.new}")
result = replay(load_run(dumps(export_run(sim))))
print(f"replay: {result.reason}")
assert result.matches
