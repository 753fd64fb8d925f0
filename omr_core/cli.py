"""``omr-sim``: run a preset or a config file headless, print the metrics, write the run JSON; verify a run.

Examples
--------
``omr-sim presets`` · ``omr-sim run fig8_figure_eight --out run.json --csv samples.csv`` ·
``omr-sim run --config my.json --window 12.57 25.13`` · ``omr-sim replay run.json`` (re-simulate, compare every
section) · ``omr-sim export run.json --mcap out.mcap`` (for Foxglove, PlotJuggler: :mod:`omr_core.mcapfile`) ·
``omr-sim run fig8_figure_eight --disturb 10:kick:impulse=20,direction=90 --disturb 12:mass:m=20@1``
(scheduled disturbances: AT:KIND[:name=value,...][@LANE,...], omr_core.disturbances); tuning (sweeps, Optuna
studies, robustness, re-running a result's point): :mod:`omr_core.tuning.cli`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pydantic import ValidationError
from tqdm import tqdm

from . import metrics
from .config import ConfigError, RunConfig, config_error_from
from .cost import MIB, Budget, check_run
from .engine import Simulation, warm
from .mcapfile import write_mcap
from .runs import RunError, dumps, export_run, load_run, replay, samples_csv
from .scenarios import PRESETS, get_preset
from .tuning.cli import add_commands

PROGRESS_STEPS = 50_000


def _load_config(args: argparse.Namespace) -> RunConfig:
    if args.config:
        try:
            return RunConfig.model_validate_json(Path(args.config).read_text())
        except ValidationError as exc:
            raise config_error_from(exc) from None
    if args.preset not in PRESETS:
        raise ConfigError("preset", f"unknown preset {args.preset!r}", ", ".join(PRESETS))
    return get_preset(args.preset)


DISTURB_FORMAT = "AT:KIND[:name=value,...][@LANE,...], e.g. 10:kick:impulse=20,direction=90@0,1"


def _number(text: str) -> int | float:
    return int(text) if text.lstrip("-").isdigit() else float(text)


def parse_disturbance(text: str) -> dict[str, object]:
    """A ``--disturb`` argument as a ScheduledDisturbance dict (validated with the configuration).

    Parameters
    ----------
    text : str
        ``AT:KIND[:name=value,...][@LANE,...]``: the time [s], the kind (kick, mass, inertia, scale, friction,
        noise), its fields, and the target lanes (default all).

    Returns
    -------
    dict
        ``{"at", "lanes", "disturbance"}``.

    Raises
    ------
    ConfigError
        Not of that form.
    """
    head, _, lanes = text.partition("@")
    parts = head.split(":", 2)
    try:
        fields = dict(item.split("=", 1) for item in parts[2].split(",") if item) if len(parts) == 3 else {}
        return {
            "at": float(parts[0]),
            "lanes": [int(j) for j in lanes.split(",")] if lanes else None,
            "disturbance": {"kind": parts[1], **{k: _number(v) for k, v in fields.items()}},
        }
    except (ValueError, IndexError):
        raise ConfigError("--disturb", f"{text!r} is not a disturbance", DISTURB_FORMAT) from None


def _with_disturbances(cfg: RunConfig, texts: list[str] | None) -> RunConfig:
    """The configuration with the ``--disturb`` disturbances added to its schedule."""
    if not texts:
        return cfg
    data = cfg.model_dump()
    data["disturbances"] = [*data["disturbances"], *(parse_disturbance(t) for t in texts)]
    return RunConfig.model_validate(data)


def _run(sim: Simulation, quiet: bool) -> None:
    with tqdm(total=sim.total_steps, unit="step", unit_scale=True, disable=quiet or None, file=sys.stderr) as bar:
        while not sim.finished:
            bar.update(sim.advance(PROGRESS_STEPS))


def _cell(value: object) -> str:
    """A metric as the table writes it: ``3.142e-04``; a per-wheel list ``2/3/3/2``."""
    return "/".join(map(str, value)) if isinstance(value, list) else f"{value:.3e}"


def _metrics_table(sim: Simulation, t0: float | None, t1: float | None) -> str:
    """Every metric of the catalogue (a row each, with its unit) for every lane (a column each) over the window."""
    per_lane = [sim.metrics(j, t0, t1) for j in range(len(sim.lanes))]
    m = per_lane[0]
    head = [
        ("lane", *(lane.config.name for lane in sim.lanes)),
        ("controller", *(lane.config.controller for lane in sim.lanes)),
        ("status", *(lane.status for lane in sim.lanes)),
    ]
    rows = head + [
        (f"{metric.label} [{metric.unit}]" if metric.unit else metric.label, *(_cell(x[metric.name]) for x in per_lane))
        for metric in metrics.CATALOGUE
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    window = f"window [{m['t0']:.3f}, {m['t1']:.3f}] s"
    reasons = [f"  {lane.config.name}: {lane.reason}" for lane in sim.lanes if lane.reason]
    hits = [
        f"  t = {d.step * sim.dt:.4f} s, lanes {', '.join(map(str, d.lanes))}: {d.disturbance.model_dump()}"
        for d in sim.disturbances
    ]
    return "\n".join([window, *lines, *reasons, *(["disturbances:", *hits] if hits else [])])


def cmd_run(args: argparse.Namespace) -> int:
    """Run a preset or config and report."""
    config = _with_disturbances(_load_config(args), args.disturb)
    check_run(config, Budget.local(args.max_memory_mb))  # before any work, as the server does
    sim = Simulation(config)
    _run(sim, args.quiet)
    t0, t1 = args.window if args.window else (sim.config.scenario.horizon / 2, None)
    print(_metrics_table(sim, t0, t1))
    if args.out:
        Path(args.out).write_text(dumps(export_run(sim)))
        print(f"run written to {args.out} (digest {sim.digest()[:16]}…)")
    if args.csv:
        Path(args.csv).write_text(samples_csv(sim))
        print(f"samples written to {args.csv}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Verify that a run file reproduces: every recorded section is compared with a re-simulation."""
    record = load_run(Path(args.run).read_bytes())
    result = replay(record)
    print(result.reason)
    for name, same in result.sections.items():
        print(f"  {name:12s} {'matches' if same else 'DIFFERS'}")
    print(f"  digest expected {result.expected}\n         got      {result.digest}")
    return 0 if result.matches else 1


def cmd_export(args: argparse.Namespace) -> int:
    """Convert a run file to MCAP (:mod:`omr_core.mcapfile`), written beside the target and renamed when whole."""
    record = load_run(Path(args.run).read_bytes())
    out = Path(args.mcap)
    part = out.with_name(out.name + ".part")
    try:
        with part.open("wb") as f:
            write_mcap(record, f)
        part.replace(out)
    finally:
        part.unlink(missing_ok=True)
    print(f"MCAP written to {out} ({out.stat().st_size} bytes, {len(record.samples['t'])} samples per channel)")
    return 0


def cmd_presets(_: argparse.Namespace) -> int:
    """List the presets."""
    for name, preset in PRESETS.items():
        print(f"{name:28s} {preset.title}\n{'':28s} {preset.what_to_watch}")
    return 0


def parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(prog="omr-sim", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a preset or a config file to its horizon")
    _config_arguments(run)
    run.add_argument("--out", help="write the run record (JSON) here")
    run.add_argument("--csv", help="write the decimated samples (CSV) here")
    run.add_argument(
        "--window", nargs=2, type=float, metavar=("T0", "T1"), help="metrics window [s] (default [T/2, T])"
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--disturb", action="append", help=f"a scheduled disturbance (repeatable): {DISTURB_FORMAT}")
    run.set_defaults(func=cmd_run)
    rep = sub.add_parser("replay", help="re-simulate a run file and compare every recorded section")
    rep.add_argument("run", help="run JSON file")
    rep.set_defaults(func=cmd_replay)
    exp = sub.add_parser("export", help="convert a run file to another format (MCAP for Foxglove, PlotJuggler)")
    exp.add_argument("run", help="run JSON file")
    exp.add_argument("--mcap", required=True, help="write the run as MCAP here")
    exp.set_defaults(func=cmd_export)
    sub.add_parser("presets", help="list the presets").set_defaults(func=cmd_presets)
    add_commands(sub, _config_arguments, _load_config)
    return p


def _config_arguments(p: argparse.ArgumentParser) -> None:
    """The preset name or ``--config`` file a command starts from."""
    p.add_argument("preset", nargs="?", default="fig8_figure_eight", help="preset name (see 'omr-sim presets')")
    p.add_argument("--config", help="a RunConfig JSON file instead of a preset")
    p.add_argument(
        "--max-memory-mb",
        type=float,
        default=Budget().session_bytes / MIB,
        help="most recorded samples of the run, or of a job's points in flight [MiB] (default: the server's "
        "per-session budget); a larger configuration is refused before any work",
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``omr-sim``."""
    args = parser().parse_args(argv)
    try:
        if args.command not in ("presets", "export"):
            warm()
        return args.func(args)
    except (ConfigError, RunError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValidationError as exc:
        print(f"error: {config_error_from(exc)}", file=sys.stderr)
        return 2
    except (OSError, json.JSONDecodeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
