"""Travel data: a wrapper that logs every step's motion data to one file per episode.

The paper's virtual sensors "collect and process dynamic motion data"; :class:`TravelLog` keeps
that data: every step's info (pose, wheel speeds, PWM, reading, lateral and heading error,
progress, ...) goes to ``<directory>/<prefix>_<episode>.csv`` by default: a plain CSV, one header
row of column names then one row per step (the reset first), readable by any CSV reader. The
scenario, the seed, the action mode, the time step and the robot's parameters go beside it, in
``<prefix>_<episode>.json`` (a sidecar JSON). ``file_format="parquet"`` (needs pyarrow) writes
Parquet instead, with the same columns and that metadata in the schema's metadata;
``"auto"`` picks Parquet when pyarrow is installed. :func:`read_travel_log` reads either back
with numbers as numbers.

Columns: ``t`` (s), the action (``action``, the discrete index; PWM: ``action_left`` and
``action_right``, the duties; steer: ``steer``; empty in the reset row), ``reward``, then the step info's keys
(``x, y, theta, ...``; ``reading`` an integer 0..255, ``line_lost`` a boolean).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from .infos import INFO_KEYS
from .jsonio import dumps, write_json

FORMATS = ("csv", "parquet", "auto")
PWM_ACTION_COLUMNS = ("action_left", "action_right")
INT_COLUMNS = frozenset({"action", "reading"})
BOOL_COLUMNS = frozenset({"line_lost"})
#: Key of the metadata JSON in a Parquet file's schema metadata.
METADATA_KEY = "linefollow_env"


class EpisodeEndInfo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds ``is_success`` and ``episode_metrics`` when a wrapper below truncated the episode.

    The env adds both itself when it ends an episode; gymnasium's ``TimeLimit`` (what
    ``gym.make(..., max_episode_steps=N)`` applies) truncates outside the env, which never knows
    the episode ended: ``gym.make`` gives the env a spec without the limit, by design. Wrap this
    outside the ``TimeLimit``: ``EpisodeEndInfo(gym.make("LineFollow-v0", max_episode_steps=N))``.
    (It cannot be registered in the ids' ``additional_wrappers``: ``gym.make_vec`` then refuses
    ``vectorization_mode="vector_entry_point"``.)
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        _check_linefollow(env, "EpisodeEndInfo")

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        if (terminated or truncated) and "episode_metrics" not in info:
            info = {**info, **self.env.unwrapped.episode_end_info()}
        return observation, reward, terminated, truncated, info


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


class TravelLog(gym.Wrapper):
    """Record each episode's per-step infos (plus time, action and reward) to a file.

    ``env`` must be (or wrap) a :class:`~linefollow_env.env.LineFollowEnv`. Files are written
    when an episode ends or the wrapper is closed; :attr:`paths` lists them (the data files; a
    CSV's metadata is the ``.json`` of the same name). ``file_format``: ``"csv"`` (default),
    ``"parquet"`` (pyarrow) or ``"auto"`` (Parquet when pyarrow is installed, else CSV).
    """

    def __init__(self, env: gym.Env, directory: str | Path, prefix: str = "episode", file_format: str = "csv") -> None:
        super().__init__(env)
        _check_linefollow(env, "TravelLog")
        if file_format not in FORMATS:
            raise ValueError(f"file_format={file_format!r} is invalid: expected one of {list(FORMATS)}")
        if file_format == "parquet" and not _has_pyarrow():
            raise gym.error.DependencyNotInstalled('file_format="parquet" needs pyarrow: pip install pyarrow')
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise ValueError(f"directory={str(directory)!r} is a file: expected a folder for the travel logs")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.prefix = prefix
        self.file_format = ("parquet" if _has_pyarrow() else "csv") if file_format == "auto" else file_format
        self.paths: list[Path] = []
        self._rows: list[dict[str, Any]] = []
        self._seed: int | None = None
        self._episode = 0

    @property
    def action_columns(self) -> tuple[str, ...]:
        mode = self.env.unwrapped.action_mode
        return PWM_ACTION_COLUMNS if mode == "pwm" else ("steer",) if mode == "steer" else ("action",)

    @property
    def columns(self) -> tuple[str, ...]:
        return ("t", *self.action_columns, "reward", *INFO_KEYS)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._flush()
        self._seed = seed
        observation, info = self.env.reset(seed=seed, options=options)
        self._rows = [self._row(info, None, 0.0)]
        return observation, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._rows.append(self._row(info, action, reward))
        if terminated or truncated:
            self._flush()
        return observation, reward, terminated, truncated, info

    def close(self) -> None:
        self._flush()
        super().close()

    def _row(self, info: dict[str, Any], action: Any, reward: float) -> dict[str, Any]:
        step = len(self._rows)
        env = self.env.unwrapped
        names = self.action_columns
        values = [None] * len(names) if action is None else np.atleast_1d(np.asarray(action)).tolist()
        return {
            "t": step * env.sim.dt_s,
            **dict(zip(names, values, strict=True)),
            "reward": float(reward),
            **{key: info[key] for key in INFO_KEYS},
        }

    def metadata_record(self) -> dict[str, Any]:
        env = self.env.unwrapped
        return {
            "scenario": env.scenario.source,
            "route": env.scenario.name,
            "seed": self._seed,
            "action_mode": env.action_mode,
            "dt_s": env.sim.dt_s,
            "columns": list(self.columns),
            "robot": env.robot.to_dict(),
        }

    def _flush(self) -> None:
        if len(self._rows) < 2:  # nothing but the reset row: no episode to keep
            self._rows = []
            return
        path = self.directory / f"{self.prefix}_{self._episode:04d}.{self.file_format}"
        meta = self.metadata_record()
        if self.file_format == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pylist(self._rows)
            table = table.replace_schema_metadata({METADATA_KEY: dumps(meta)})
            pq.write_table(table, path)
        else:
            with path.open("w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=list(self.columns))
                writer.writeheader()
                writer.writerows(self._rows)
            write_json(metadata_path(path), meta)
        self.paths.append(path)
        self._episode += 1
        self._rows = []


def metadata_path(path: str | Path) -> Path:
    """The sidecar JSON of a CSV travel log: the same name with ``.json``."""
    return Path(path).with_suffix(".json")


def _cell(column: str, text: str) -> Any:
    """A CSV cell as its value: empty -> None, ``line_lost`` -> bool, ``reading`` / ``action`` -> int, else float."""
    if text == "":
        return None
    if column in BOOL_COLUMNS:
        if text not in ("True", "False"):
            raise ValueError(f"column {column!r}: {text!r} is not True or False")
        return text == "True"
    return int(text) if column in INT_COLUMNS else float(text)


def read_travel_log(path: str | Path) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """(metadata, columns) of a :class:`TravelLog` file, CSV (with its sidecar JSON) or Parquet.

    Values come back typed as written: floats, ``reading`` and a discrete ``action`` as int,
    ``line_lost`` as bool, the reset row's missing action as None."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[METADATA_KEY.encode()])
        return meta, table.to_pydict()
    meta = json.loads(metadata_path(path).read_text())
    with path.open(newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, [])
        rows = list(reader)
    return meta, {name: [_cell(name, row[k]) for row in rows] for k, name in enumerate(header)}


def _check_linefollow(env: gym.Env, wrapper: str) -> None:
    """The wrappers read the line-follow env's own state: another env is named when wrapped."""
    from .env import LineFollowEnv

    if not isinstance(env.unwrapped, LineFollowEnv):
        raise TypeError(f"{wrapper} wraps a LineFollowEnv (gym.make('LineFollow-v0', ...)), got {env.unwrapped!r}")
