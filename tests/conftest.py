"""Settings for every test directory.

Hypothesis's per-example deadline (200 ms by default) is a timing assertion: a first example that compiles a numba
kernel, or any example on a busy shared machine, outlasts it and fails a correct test as "flaky". The suite checks
values, never the clock, so the deadline is off everywhere.
"""

from __future__ import annotations

from hypothesis import settings

settings.register_profile("omr", deadline=None)
settings.load_profile("omr")
