"""Travel data: a wrapper that logs every step's motion data to one file per episode.

The paper's virtual sensors "collect and process dynamic motion data"; :class:`TravelLog` keeps
that data: every step's info (pose, wheel speeds, PWM, reading, lateral and heading error,
progress, ...) goes to ``<directory>/<prefix>_<episode>.csv`` — or ``.parquet`` when pyarrow is
installed and ``file_format`` is ``"auto"`` or ``"parquet"`` — with the scenario, the seed and
the robot's parameters in the CSV's ``#`` header lines or the Parquet schema's metadata.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import gymnasium as gym

from .infos import INFO_KEYS

FORMATS = ("auto", "csv", "parquet")


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


class TravelLog(gym.Wrapper):
    """Record each episode's per-step infos (plus time, action and reward) to a file.

    ``env`` must be (or wrap) a :class:`~linefollow_env.env.LineFollowEnv`. Files are written
    when an episode ends or the wrapper is closed; :attr:`paths` lists them.
    """

    def __init__(self, env: gym.Env, directory: str | Path, prefix: str = "episode", file_format: str = "auto") -> None:
        super().__init__(env)
        if file_format not in FORMATS:
            raise ValueError(f"file_format={file_format!r} is invalid: expected one of {list(FORMATS)}")
        if file_format == "parquet" and not _has_pyarrow():
            raise gym.error.DependencyNotInstalled('file_format="parquet" needs pyarrow: pip install pyarrow')
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.prefix = prefix
        self.file_format = ("parquet" if _has_pyarrow() else "csv") if file_format == "auto" else file_format
        self.paths: list[Path] = []
        self._rows: list[dict[str, Any]] = []
        self._seed: int | None = None
        self._episode = 0

    @property
    def columns(self) -> tuple[str, ...]:
        return ("t", "action", "reward", *INFO_KEYS)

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
        action_text = "" if action is None else json.dumps(getattr(action, "tolist", lambda: action)())
        return {"t": step * env.sim.dt_s, "action": action_text, "reward": float(reward),
                **{key: info[key] for key in INFO_KEYS}}

    def metadata_record(self) -> dict[str, Any]:
        env = self.env.unwrapped
        return {
            "scenario": env.scenario.source,
            "route": env.scenario.name,
            "seed": self._seed,
            "action_mode": env.action_mode,
            "dt_s": env.sim.dt_s,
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
            table = table.replace_schema_metadata({"linefollow_env": json.dumps(meta)})
            pq.write_table(table, path)
        else:
            with path.open("w", newline="") as handle:
                for key, value in meta.items():
                    handle.write(f"# {key}: {json.dumps(value)}\n")
                writer = csv.DictWriter(handle, fieldnames=list(self.columns))
                writer.writeheader()
                writer.writerows(self._rows)
        self.paths.append(path)
        self._episode += 1
        self._rows = []


def read_travel_log(path: str | Path) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """(metadata, columns) of a :class:`TravelLog` file, CSV or Parquet."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[b"linefollow_env"])
        return meta, table.to_pydict()
    meta: dict[str, Any] = {}
    with path.open() as handle:
        lines = handle.readlines()
    body = []
    for line in lines:
        if line.startswith("# "):
            key, _, value = line[2:].partition(": ")
            meta[key] = json.loads(value)
        else:
            body.append(line)
    rows = list(csv.DictReader(body))
    return meta, {key: [row[key] for row in rows] for key in rows[0]} if rows else {}
