"""Shared test steps: short configs and sessions."""

from __future__ import annotations

from typing import Any

import httpx


def preset_config(http: httpx.Client, name: str = "fig8_figure_eight", horizon: float = 2.0, **scenario: Any):
    config = http.get(f"/api/presets/{name}").json()["config"]
    config["scenario"].update(horizon=horizon, **scenario)
    return config


def new_session(http: httpx.Client, config: dict[str, Any] | None = None, **kw: Any) -> dict[str, Any]:
    r = http.post("/api/sessions", json={"config": config or preset_config(http, **kw)})
    assert r.status_code == 201, r.text
    return r.json()
