"""``omr-sim sweep | tune | robust | rerun``: the tuning subcommands of the command-line tool.

Examples
--------
``omr-sim sweep fig8_figure_eight --lane 1 --axis lane.k1:1:30:20 --axis lane.H:5:80:20:log`` ·
``omr-sim tune fig8_figure_eight --lane 1 --param lane.k1:1:30 --param lane.Gamma_r:1e-5:1e-2:log
--objective rms_e_p --constraint peak_tau:60 --trials 60`` ·
``omr-sim robust fig8_figure_eight --samples 200 --draw scenario.robot.m:uniform:0.8:1.2:scale`` ·
``omr-sim rerun data/tune/sweep-….json 17`` · any of them with ``--dask tcp://host:8786``.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

from ..config import ConfigError, RunConfig
from ..cost import Budget
from ..disturbances import Noise
from .evaluate import Window
from .jobcost import check_job
from .results import Row, TuneResult, load, rerun_row, save
from .robust import run_robust
from .runner import DaskRunner, make_runner
from .space import with_values
from .specs import (
    DEFAULT_DRAWS,
    Constraint,
    Draw,
    NoiseDraw,
    Objective,
    Range,
    RobustSpec,
    Spec,
    StudySpec,
    SweepSpec,
    with_window,
)
from .study import run_study
from .sweep import run_sweep


def _fields(text: str, n_min: int, n_max: int, what: str) -> list[str]:
    parts = text.split(":")
    if not n_min <= len(parts) <= n_max:
        raise ConfigError(what, f"cannot read {text!r}", _FORMATS[what])
    return parts


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(what, f"{text!r} is not a number", _FORMATS[what]) from None


_FORMATS = {
    "axis": "NAME:LOW:HIGH:STEPS[:log], e.g. lane.k1:1:30:20",
    "param": "NAME:LOW:HIGH[:log], e.g. lane.Gamma_r:1e-5:1e-2:log",
    "objective": "METRIC[:WEIGHT], e.g. effort:1e-6",
    "constraint": "METRIC:LIMIT (metric ≤ limit), e.g. peak_tau:60",
    "draw": "NAME:uniform:LOW:HIGH[:scale|:shift] or NAME:normal:MEAN:SD[:scale|:shift]",
    "set": "NAME=VALUE, e.g. scenario.horizon=6.28",
}


def parse_axis(text: str) -> dict:
    """``NAME:LOW:HIGH:STEPS[:log]`` as Axis fields."""
    f = _fields(text, 4, 5, "axis")
    scale = f[4] if len(f) == 5 else "linear"
    return {"name": f[0], "low": _number(f[1], "axis"), "high": _number(f[2], "axis"), "steps": f[3], "scale": scale}


def parse_range(text: str) -> Range:
    """``NAME:LOW:HIGH[:log]`` as a Range."""
    f = _fields(text, 3, 4, "param")
    scale = f[3] if len(f) == 4 else "linear"
    return Range(name=f[0], low=_number(f[1], "param"), high=_number(f[2], "param"), scale=scale)


def parse_objective(text: str) -> Objective:
    """``METRIC[:WEIGHT]`` as an Objective."""
    f = _fields(text, 1, 2, "objective")
    return Objective(metric=f[0], weight=_number(f[1], "objective") if len(f) == 2 else 1.0)


def parse_constraint(text: str) -> Constraint:
    """``METRIC:LIMIT`` as a Constraint."""
    f = _fields(text, 2, 2, "constraint")
    return Constraint(metric=f[0], limit=_number(f[1], "constraint"))


def parse_draw(text: str) -> Draw:
    """``NAME:DIST:A:B[:MODE]`` as a Draw."""
    f = _fields(text, 4, 5, "draw")
    mode = f[4] if len(f) == 5 else "value"
    return Draw(name=f[0], dist=f[1], a=_number(f[2], "draw"), b=_number(f[3], "draw"), mode=mode)


def _base(args: argparse.Namespace, load_config: Callable[[argparse.Namespace], RunConfig]) -> RunConfig:
    """The preset or config file, with ``--set`` values applied (lane parameters to ``--lane``, else lane 0)."""
    values = {}
    for item in args.set or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigError("set", f"cannot read {item!r}", _FORMATS["set"])
        values[name] = _number(value, "set")
    return with_values(load_config(args), getattr(args, "lane", 0), values)


def _window(values: list[float] | None) -> dict:
    """``--window T0 [T1]`` as the spec's window field; none given: the preset's (``specs.with_window``)."""
    if not values:
        return {}
    if len(values) > 2:
        raise ConfigError("--window", f"{len(values)} numbers given", "T0 or T0 T1 [s], e.g. --window 3")
    return {"window": Window(t0=values[0], t1=values[1] if len(values) == 2 else None)}


def _windowed(spec: Spec, base: RunConfig, band: float | None) -> Spec:
    """The spec with its window settled (``with_window``) and ``--band`` as its settling band."""
    spec = with_window(spec, base)
    if band is None:
        return spec
    return spec.model_copy(update={"window": Window(**{**spec.window.model_dump(), "band": band})})


def _common_spec(args: argparse.Namespace) -> dict:
    out = _window(args.window)
    if args.metrics:
        out["metrics"] = args.metrics.split(",")
    return out


def _out_path(args: argparse.Namespace, kind: str) -> Path:
    if args.out:
        return Path(args.out)
    return Path(args.data_dir) / "tune" / f"{kind}-{time.strftime('%Y%m%d-%H%M%S')}.json"


def _execute(args: argparse.Namespace, base: RunConfig, spec: Spec, job: Callable[..., TuneResult]) -> TuneResult:
    """Check the job's cost (omr_core.tuning.jobcost), then run ``job(runner=..., on_rows=...)`` with a progress bar."""
    runner = make_runner(args.dask, args.workers)
    try:
        total = check_job(base, spec, Budget.local(args.max_memory_mb), runner.workers).points
        with tqdm(total=total, unit="pt", disable=args.quiet or None, file=sys.stderr) as bar:

            def progress(done: int, _: int, rows: list[Row]) -> None:
                bar.update(done - bar.n)
                bar.set_postfix_str(rows[0].status if rows else "", refresh=False)

            return job(runner=runner, on_rows=progress)
    finally:
        if isinstance(runner, DaskRunner):
            runner.close()


def _report(result: TuneResult, path: Path) -> None:
    json_path, csv_path = save(result, path)
    w = result.spec.window
    print(f"metrics over t ∈ [{w.t0:g}, {'the horizon' if w.t1 is None else f'{w.t1:g}'}] s")
    counts: dict[str, int] = {}
    for r in result.rows:
        counts[r.status] = counts.get(r.status, 0) + 1
    by_status = ", ".join(f"{v} {k}" for k, v in counts.items())
    print(f"{result.spec.kind} {result.status}: {len(result.rows)} rows ({by_status})")
    print(f"written {json_path} and {csv_path}")


def _best_rows(result: TuneResult, metric: str, n: int = 5) -> None:
    scored = sorted((r for r in result.rows if r.metrics.get(metric) is not None), key=lambda r: r.metrics[metric])
    for r in scored[:n]:
        params = ", ".join(f"{k} = {v:.6g}" for k, v in r.params.items())
        print(f"  row {r.index}: {metric} = {r.metrics[metric]:.4e}  ({params})")


def cmd_sweep(args: argparse.Namespace, load_config: Callable[[argparse.Namespace], RunConfig]) -> int:
    """Run a sweep and write its result."""
    base = _base(args, load_config)
    spec = SweepSpec(lane=args.lane, axes=[parse_axis(a) for a in args.axis], **_common_spec(args))
    spec = _windowed(spec, base, args.band)
    result = _execute(args, base, spec, functools.partial(run_sweep, base, spec))
    _report(result, _out_path(args, "sweep"))
    print(f"best by {spec.metrics[0]}:")
    _best_rows(result, spec.metrics[0])
    return 0


def cmd_tune(args: argparse.Namespace, load_config: Callable[[argparse.Namespace], RunConfig]) -> int:
    """Run or resume an Optuna study and write its result."""
    base = _base(args, load_config)
    spec = StudySpec(
        lane=args.lane,
        params=[parse_range(p) for p in args.param],
        objectives=[parse_objective(o) for o in args.objective or ["rms_e_p"]],
        pareto=args.pareto,
        constraints=[parse_constraint(c) for c in args.constraint or []],
        sampler=args.sampler,
        n_trials=args.trials,
        batch=args.batch,
        seed=args.seed,
        **_common_spec(args),
    )
    spec = _windowed(spec, base, args.band)
    journal = Path(args.journal or Path(args.data_dir) / "tune" / f"{args.name}.journal")
    result = _execute(args, base, spec, functools.partial(run_study, base, spec, journal, args.name))
    _report(result, _out_path(args, f"study-{args.name}"))
    print(f"journal {journal}")
    s = result.summary
    if spec.pareto:
        print(f"Pareto front (feasible trials): {s['pareto']}")
    elif s["best"]:
        params = ", ".join(f"{k} = {v:.6g}" for k, v in s["best"]["params"].items())
        print(f"best trial {s['best']['trial']}: objective {s['best']['value']:.4e} ({params})")
    else:
        print("no feasible trial yet")
    return 0


def cmd_robust(args: argparse.Namespace, load_config: Callable[[argparse.Namespace], RunConfig]) -> int:
    """Run a Monte Carlo robustness study and write its result."""
    base = _base(args, load_config)
    lanes = [int(j) for j in args.lanes.split(",")] if args.lanes else None
    draws = {"draws": [parse_draw(d) for d in args.draw]} if args.draw else {}
    noise = {"noise": _noise_draw(args.noise, args.noise_factor)} if args.noise else {}
    spec = RobustSpec(lanes=lanes, samples=args.samples, seed=args.seed, **draws, **noise, **_common_spec(args))
    spec = _windowed(spec, base, args.band)
    result = _execute(args, base, spec, functools.partial(run_robust, base, spec))
    _report(result, _out_path(args, "robust"))
    metric = spec.metrics[0]
    for lane, s in result.summary.items():
        q = "  ".join(f"q{p}: {v:.3e}" if v is not None else f"q{p}: -" for p, v in s["metrics"][metric]["q"].items())
        print(f"  {lane}: {metric} {q}; diverged {s['diverged']}/{s['samples']}")
    return 0


def _noise_draw(text: str, factor: list[float] | None) -> NoiseDraw:
    """``--noise POSE,HEADING,OMEGA`` (σ in m, rad, rad/s) and ``--noise-factor LOW HIGH`` as a NoiseDraw."""
    try:
        pose, heading, omega = (float(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(
            "--noise", f"{text!r} is not POSE,HEADING,OMEGA", "three numbers, e.g. 0.001,0.002,0.05"
        ) from None
    low, high = factor or (1.0, 1.0)
    return NoiseDraw(sigma=Noise(pose=pose, heading=heading, omega=omega), low=low, high=high)


def cmd_rerun(args: argparse.Namespace, load_config: Callable[[argparse.Namespace], RunConfig]) -> int:
    """Re-run one row of a result file and compare its metrics."""
    result = load(Path(args.result).read_bytes())
    new = rerun_row(result, args.row)
    old = result.rows[args.row]
    same = new.status == old.status and new.metrics == old.metrics
    print(f"row {args.row} ({new.lane}, {', '.join(f'{k} = {v:.6g}' for k, v in new.params.items())}): {new.status}")
    for name, value in new.metrics.items():
        print(f"  {name:12s} stored {old.metrics.get(name)!r:24s} now {value!r}")
    print("same metrics" if same else "DIFFERENT metrics (edited file, other platform or versions?)")
    return 0 if same else 1


def add_commands(
    sub: argparse._SubParsersAction,
    common: Callable[[argparse.ArgumentParser], None],
    load_config: Callable[[argparse.Namespace], RunConfig],
) -> None:
    """Register the tuning subcommands.

    Parameters
    ----------
    sub : argparse subparsers
        Where to add ``sweep``, ``tune``, ``robust`` and ``rerun``.
    common : callable
        Adds the preset / ``--config`` arguments of ``omr-sim run`` to a parser.
    load_config : callable
        Reads the base configuration from those arguments.
    """

    def job(name: str, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_)
        common(p)
        p.add_argument(
            "--window",
            nargs="+",
            type=float,
            metavar="T",
            help="metrics window T0 [T1] [s] (T1 default: the horizon); default: the preset's window after its start "
            "transient (as on the page's metrics card), else the whole run; --window 0: the whole run",
        )
        p.add_argument("--band", type=float, metavar="B", help="settling band of settling_e_p [m] (default 0.001)")
        p.add_argument("--metrics", help="comma-separated metrics kept (first one ranks the printout)")
        p.add_argument("--out", help="result JSON (CSV beside it); default DATA_DIR/tune/<kind>-<time>.json")
        p.add_argument("--data-dir", default=os.environ.get("OMR_DATA_DIR", "data"), help="data directory")
        p.add_argument("--dask", metavar="ADDRESS", help="run on a Dask scheduler, e.g. tcp://host:8786")
        p.add_argument("--workers", type=int, help="local worker threads (default: every core)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.add_argument("--set", action="append", metavar="NAME=VALUE", help="change the base first (repeatable)")
        return p

    def one_lane(p: argparse.ArgumentParser) -> None:
        p.add_argument("--lane", type=int, default=0, help="index of the lane tuned (the others are left out)")

    sw = job("sweep", "grid over one or two parameters of one lane")
    one_lane(sw)
    sw.add_argument("--axis", action="append", required=True, help=_FORMATS["axis"] + " (once or twice)")
    sw.set_defaults(func=functools.partial(cmd_sweep, load_config=load_config))

    tu = job("tune", "auto-tune with Optuna (resumable from its journal file)")
    one_lane(tu)
    tu.add_argument("--param", action="append", required=True, help=_FORMATS["param"] + " (repeatable)")
    tu.add_argument("--objective", action="append", help=_FORMATS["objective"] + " (repeatable; default rms_e_p)")
    tu.add_argument("--pareto", action="store_true", help="a Pareto front of the objectives instead of their sum")
    tu.add_argument("--constraint", action="append", help=_FORMATS["constraint"] + " (repeatable)")
    tu.add_argument("--sampler", choices=("tpe", "cmaes", "random"), default="tpe", help="Optuna sampler")
    tu.add_argument("--trials", type=int, default=40, help="total trials (a resumed study runs the rest)")
    tu.add_argument("--batch", type=int, default=4, help="trials asked per round and run in parallel")
    tu.add_argument("--seed", type=int, default=0, help="sampler seed")
    tu.add_argument("--name", default="study", help="study name in the journal")
    tu.add_argument("--journal", help="Optuna journal file (default DATA_DIR/tune/<name>.journal)")
    tu.set_defaults(func=functools.partial(cmd_tune, load_config=load_config))

    ro = job("robust", "Monte Carlo over the scenario for given gains, lanes side by side")
    ro.add_argument("--lanes", help="comma-separated lane indices compared (default: all)")
    defaults = "; ".join(f"{d.name}:{d.dist}:{d.a:g}:{d.b:g}:{d.mode}" for d in DEFAULT_DRAWS)
    ro.add_argument("--draw", action="append", help=f"{_FORMATS['draw']} (repeatable; default: {defaults})")
    ro.add_argument("--samples", type=int, default=100, help="Monte Carlo samples")
    ro.add_argument("--seed", type=int, default=0, help="seed of the draws (and of each sample's noise seed)")
    ro.add_argument("--noise", help="sensor noise σ POSE,HEADING,OMEGA [m, rad, rad/s], e.g. 0.001,0.002,0.05")
    ro.add_argument("--noise-factor", nargs=2, type=float, metavar=("LOW", "HIGH"), help="uniform factor on σ")
    ro.set_defaults(func=functools.partial(cmd_robust, load_config=load_config))

    rr = sub.add_parser("rerun", help="re-run one row of a sweep, study or robustness result and compare")
    rr.add_argument("result", help="result JSON file")
    rr.add_argument("row", type=int, help="row position in the file (0-based)")
    rr.set_defaults(func=functools.partial(cmd_rerun, load_config=load_config))
