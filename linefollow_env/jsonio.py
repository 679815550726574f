"""Strict JSON (RFC 8259) for everything the project writes: no ``NaN`` or ``Infinity``.

Python's ``json`` writes ``NaN``/``Infinity`` by default, which strict parsers (JavaScript's
``JSON.parse``, ``jq``, Go, Rust's serde) reject. Every JSON the project prints or writes goes
through :func:`dumps` / :func:`write_json`: a non-finite float becomes ``null`` (a metric with no
value, e.g. a mean over zero completed runs), numpy scalars and arrays become numbers and lists,
paths and other objects with no JSON form become strings only where ``default=str`` is asked for.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np


def to_jsonable(value: Any, default: Callable[[Any], Any] | None = None) -> Any:
    """``value`` with non-finite floats as None and numpy / tuple / path values as plain JSON types."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v, default) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, default) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), default)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, PurePath):
        return str(value)
    if default is not None:
        return to_jsonable(default(value))
    raise TypeError(f"{type(value).__name__} {value!r} has no JSON form")


def dumps(value: Any, *, indent: int | None = None, default: Callable[[Any], Any] | None = None) -> str:
    """Strict JSON text of ``value`` (``allow_nan=False`` holds it: a non-finite number cannot slip through)."""
    return json.dumps(to_jsonable(value, default), indent=indent, allow_nan=False)


def write_json(
    path: str | Path, value: Any, *, indent: int | None = 2, default: Callable[[Any], Any] | None = None
) -> Path:
    """Write ``value`` as strict JSON (with a final newline) to ``path`` and return the path."""
    path = Path(path)
    path.write_text(dumps(value, indent=indent, default=default) + "\n")
    return path


def loads_strict(text: str) -> Any:
    """Parse JSON as RFC 8259 does: ``NaN``, ``Infinity`` and ``-Infinity`` are errors."""

    def refuse(constant: str) -> Any:
        raise ValueError(f"not strict JSON: {constant} is not a JSON number")

    return json.loads(text, parse_constant=refuse)
