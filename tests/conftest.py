"""Settings for every test directory.

Hypothesis's per-example deadline (200 ms by default) is a timing assertion: a first example that compiles a numba
kernel, or any example on a busy shared machine, outlasts it and fails a correct test as "flaky". The suite checks
values, never the clock, so the deadline is off everywhere.

In CI (``CI`` set, as ``.ci/run`` runs) the examples are derandomised: the same examples on every CI run, so a
green run means the same tests pass, and a new counter-example is found by a local run (random examples, saved
in .hypothesis/) and then kept as an explicit test, as test_preview's seam case was.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("omr", deadline=None)
settings.register_profile("omr-ci", deadline=None, derandomize=True)
settings.load_profile("omr-ci" if os.environ.get("CI") else "omr")
