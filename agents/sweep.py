"""Sweeps on Ray Tune: the project's own training and evaluation as the trainable.

Each trial is one ``linefollow train`` run of the sweep's recipe with its parameters applied
(:func:`~linefollow_agents.sweep_config.trial_config`), followed by the evaluation the shipped
policies get: the four paper routes against the 5-manoeuvre mode and the first ``heldout``
held-out generated routes. The trial reports :data:`~linefollow_agents.sweep_config.METRICS`
once, with its model and metadata as the trial's checkpoint.

Why it is built this way:

* **Ray Tune, not a home-made pool**: the same code runs on an embedded local Ray (the
  machine's cores) or a cluster (:mod:`linefollow_agents.ray_session`); Tune schedules trials
  by their CPUs, records the experiment's state (``<out>/<name>/tune``) and restores it, so an
  interrupted sweep resumes without redoing finished trials (:func:`run_sweep` with
  ``resume=True``: ``Tuner.restore``).
* **Repeatable**: a trial's result depends only on its parameters (training is seeded and runs
  one torch thread; evaluation is deterministic), random search draws from the sweep's
  ``seed``, and rows are sorted by their parameters: the same file gives the same table,
  locally or on a cluster. Wall times go to ``timing.json``, apart from the table.
* **A failed trial is a row**: it is reported as it fails (``FailureConfig(max_failures=0)``)
  and the others go on.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from ray import tune
from ray.tune.search.basic_variant import BasicVariantGenerator

from linefollow_env.jsonio import to_jsonable, write_json

from .evaluate import evaluate_heldout, load_policy, paper_route_rows
from .sweep_config import ALL_METRICS, PAPER_ROUTE_METRICS, Sweep, SweepError, trial_config
from .train import train, update_metadata
from .train_config import HELDOUT_SEED_START, TrainConfig

TUNE_DIR = "tune"


# ---------------------------------------------------------------------- the trainable
def trial_metrics(policy: Any, heldout: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """The reported metrics of a trained policy, and the evaluation sections for its metadata."""
    rows = paper_route_rows(policy)
    ratios = [r["lateral_rmse_ratio_to_manoeuvre5"] for r in rows]
    metrics: dict[str, Any] = {
        "lateral_rmse_ratio_mean": float(sum(ratios) / len(ratios)),
        "lateral_rmse_ratio_max": float(max(ratios)),
        "paper_completed": int(sum(bool(r["completed"]) for r in rows)),
        "rms_wheel_speed_difference_m_s": float(sum(r["rms_wheel_speed_difference_m_s"] for r in rows) / len(rows)),
        "mean_speed_m_s": float(sum(r["mean_speed_m_s"] for r in rows) / len(rows)),
    }
    metrics.update(
        {key: float(r["lateral_rmse_ratio_to_manoeuvre5"]) for key, r in zip(PAPER_ROUTE_METRICS, rows, strict=True)}
    )
    sections: dict[str, Any] = {"paper_routes": rows}
    if heldout:
        # The first ``heldout`` held-out seeds (HELDOUT_SEEDS holds the first 100 only).
        summary = evaluate_heldout(policy, range(HELDOUT_SEED_START, HELDOUT_SEED_START + heldout))
        metrics["heldout_completion"] = float(summary["completion_rate"])
        metrics["heldout_lateral_rmse_m"] = summary["lateral_rmse_m_mean"]
        sections["heldout"] = summary
    else:
        metrics["heldout_completion"] = metrics["heldout_lateral_rmse_m"] = None
    return metrics, sections


def run_trial(
    params: dict[str, Any], recipe: dict[str, Any], timesteps: int | None, heldout: int, sweep_name: str
) -> None:
    """Tune's function trainable: train, evaluate, report the metrics with the model as checkpoint."""
    started = time.time()
    config = trial_config(TrainConfig.from_dict(recipe), params, timesteps, source=f"sweep {sweep_name}")
    with tempfile.TemporaryDirectory(prefix="linefollow-trial-") as tmp:
        result = train(config, tmp, progress=False, threads=1)
        policy = load_policy(result.model_path, trust=True)  # the model this trial has just trained
        metrics, sections = trial_metrics(policy, heldout)
        update_metadata(result.metadata_path, sweep={"name": sweep_name, "params": params}, **sections)
        timing = {
            "started_unix": started,
            "wall_s": time.time() - started,
            "train_wall_s": result.metadata["training"]["wall_time_s"],
        }
        tune.report({**metrics, **timing}, checkpoint=tune.Checkpoint.from_directory(tmp))


# ---------------------------------------------------------------------- progress
def _label(params: dict[str, Any], keys: Sequence[str]) -> str:
    return " ".join(f"{k}={_fmt(params.get(k))}" for k in keys)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "-" if value is None else str(value)


def _error_line(error: Any) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    errors = [line for line in lines if "Error" in line.split(":", 1)[0] or "Exception" in line.split(":", 1)[0]]
    return (errors or lines or ["unknown error"])[-1][:300]


class Progress(tune.Callback):
    """One line per trial event on ``stream``: started, done (with its headline metrics), failed (why)."""

    def __init__(self, sweep: Sweep, stream: TextIO | None = None, out_dir: Path | None = None) -> None:
        self.sweep, self.stream, self.out_dir = sweep, stream, out_dir
        self.keys = list(sweep.vary)
        self.done = self.failed = 0

    def setup(self, **info: Any) -> None:
        # A resumed run (Tune restores this callback as saved) counts on from the interrupted run's
        # rows: its finished trials are kept, not run again, and report no event.
        out_dir = getattr(self, "out_dir", None)  # a callback saved by an older release has none
        recorded = out_dir / "trials.json" if out_dir is not None else None
        if recorded is not None and recorded.is_file():
            previous = json.loads(recorded.read_text()).get("rows", [])
            self.done = sum(r.get("status") == "ok" for r in previous)
            self.failed = sum(r.get("status") == "failed" for r in previous)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "stream": None}  # Tune saves its callbacks with the experiment: not a file

    def _print(self, text: str) -> None:
        print(text, file=self.stream or sys.stdout, flush=True)

    def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self._print(f"  started   {_label(trial.config, self.keys)}")

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.done += 1
        r = trial.last_result or {}
        head = ", ".join(
            f"{m} {_fmt(r.get(m))}"
            for m in ("lateral_rmse_ratio_mean", "heldout_completion", "rms_wheel_speed_difference_m_s")
        )
        wall = r.get("wall_s")
        self._print(
            f"[{self.done + self.failed}/{self.sweep.n_trials}] done      {_label(trial.config, self.keys)}: "
            f"{head}" + (f" ({wall:.0f} s)" if wall else "")
        )

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.failed += 1
        error = ""
        path = getattr(trial, "error_file", None)
        if path and Path(path).is_file():
            error = Path(path).read_text()
        self._print(
            f"[{self.done + self.failed}/{self.sweep.n_trials}] FAILED    {_label(trial.config, self.keys)}: "
            f"{_error_line(error)} (the sweep goes on)"
        )


# ---------------------------------------------------------------------- the sweep
@dataclass
class SweepOutcome:
    """What a sweep produced: one row per trial (sorted by parameters), the best row, where it went."""

    sweep: Sweep
    rows: list[dict[str, Any]]
    out_dir: Path
    best: dict[str, Any] | None = None
    timing: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def interrupted(self) -> bool:
        return any(r["status"] == "unfinished" for r in self.rows) or len(self.rows) < self.sweep.n_trials

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "failed"]


def param_space(sweep: Sweep) -> dict[str, Any]:
    """Tune's search space of the sweep: grid values, or distributions drawn by the seeded generator."""
    space = {}
    for path, spec in sweep.vary.items():
        if sweep.search == "grid":
            space[path] = tune.grid_search(list(spec))
        elif isinstance(spec, list):
            space[path] = tune.choice(spec)
        else:
            kind, args = next(iter(spec.items()))
            if kind == "choice":
                space[path] = tune.choice(args)
            elif kind == "randint":  # [low, high] as the file says (Tune's randint leaves high out)
                space[path] = tune.randint(args[0], args[1] + 1)
            else:
                space[path] = getattr(tune, kind)(*args)
    return space


def _trainable(sweep: Sweep) -> Any:
    recipe = sweep.recipe_config.to_dict()
    trainable = tune.with_parameters(
        run_trial, recipe=recipe, timesteps=sweep.timesteps, heldout=sweep.heldout, sweep_name=sweep.name
    )
    return tune.with_resources(trainable, {"cpu": sweep.cpus})


def _sort_key(row: dict[str, Any] | None, keys: Sequence[str]) -> tuple:
    if row is None:  # a random-search trial Tune had not drawn yet: after every drawn one
        return (1,)
    return (0, *((str(type(row[k]).__name__), row[k]) for k in keys))


def _rows(sweep: Sweep, results: Any) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[int, Any]]:
    keys = list(sweep.vary)
    rows, timing, checkpoints = [], [], {}
    entries = []
    for result in results:
        config = result.config or {}  # empty for a trial that never reported (an interrupted sweep)
        params = {k: config.get(k) for k in keys} if config else None
        metrics = result.metrics or {}
        if result.error is not None:
            status, error = "failed", _error_line(result.error)
        elif "lateral_rmse_ratio_mean" in metrics:
            status, error = "ok", ""
        else:
            status, error = "unfinished", ""
        entries.append([params, metrics, status, error, result.checkpoint])
    if sweep.search == "grid":
        # Every combination is known: the unfinished trials are the ones no result names, so that
        # each row keeps its parameters and a trial's number never depends on which ones finished.
        missing = sweep.grid()
        for entry in entries:
            if entry[0] is not None and entry[0] in missing:
                missing.remove(entry[0])
        for entry in entries:
            if entry[0] is None and missing:
                entry[0] = missing.pop(0)
        entries += [[params, {}, "unfinished", "", None] for params in missing]
    entries.sort(key=lambda e: _sort_key(e[0], keys))
    for index, (params, metrics, status, error, checkpoint) in enumerate(entries):
        params = params if params is not None else dict.fromkeys(keys)
        row = {"trial": index, **params, "status": status, "error": error}
        row.update({m: (metrics.get(m) if status == "ok" else None) for m in ALL_METRICS})
        rows.append(to_jsonable(row, default=str))
        if status == "ok":
            timing.append(
                {"trial": index, **params, **{k: metrics.get(k) for k in ("wall_s", "train_wall_s", "started_unix")}}
            )
            checkpoints[index] = checkpoint
    return rows, timing, checkpoints


def best_row(sweep: Sweep, rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The finished trial with the best ``report.best`` (ties: the lowest trial number)."""
    ok = [r for r in rows if r["status"] == "ok" and r.get(sweep.best) is not None]
    if not ok:
        return None
    sign = 1.0 if sweep.mode == "min" else -1.0
    return min(ok, key=lambda r: (sign * r[sweep.best], r["trial"]))


def check_resume(sweep: Sweep, out_dir: Path) -> None:
    """That ``out_dir`` holds an interrupted run of ``sweep`` (same file, same overrides): else SweepError."""
    recorded = json.loads((out_dir / "sweep.json").read_text()) if (out_dir / "sweep.json").is_file() else None
    if recorded is None or not tune.Tuner.can_restore(str(out_dir / TUNE_DIR)):
        raise SweepError(f"{out_dir}: no interrupted sweep to resume here (run it without --resume)")
    now = to_jsonable(sweep.to_dict(), default=str)
    differ = sorted(k for k in now if k != "source" and recorded.get(k) != now[k])
    if differ:
        raise SweepError(
            f"{sweep.source}: {', '.join(differ)}: differ from the interrupted run in {out_dir} "
            "(resume with the same file and overrides, or run it afresh without --resume)"
        )


@contextmanager
def _quiet_tune() -> Iterator[None]:
    """Tune's own reporting off for the run: :class:`Progress` prints one line per trial event
    instead of Tune's tables, and a failed trial's traceback stays in its error file."""
    logger = logging.getLogger("ray.tune")
    level, output = logger.level, os.environ.get("RAY_AIR_NEW_OUTPUT")
    logger.setLevel(logging.CRITICAL)
    os.environ["RAY_AIR_NEW_OUTPUT"] = "0"  # the legacy reporter, which verbose=0 silences
    try:
        yield
    finally:
        logger.setLevel(level)
        if output is None:
            os.environ.pop("RAY_AIR_NEW_OUTPUT", None)
        else:
            os.environ["RAY_AIR_NEW_OUTPUT"] = output


def run_sweep(
    sweep: Sweep,
    out: str | Path = "results/sweeps",
    *,
    resume: bool = False,
    callbacks: Sequence[Any] = (),
    stream: TextIO | None = None,
) -> SweepOutcome:
    """Run (or resume) ``sweep`` on the current Ray (see :func:`~linefollow_agents.ray_session.ray_session`).

    Writes ``<out>/<name>/``: ``sweep.json`` (the checked file), ``trials.csv`` and ``trials.json``
    (one row per trial), ``timing.json``, ``best/`` (the best trial's model and metadata) and
    Tune's own state in ``tune/``. The figure is drawn by the caller (``linefollow sweep``).
    """
    from .ray_session import cluster_cpus

    out_dir = (Path(out) / sweep.name).resolve()
    if sweep.cpus > cluster_cpus():
        raise SweepError(
            f"{sweep.source}: resources.cpus: {sweep.cpus:g} CPUs per trial, but the Ray cluster has {cluster_cpus():g}"
        )
    start = time.perf_counter()
    progress = Progress(sweep, stream, out_dir)
    run_config = tune.RunConfig(
        name=TUNE_DIR,
        storage_path=str(out_dir),
        verbose=0,
        failure_config=tune.FailureConfig(max_failures=0, fail_fast=False),
        callbacks=[progress, *callbacks],
    )
    if resume:
        check_resume(sweep, out_dir)
        tuner = tune.Tuner.restore(
            str(out_dir / TUNE_DIR),
            _trainable(sweep),
            resume_unfinished=True,
            resume_errored=False,
            restart_errored=False,
        )
    else:
        if out_dir.exists():  # a rerun replaces its own earlier results, never a folder that is not a sweep's
            if not (out_dir / "sweep.json").is_file():
                raise SweepError(f"{out_dir} exists and holds no sweep.json: not replacing it (choose another --out)")
            shutil.rmtree(out_dir)
        out_dir.mkdir(parents=True)
        write_json(out_dir / "sweep.json", sweep.to_dict(), default=str)
        search = BasicVariantGenerator(random_state=sweep.seed) if sweep.search == "random" else None
        tune_config = tune.TuneConfig(
            num_samples=sweep.samples if sweep.search == "random" else 1,
            search_alg=search,
            trial_dirname_creator=lambda t: f"trial_{t.trial_id}",
        )
        tuner = tune.Tuner(
            _trainable(sweep), param_space=param_space(sweep), tune_config=tune_config, run_config=run_config
        )
    with _quiet_tune():
        results = tuner.fit()
    rows, timing, checkpoints = _rows(sweep, results)
    outcome = SweepOutcome(sweep, rows, out_dir, best_row(sweep, rows), timing, time.perf_counter() - start)
    write_outputs(outcome, checkpoints)
    return outcome


def write_outputs(outcome: SweepOutcome, checkpoints: dict[int, Any]) -> None:
    """The rows as CSV and JSON, the timing, and the best trial's model with its metadata."""
    out_dir, sweep = outcome.out_dir, outcome.sweep
    columns = list(outcome.rows[0]) if outcome.rows else ["trial", *sweep.vary, "status", "error", *ALL_METRICS]
    with (out_dir / "trials.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(outcome.rows)
    write_json(
        out_dir / "trials.json", {"sweep": sweep.to_dict(), "rows": outcome.rows, "best": outcome.best}, default=str
    )
    write_json(out_dir / "timing.json", {"trials": outcome.timing, "sweep_wall_s": outcome.wall_s}, default=str)
    best_dir = out_dir / "best"
    if best_dir.exists():
        shutil.rmtree(best_dir)
    if outcome.best is not None and checkpoints.get(outcome.best["trial"]) is not None:
        checkpoints[outcome.best["trial"]].to_directory(str(best_dir))


def format_table(outcome: SweepOutcome) -> str:
    """The final table: one line per trial, its parameters and the reported metrics."""
    sweep = outcome.sweep
    keys = list(sweep.vary)
    columns = ["trial", *keys, *sweep.metrics, "status"]
    cells = [
        [
            _fmt(r.get(c)) if c != "status" else (r["status"] if not r["error"] else f"failed: {r['error'][:60]}")
            for c in columns
        ]
        for r in outcome.rows
    ]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    ok = [r for r in outcome.rows if r["status"] == "ok"]
    if len(ok) > 1:
        stats = []
        for m in sweep.metrics:
            values = [r[m] for r in ok if r.get(m) is not None]
            if values:
                mean = sum(values) / len(values)
                sd = math.sqrt(sum((v - mean) ** 2 for v in values) / max(1, len(values) - 1))
                stats.append(f"{m} {mean:.4g} ± {sd:.2g}")
        lines.append(f"mean ± sd over {len(ok)} finished trials: " + ", ".join(stats))
    if outcome.best is not None:
        lines.append(
            f"best ({sweep.mode} {sweep.best}): trial {outcome.best['trial']} "
            f"{_label(outcome.best, keys)} -> {outcome.out_dir / 'best'}"
        )
    return "\n".join(lines)


__all__ = [
    "Progress",
    "SweepOutcome",
    "best_row",
    "check_resume",
    "format_table",
    "param_space",
    "run_sweep",
    "run_trial",
    "trial_metrics",
]
