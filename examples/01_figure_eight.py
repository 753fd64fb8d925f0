"""Fig. 8: race SMC against SOFNN-SMC on the figure-eight (28) and compare their errors over [T/2, T]."""

from omr_core import Simulation, get_preset

sim = Simulation(get_preset("fig8_figure_eight"))
sim.run_to_end()
T = sim.config.scenario.horizon
smc, sofnn = (sim.metrics(j, T / 2) for j in range(2))
print(f"RMS position error: SMC {smc['rms_e_p'] * 1e3:.2f} mm, SOFNN-SMC {sofnn['rms_e_p'] * 1e3:.3f} mm")
assert sofnn["rms_e_p"] < 0.2 * smc["rms_e_p"]  # check T1 of method.md §13
