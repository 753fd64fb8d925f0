"""Issue 13: kick SMC and SOFNN-SMC with the same 20 N·s impulse at 10 s, then add seeded sensor noise.

The kick's velocity jump is Δv = p / (m + 4 Iw/R²) (docs/internals.md §3.2); SOFNN-SMC's error jumps and comes
back within half a second. The noise reaches the controller only: the recorded pose stays the true one, and
the same seed gives the same run (digest).
"""

import numpy as np

from omr_core import Simulation, get_preset
from omr_core.disturbances import Kick, Noise

sim = Simulation(get_preset("fig8_figure_eight"))
sim.advance(100_000)  # t = 10 s
v_before = sim.lanes[1].state[3:].copy()
sim.disturb(Kick(impulse=20.0, direction=90.0))  # both lanes, before step 100 000
r = sim.config.scenario.robot
dv = sim.J_plus @ (sim.lanes[1].state[3:] - v_before)
print(f"kick: Δv_body = {dv[0]:+.3f}, {dv[1]:+.3f} m/s; p/(m + 4Iw/R²) = {20 / (r.m + 4 * r.Iw / r.R**2):.3f} m/s")
sim.advance(20_000)  # to t = 12 s
S, t = sim.samples(), sim.samples()["t"]
e_p = np.hypot(S["L1.e_x"], S["L1.e_y"])
before, peak, after = (e_p[m].max() for m in ((t > 8) & (t < 10), (t >= 10) & (t < 10.5), (t > 10.5) & (t < 12)))
print(
    f"SOFNN-SMC e_p: {before * 1e3:.3f} mm before, {peak * 1e3:.3f} mm just after, {after * 1e3:.3f} mm 0.5-2 s later"
)
assert peak > 3 * before and after < 1.5 * before


def noisy(seed: int) -> str:
    """The digest of a short run with sensor noise of the given seed on the SOFNN-SMC lane."""
    s = Simulation(get_preset("fig8_figure_eight").model_copy(deep=True))
    s.disturb(Noise(pose=0.001, heading=0.002, omega=0.05, seed=seed), lanes=[1])
    s.advance(5_000)
    return s.digest()


print(f"noise, seed 42 twice: {noisy(42)[:12]}… {noisy(42)[:12]}…; seed 43: {noisy(43)[:12]}…")
assert noisy(42) == noisy(42) != noisy(43)
