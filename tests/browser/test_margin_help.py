"""The stability panel's help states the warning's limit the server applies at the run's dt (issue 21): per step
below dt = 1e-4 (the rate limit), the same 3 % per step from there on."""

from __future__ import annotations

import math
import re

import pytest

from omr_core.alarm import alarm_rho, step_limit

from .conftest import get_json, wait_dashboard
from .test_dashboard import call

pytestmark = pytest.mark.browser

NUMBERS = re.compile(r"more than ([\d.]+) % per step \(ρ̄ > ([\d.]+), ([\d.]+)/s at this dt\)")


@pytest.mark.parametrize("dt", [5e-5, 1e-4, 1e-3])
def test_the_help_states_the_servers_limit_at_the_runs_dt(page, live_server, dt):
    """At dt = 5e-5 the limit is 1.5 % per step (300/s), at 1e-4 and 1e-3 it is 3 % per step (300/s, 30/s): the
    help's three numbers are omr_core.alarm's for that dt (alarm_rho, step_limit), to the digits shown."""
    cfg = get_json(f"{live_server}/api/presets/fig8_figure_eight")["config"]
    cfg["scenario"]["dt"] = dt
    sid = call(live_server, "POST", "/api/sessions", {"config": cfg})["id"]
    try:
        page.route("**/viewer/**", lambda r: r.fulfill(status=200, content_type="text/html", body="<!doctype html>"))
        page.goto(f"{live_server}/s/{sid}")
        wait_dashboard(page)
        page.wait_for_function("() => document.querySelector('#stability .alarm-limit')?.textContent.includes('/s at')")
        found = NUMBERS.search(page.text_content("#stability .alarm-limit"))
        assert found, page.text_content("#stability .alarm-limit")
        shown = [float(g) for g in found.groups()]
        expected = [100 * (alarm_rho(dt) - 1), math.exp(step_limit(dt)), step_limit(dt) / dt]
        assert shown == [float(f"{x:.{digits}g}") for x, digits in zip(expected, (3, 5, 3), strict=True)]
        assert page.omr_log.console_errors == []
    finally:
        call(live_server, "DELETE", f"/api/sessions/{sid}")
