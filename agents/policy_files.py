"""Policy files: what a learned policy's model ``.zip`` and metadata ``.json`` must be before
anything is loaded, and which model files may be unpickled at all.

**Security** (``docs/security.md``). An SB3 model file is a zip whose ``data`` entry holds
cloudpickled Python objects (the policy class, spaces, schedules): loading one runs whatever
code its pickles name. So :func:`check_trust` passes silently only this package's shipped
policies (inside its ``policies`` folder, SHA-256 equal to the one in the shipped metadata);
any other model file needs ``trust=True`` (``linefollow evaluate --trust``), and a shipped file
whose hash differs is refused even then. A recorded hash beside a file of unknown origin proves
nothing (whoever wrote the file wrote its metadata), so it is never taken as trust.

Bad files raise :class:`PolicyFileError` (a ``ValueError``) naming the file, the value and what
is valid: metadata that is no JSON or fails :func:`check_metadata`, an archive that fails
:func:`check_archive` (no SB3 zip, or another algorithm's model), a model whose spaces are not
its metadata's (:func:`check_spaces`). Only the JSON is read: nothing is unpickled here.
"""

from __future__ import annotations

import hashlib
import json
import re
import zipfile
from dataclasses import fields
from pathlib import Path
from typing import Any

from linefollow_env.action_modes import ACTION_MODES, CONTINUOUS_WIDTHS
from linefollow_env.parameters import shown

from .observations import ObservationConfig
from .train_config import ALGO_ACTION_MODES, ALGOS, POLICIES_DIR


def sha256_of(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class UntrustedModelError(RuntimeError):
    """A model file failed the trust check (not a shipped policy and not trusted, or its SHA-256
    differs from the recorded one). ``needs_trust``: whether trusting the file (``trust=True``,
    ``--trust``) would have loaded it (False for a hash that differs: nothing loads such a file)."""

    def __init__(self, message: str, needs_trust: bool = False) -> None:
        super().__init__(message)
        self.needs_trust = needs_trust

    def __reduce__(self) -> tuple[Any, ...]:  # pickled (Ray) with its needs_trust
        return (type(self), (str(self), self.needs_trust))


class PolicyFileError(ValueError):
    """A model file or its metadata JSON is not what a learned policy needs (not JSON, a key missing,
    a value not allowed, not an SB3 archive, not the algorithm its metadata names); the message
    names the file, the value and what is valid."""


#: The keys a policy's metadata JSON must have (what the policy sees and how it acts).
REQUIRED_METADATA = ("algo", "action_mode", "observation")
#: The entries of an SB3 model archive loading needs: the (JSON) class parameters and the weights.
ARCHIVE_ENTRIES = ("data", "policy.pth")
#: The largest ``data`` entry read to check an archive (SB3's are some 10 KB).
MAX_DATA_BYTES = 16 * 2**20
_SHA256 = re.compile(r"[0-9a-fA-F]{64}")


def _json_kind(value: Any) -> str:
    kinds = (
        (bool, "true/false"),
        (dict, "an object"),
        (list, "an array"),
        (str, "a string"),
        ((int, float), "a number"),
    )
    return next((kind for types, kind in kinds if isinstance(value, types)), "null")


def one_line(text: str, limit: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def metadata_of(path: Path) -> dict[str, Any] | None:
    """The checked metadata JSON beside the model ``path`` (:func:`check_metadata`), None if there is none."""
    meta = path.with_suffix(".json")
    if not meta.is_file():
        return None
    try:
        data = json.loads(meta.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise PolicyFileError(f"{meta}: not a policy metadata file: not UTF-8 text (expected a JSON object)") from None
    except (json.JSONDecodeError, RecursionError) as exc:
        why = f"not valid JSON ({exc})" if isinstance(exc, json.JSONDecodeError) else "JSON nested too deeply"
        raise PolicyFileError(f"{meta}: not a policy metadata file: {why}") from None
    return check_metadata(data, meta)


def check_metadata(metadata: Any, where: str | Path) -> dict[str, Any]:
    """``metadata`` (a model's parsed metadata JSON, from the file ``where``) if it is one a learned
    policy can be built from, else :class:`PolicyFileError` naming the file, the key, its value and
    what is valid: the keys of :data:`REQUIRED_METADATA`, ``algo`` one of ``ALGOS``, ``action_mode``
    one of that algorithm's (``ALGO_ACTION_MODES``), ``observation`` the options of
    :class:`ObservationConfig`; the optional ``name``, ``action_repeat``, ``sha256``, ``training``
    and ``checkpoint_of`` of their types. Nothing is loaded: this reads the JSON alone."""

    def bad(what: str) -> PolicyFileError:
        return PolicyFileError(f"{where}: {what}")

    if not isinstance(metadata, dict):
        raise bad(f"not a policy metadata file: expected a JSON object, got {_json_kind(metadata)}")
    for key in REQUIRED_METADATA:
        if key not in metadata:
            raise bad(f"not a policy metadata file: {key!r} missing (expected the keys {list(REQUIRED_METADATA)})")
    algo = metadata["algo"]
    if not isinstance(algo, str) or algo not in ALGOS:
        raise bad(f"algo {shown(algo)} is not one of {list(ALGOS)}")
    mode = metadata["action_mode"]
    if not isinstance(mode, str) or mode not in ACTION_MODES:
        raise bad(f"action_mode {shown(mode)} is not one of {list(ACTION_MODES)}")
    if mode not in ALGO_ACTION_MODES[algo]:
        raise bad(f"action_mode {mode!r} is not one of algo {algo!r}'s: {list(ALGO_ACTION_MODES[algo])}")
    observation = metadata["observation"]
    if not isinstance(observation, dict):
        raise bad(f"observation {shown(observation)} is invalid: expected an object of observation options")
    options = {f.name: f for f in fields(ObservationConfig)}
    for key, value in observation.items():
        if key in options and options[key].type == "bool" and not isinstance(value, bool):
            raise bad(f"observation.{key}={shown(value)} is invalid: expected true or false")
    try:
        ObservationConfig.from_dict({k: v for k, v in observation.items() if k in options})
    except (ValueError, TypeError) as exc:
        raise bad(one_line(str(exc))) from None
    name = metadata.get("name")
    if name is not None and (not isinstance(name, str) or Path(name).name != name or name in ("", ".", "..")):
        raise bad(f"name {shown(name)} is invalid: expected a file name without a folder (the policy's name)")
    repeat = metadata.get("action_repeat", 1)
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise bad(f"action_repeat {shown(repeat)} is invalid: expected an integer >= 1")
    recorded = metadata.get("sha256")
    if recorded is not None and (not isinstance(recorded, str) or not _SHA256.fullmatch(recorded)):
        raise bad(f"sha256 {shown(recorded)} is invalid: expected the model file's SHA-256 (64 hex digits)")
    training = metadata.get("training", {})
    if not isinstance(training, dict):
        raise bad(f"training {shown(training)} is invalid: expected an object (the training run's record)")
    steps = training.get("timesteps", 0)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise bad(f"training.timesteps {shown(steps)} is invalid: expected an integer >= 0")
    of = metadata.get("checkpoint_of")
    if of is not None and not isinstance(of, str):
        raise bad(f"checkpoint_of {shown(of)} is invalid: expected the training run's name (a string)")
    return metadata


def algorithms() -> dict[str, Any]:
    """``ALGOS`` -> their SB3 classes."""
    from stable_baselines3 import DQN, PPO

    return {"ppo": PPO, "dqn": DQN}


def check_archive(path: Path, algo: str) -> None:
    """:class:`PolicyFileError` unless ``path`` is an SB3 model archive (a zip with the entries of
    :data:`ARCHIVE_ENTRIES`, its ``data`` SB3's JSON) whose policy class is not another algorithm's
    than ``algo`` (the one its metadata names). Reads the archive's JSON only: nothing is unpickled."""

    def bad(what: str) -> PolicyFileError:
        return PolicyFileError(
            f"{path} is not an SB3 model archive: {what} (expected a model .zip saved by linefollow train)"
        )

    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            missing = [entry for entry in ARCHIVE_ENTRIES if entry not in names]
            if missing:
                raise bad(f"no {missing[0]!r} entry in the zip")
            if archive.getinfo("data").file_size > MAX_DATA_BYTES:
                raise bad(f"its 'data' entry is larger than {MAX_DATA_BYTES // 2**20} MB")
            raw = archive.read("data")
    except zipfile.BadZipFile:
        raise bad("not a zip file, or a damaged one") from None
    except (zipfile.LargeZipFile, EOFError, NotImplementedError) as exc:
        raise bad(f"an unreadable zip file: {one_line(str(exc), 100)}") from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        raise bad("its 'data' entry is not SB3's JSON") from None
    if not isinstance(data, dict) or not isinstance(data.get("policy_class"), dict):
        raise bad("its 'data' entry records no policy_class")
    module = data["policy_class"].get("__module__")
    holds = [
        name
        for name, cls in algorithms().items()
        if module in {policy.__module__ for policy in cls.policy_aliases.values()}
    ]
    if holds and algo not in holds:
        raise PolicyFileError(
            f"the model in {path} is not a {algo.upper()} model (its metadata says algo {algo!r}): its policy "
            f"({module}) is a {holds[0].upper()} one; expected the metadata written with this model"
        )


def check_spaces(policy: Any) -> None:
    """:class:`PolicyFileError` unless the loaded model's observation and action spaces (of a
    :class:`~linefollow_agents.evaluate.LearnedPolicy`) are those its metadata's observation options
    and action mode give (else its actions would mean other things)."""
    from gymnasium import spaces

    model, path = policy.model, policy.path
    size = policy.config.size(policy.action_mode)
    shape = getattr(model.observation_space, "shape", None)
    if shape != (size,):
        raise PolicyFileError(
            f"the model in {path} sees features of shape {shape}, but its metadata's observation options give "
            f"({size},): expected the metadata written with this model"
        )
    levels = ACTION_MODES[policy.action_mode]
    space = model.action_space
    if levels:
        fits = isinstance(space, spaces.Discrete) and int(space.n) == 2 * levels + 1
        expected = f"Discrete({2 * levels + 1})"
    else:
        width = CONTINUOUS_WIDTHS[policy.action_mode]
        fits = isinstance(space, spaces.Box) and space.shape == (width,)
        expected = f"a Box of shape ({width},)"
    if not fits:
        raise PolicyFileError(
            f"the model in {path} acts in {space}, but its metadata's action_mode {policy.action_mode!r} needs "
            f"{expected}: expected the metadata written with this model"
        )


def is_shipped(path: str | Path) -> bool:
    """Whether ``path`` lies inside this package's ``policies`` folder (symlinks resolved)."""
    return POLICIES_DIR.resolve() in Path(path).resolve().parents


def check_trust(path: Path, metadata: dict[str, Any], shipped_only: bool = False, trust: bool = False) -> None:
    """:class:`UntrustedModelError` unless the model file ``path`` (with its checked ``metadata``)
    may be unpickled: shipped (inside the ``policies`` folder) or ``trust`` given (and not
    ``shipped_only``), and its SHA-256 equal to a recorded one (a shipped file must record one)."""
    shipped = is_shipped(path)
    if not shipped and (shipped_only or not trust):
        why = (
            "only shipped policies are allowed here"
            if shipped_only
            else ("pass --trust (in Python: trust=True) only if you trust its source")
        )
        raise UntrustedModelError(
            f"{path} is not a shipped policy (not in {POLICIES_DIR}): model files are pickles, "
            f"loading one runs code it names; refusing to unpickle it ({why})",
            needs_trust=not shipped_only,
        )
    recorded = metadata.get("sha256")
    if recorded is None and shipped:
        raise UntrustedModelError(f"{path}: no SHA-256 recorded in its metadata: refusing to unpickle it")
    if recorded is not None and sha256_of(path) != recorded:
        raise UntrustedModelError(
            f"{path}: SHA-256 differs from the one recorded in its metadata (tampered or damaged): refusing to load it"
        )


__all__ = [
    "PolicyFileError",
    "UntrustedModelError",
    "algorithms",
    "check_archive",
    "check_metadata",
    "check_spaces",
    "check_trust",
    "is_shipped",
    "metadata_of",
    "one_line",
    "sha256_of",
]
