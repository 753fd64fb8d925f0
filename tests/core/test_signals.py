"""The signal names come from the kernel's column constants: one name per sample column, in column order."""

from __future__ import annotations

import numpy as np

from omr_core import _kernel as K
from omr_core.engine import SIGNAL_NAMES, Simulation

from .helpers import preset


def test_every_signal_column_has_one_name_in_column_order():
    assert sorted(K.SIGNAL_COLUMNS.values()) == list(range(1, K.N_SIG))  # none missing, none twice, t is column 0
    assert [K.SIGNAL_COLUMNS[n] for n in SIGNAL_NAMES] == list(range(1, K.N_SIG))


def test_names_read_the_columns_they_say():
    """Recorded samples: E = Pref − P in the world frame, e = R(θ)ᵀE in the body frame (eq. (14)), the rule
    counts R_i those of the final rule bases."""
    sim = Simulation(preset("fig8_figure_eight", horizon=0.05))
    sim.run_to_end()
    c = {k.removeprefix("L1."): v for k, v in sim.samples().items()}
    np.testing.assert_allclose(c["EX"], c["Xref"] - c["X"], atol=1e-15)
    np.testing.assert_allclose(c["EY"], c["Yref"] - c["Y"], atol=1e-15)
    th = c["theta"]
    np.testing.assert_allclose(c["e_x"], np.cos(th) * c["EX"] + np.sin(th) * c["EY"], atol=1e-12)
    np.testing.assert_allclose(c["e_y"], -np.sin(th) * c["EX"] + np.cos(th) * c["EY"], atol=1e-12)
    assert [c[f"R{i}"][-1] for i in range(1, 5)] == list(sim.lanes[1].rules["n_rules"])
