"""Issue 19 items 7-8: a tune result file is checked row by row against its job and base, up to max_upload_bytes."""

from __future__ import annotations

import json

import pytest

from omr_core.scenarios import get_preset
from omr_core.tuning import Row, TuneResult, dumps
from omr_core.tuning.evaluate import DEFAULT_METRICS
from omr_core.tuning.specs import SweepSpec
from tests.server.util import new_session

HEADERS = {"content-type": "application/json"}


def _file(axes: list[dict], params: list[dict[str, float]]) -> dict:
    """A result of a sweep of lane 1 (SOFNN-SMC) of fig8 whose rows hold ``params``."""
    spec = SweepSpec(lane=1, axes=axes)
    metrics = dict.fromkeys(DEFAULT_METRICS, 0.125)
    rows = [Row(index=i, params=p, lane="SOFNN-SMC", status="finished", metrics=metrics) for i, p in enumerate(params)]
    return json.loads(dumps(TuneResult(base=get_preset("fig8_figure_eight"), spec=spec, rows=rows)))


K1 = {"name": "lane.k1", "low": 1.0, "high": 9.0, "steps": 2}
CAP = {"name": "lane.rule_capacity", "low": 16, "high": 256, "steps": 2}


def _post(http, doc: dict):
    return http.post("/api/tune/results", content=json.dumps(doc).encode(), headers=HEADERS)


@pytest.mark.parametrize(
    "params, field, code",
    [
        ({"lane.__class__": 1.0}, "rows[0].params.lane.__class__", "not a parameter"),
        ({"../../x": 1.0}, "rows[0].params.../../x", "not a parameter"),
        ({"lane.k1": 1e300, "lane.rule_capacity": 16}, "rows[0].params.lane.k1", "bounds"),
        ({"lane.k1": 2.0, "lane.rule_capacity": 1e12}, "rows[0].params.lane.rule_capacity", "bounds"),
    ],
)
def test_an_edited_row_is_refused_naming_it(http, params, field, code):
    """Issue 19 item 7: rows naming no parameter of the job, or values out of bounds, are refused (422)."""
    r = _post(http, _file([K1, CAP], [params, {"lane.k1": 9.0, "lane.rule_capacity": 256}]))
    assert r.status_code == 422 and r.json()["field"] == field and code in r.json()["message"], r.text
    assert r.json()["allowed"], r.text


def test_a_job_lane_missing_from_the_base_is_refused(http):
    """Issue 19 item 7: spec.lane 7 on a 2-lane base is refused, with the lanes there are."""
    doc = _file([K1], [{"lane.k1": 1.0}])
    doc["spec"]["lane"] = 7
    r = _post(http, doc)
    assert r.status_code == 422 and r.json()["field"] == "spec.lane", r.text
    assert r.json()["allowed"]["text"] == "0..1"


def test_a_row_for_another_lane_is_refused(http):
    """A row whose lane the job does not simulate is refused, naming the lanes it does."""
    doc = _file([K1], [{"lane.k1": 1.0}])
    doc["rows"][0]["lane"] = "SMC"
    r = _post(http, doc)
    assert r.status_code == 422 and r.json()["field"] == "rows[0].lane", r.text
    assert r.json()["allowed"]["choices"] == ["SOFNN-SMC"]


def test_a_row_refused_by_a_cross_field_rule_opens_as_an_error_not_a_500(http):
    """Values within their bounds that a rule refuses together (Mt1 ≥ Mt) import; opening the row says why."""
    axes = [
        {"name": "lane.Mt", "low": 0.3, "high": 0.5, "steps": 2},
        {"name": "lane.Mt1", "low": 0.4, "high": 0.6, "steps": 2},
    ]
    r = _post(http, _file(axes, [{"lane.Mt": 0.3, "lane.Mt1": 0.6}]))
    assert r.status_code == 201, r.text
    session = new_session(http, horizon=1.0)
    opened = http.post(f"/api/tune/jobs/{r.json()['id']}/rows/0/open", json={"session": session["id"]})
    assert opened.status_code == 422 and opened.json()["code"] == "invalid_value", opened.text
    assert "Mt1" in opened.json()["message"]
    http.delete(f"/api/sessions/{session['id']}")


def test_a_result_above_one_mib_imports(http, live):
    """Issue 19 item 8: a 4000-row result (> 1 MiB, < max_upload_bytes) opens again; the cap is max_upload_bytes."""
    axes = [K1 | {"steps": 40}, {"name": "lane.k2", "low": 1.0, "high": 9.0, "steps": 100}]
    doc = _file(axes, [{"lane.k1": 1.0 + i // 100 * 0.2, "lane.k2": 1.0 + i % 100 * 0.08} for i in range(4000)])
    body = json.dumps(doc).encode()
    assert 2**20 < len(body) < live.settings.max_upload_bytes
    r = http.post("/api/tune/results", content=body, headers=HEADERS)
    assert r.status_code == 201 and r.json()["done"] == 4000, r.text
