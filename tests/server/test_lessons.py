"""Lessons (server/api/lessons.py, GET /api/lessons) and GET /api/sessions/{sid}/dynamics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from omr_core.dynamics import inertia_matrix
from server.api.lessons import MAX_FILE_BYTES, Lesson, check_claims, load_lessons
from server.config import REPO_ROOT

from .conftest import make_server

GOOD = {
    "title": "t",
    "figure": "Fig. 8",
    "preset": "fig8_figure_eight",
    "text": "x",
    "change": {"scope": "lane", "lane": 1, "path": "k1", "value": 5.0},
}


CLAIM = {"metric": "rms_e_p", "lane": 1, "window": [3.0, 4.0], "direction": "smaller", "factor": 2.0, "versus": 0}
SHIPPED = sorted((REPO_ROOT / "lessons").glob("*.json"))


def _write(folder: Path, name: str, data) -> None:
    (folder / name).write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")


def test_repository_lessons_all_valid():
    """Every lesson shipped in lessons/ validates, in file order from Fig. 8 to Fig. 16."""
    res = load_lessons(REPO_ROOT / "lessons")
    assert res.problems == []
    figs = [lesson.figure for lesson in res.lessons]
    assert len(figs) >= 8 and figs[0].startswith("Fig. 8") and figs[-1].startswith("Fig. 16")


@pytest.mark.parametrize(
    ("name", "data", "needle"),
    [
        ("a.json", {**GOOD, "preset": "nope"}, "unknown preset"),
        ("b.json", {**GOOD, "change": {**GOOD["change"], "value": 5000.0}}, "does not apply"),
        ("c.json", {**GOOD, "change": {**GOOD["change"], "lane": 5}}, "has 2 lanes"),
        ("d.json", {**GOOD, "change": {"scope": "scenario", "lane": 0, "path": "dt", "value": 1e-4}}, "lane"),
        ("e.json", {**GOOD, "extra": 1}, "extra"),
        ("f.json", {**GOOD, "title": 7}, "title"),
        ("g.json", {**GOOD, "id": "x"}, "'id'"),
        ("h.json", "[" * 100_00, "not UTF-8 JSON"),
        ("i.json", "x" * (MAX_FILE_BYTES + 1), "larger than"),
        ("j.json", [1, 2], "one JSON object"),
        ("bad name!.json", GOOD, "name: 1-64"),
        ("k.json", {**GOOD, "claims": [{**CLAIM, "metric": "speed"}]}, "claims[0].metric"),
        ("l.json", {**GOOD, "claims": [{**CLAIM, "window": [3.0, 99.0]}]}, "t1 ≤ 25.1327 s"),
        ("m.json", {**GOOD, "claims": [{**CLAIM, "window": [4.0, 3.0]}]}, "0 ≤ t0 < t1"),
        ("n.json", {**GOOD, "claims": [{**CLAIM, "versus": 1}]}, "another lane than 1"),
        ("o.json", {**GOOD, "claims": [{**CLAIM, "lane": 2}]}, "claims[0].lane 2: the preset has 2 lanes"),
        ("p.json", {**GOOD, "change": None, "claims": [{**CLAIM, "versus": "without"}]}, "needs the lesson's change"),
        ("q.json", {**GOOD, "change": {**GOOD["change"], "at": 5.0}, "claims": [CLAIM]}, "before the change at 5"),
        ("r.json", {**GOOD, "claims": [{**CLAIM, "factor": 0.5}]}, "factor"),
        ("s.json", {**GOOD, "claims": [CLAIM] * 5}, "claims"),
    ],
)
def test_bad_lesson_files_refused_by_name(tmp_path, name, data, needle):
    """A hostile or broken file is left out with a reason; a good neighbour is still served."""
    _write(tmp_path, name, data)
    _write(tmp_path, "z_good.json", GOOD)
    res = load_lessons(tmp_path)
    assert [lesson.id for lesson in res.lessons] == ["z_good"]
    assert len(res.problems) == 1 and res.problems[0].file == name[:80]
    assert needle in res.problems[0].message


def test_lessons_route_and_dynamics(tmp_path_factory, tmp_path):
    """GET /api/lessons serves the folder; the dynamics route gives M of eq. (4) and λmin(H) per lane."""
    _write(tmp_path, "01.json", GOOD)
    _write(tmp_path, "02.json", {**GOOD, "preset": "x"})
    server = make_server(tmp_path_factory, lessons_dir=tmp_path, scene=False)
    try:
        with server.client() as c:
            body = c.get("/api/lessons").json()
            assert [x["id"] for x in body["lessons"]] == ["01"] and body["problems"][0]["file"] == "02.json"
            cfg = {"lanes": [{"name": "a", "controller": "smc", "H": [20, 30, 40, 50]}]}
            sid = c.post("/api/sessions", json={"config": cfg}).json()["id"]
            dyn = c.get(f"/api/sessions/{sid}/dynamics").json()
            r = c.get(f"/api/sessions/{sid}").json()["config"]["scenario"]["robot"]
            M = inertia_matrix(r["R"], r["lx"], r["ly"], r["m"], r["Iz"], r["Iw"])
            np.testing.assert_allclose(dyn["M"], M, rtol=0, atol=0)
            assert dyn["lambda_min_H"] == [20.0]
            assert c.get("/api/sessions/nope/dynamics").status_code == 404
    finally:
        server.stop()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_lesson_claims_hold(path):
    """Each shipped lesson states what the class should see as claims, and every claim holds in the engine."""
    lesson = Lesson.model_validate({"id": path.stem, **json.loads(path.read_text(encoding="utf-8"))})
    results = check_claims(lesson)
    assert results, f"{path.name} states no claim"
    assert all(r.holds for r in results), "\n".join(r.text() for r in results)


@pytest.mark.parametrize(
    ("change", "claim"),
    [
        # lesson 4's old words: "learn ten times slower (Γr = 2e-5)": θ̂̇ = s ζ/Γr, so the error falls instead
        ({"scope": "lane", "lane": 1, "path": "Gamma_r", "value": 2e-5}, ("rms_e_p", 1, "larger", 1.0)),
        # lesson 3's old words: SOFNN-SMC's band and |s| shrink about threefold with H = 60 (they fall ~10 %)
        ({"scope": "lane", "lane": 1, "path": "H", "value": 60.0}, ("mean_s", 1, "smaller", 2.5)),
        ({"scope": "lane", "lane": 1, "path": "H", "value": 60.0}, ("mean_band", 1, "smaller", 2.5)),
    ],
)
def test_false_claims_fail(change, claim):
    """The claims of the old lessons 3 and 4 do not hold: the check can fail, and says what it measured."""
    preset = "fig8_figure_eight" if change["path"] == "H" else "fig12_large_figure_eight"
    metric, lane, direction, factor = claim
    c = {
        "metric": metric,
        "lane": lane,
        "window": [3.0, 12.57],
        "direction": direction,
        "factor": factor,
        "versus": "without",
    }
    lesson = Lesson.model_validate(
        {"id": "x", "title": "t", "preset": preset, "text": "", "change": change, "claims": [c]}
    )
    (result,) = check_claims(lesson)
    assert not result.holds and "does NOT hold" in result.text()


def test_claims_are_served_in_words_with_the_lane_names():
    """GET /api/lessons gives each claim as a sentence with the preset's lane names (shown under the expectation)."""
    lesson = Lesson.model_validate(
        {**GOOD, "id": "x", "claims": [CLAIM, {**CLAIM, "versus": "without", "factor": 1.0}]}
    )
    assert lesson.model_dump()["claim_texts"] == [
        "RMS position error e_p of SOFNN-SMC over [3, 4] s: at least 2× smaller than SMC",
        "RMS position error e_p of SOFNN-SMC over [3, 4] s: no larger than SOFNN-SMC without the change",
    ]
