"""Issue 19 item 3: a run file's parse is bounded before it is built: no dict of a hostile file's keys."""

from __future__ import annotations

import json

import pytest

from omr_core.engine import Simulation
from omr_core.runs import RunError, dumps, export_run, load_run

from .helpers import preset

N_KEYS = 1_500_000


@pytest.fixture(scope="module")
def text() -> str:
    sim = Simulation(preset("fig8_figure_eight", horizon=0.2))
    sim.run_to_end()
    return dumps(export_run(sim))


def _keys(n: int) -> str:
    return ",".join(f'"k{i}":0' for i in range(n))


def _refused(data: str, monkeypatch) -> RunError:
    """Load ``data`` with msgspec's dict decoding of raw members forbidden: a refusal must not build one."""
    import omr_core.runs as runs

    real = runs.msgspec.json.decode

    def no_dicts(raw, type=None, **kw):  # noqa: A002 - msgspec's own keyword
        assert type != dict[str, runs.msgspec.Raw], "a dict of every key was built"
        return real(raw, type=type, **kw) if type is not None else real(raw, **kw)

    monkeypatch.setattr(runs.msgspec.json, "decode", no_dicts)
    with pytest.raises(RunError) as exc:
        load_run(data.encode())
    return exc.value


def test_many_keys_in_the_samples_are_refused_at_the_first(text, monkeypatch):
    """1.5 M tiny keys in ``samples``: refused naming the first, without a dict of them."""
    i = text.index('"samples":') + len('"samples":')
    err = _refused(text[:i] + "{" + _keys(N_KEYS) + "," + text[i + 1 :], monkeypatch)
    assert err.field == "samples.k0" and "not a signal column" in err.message


def test_many_keys_at_the_top_level_are_refused_at_the_first(text, monkeypatch):
    """1.5 M tiny keys at the top level: refused naming the first unknown field."""
    err = _refused("{" + _keys(N_KEYS) + "," + text[1:], monkeypatch)
    assert err.field == "k0" and err.message == "unknown field"


@pytest.mark.parametrize("section", ["lanes", "events"])
def test_a_section_with_more_keys_than_its_run_can_hold_is_refused_before_decoding(text, monkeypatch, section):
    """Tiny keys packed into a lane record or an event: refused (too_large) from a scan, with the bound."""
    import omr_core.runs as runs

    i = text.rindex(f'"{section}":') + len(f'"{section}":') + 1  # inside the section's list (not config's)
    comma = "" if text[i] == "]" else ","
    bad = text[:i] + "{" + _keys(N_KEYS // 10) + "}" + comma + text[i:]
    decoded = []
    real = runs._decode
    monkeypatch.setattr(runs, "_decode", lambda raw, kind, field: decoded.append(field) or real(raw, kind, field))
    with pytest.raises(RunError) as exc:
        load_run(bad.encode())
    assert exc.value.kind == "too_large" and exc.value.field == section
    assert section not in decoded  # refused from the scan, not after decoding
    assert exc.value.allowed.max < N_KEYS // 10


def test_a_legitimate_file_still_loads(text):
    """The bounds refuse nothing an export writes: the file loads and its keys are below every bound."""
    record = load_run(text.encode())
    assert record.steps == json.loads(text)["steps"]
