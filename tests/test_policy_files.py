"""Bad policy files (a model .zip and its metadata JSON beside it) give one clear error naming the file.

Each case copies a shipped model into ``tmp_path`` and writes bad metadata beside it (or a bad
archive under good metadata). At the Python level :func:`load_policy` raises
:class:`PolicyFileError` (a ``ValueError``) naming the file and the value, before SB3 loads (so
before anything is unpickled) wherever the JSON alone shows the problem; at the command line
``evaluate``, ``export`` and ``learning-curve`` print one line and exit 2, no traceback.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents.evaluate import PolicyFileError, UntrustedModelError, load_policy
from linefollow_agents.train import POLICIES_DIR
from linefollow_experiments import cli
from linefollow_experiments.cli import main as cli_main

DQN_MODEL = "dqn_manoeuvre5"
PPO_MODEL = "ppo_pwm"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def shipped_metadata(name: str = DQN_MODEL) -> dict[str, Any]:
    return json.loads((POLICIES_DIR / f"{name}.json").read_text())


def make_model(
    folder: Path,
    metadata: Any = None,
    *,
    name: str = "model",
    source: str = DQN_MODEL,
    content: bytes | None = None,
    text: str | bytes | None = None,
) -> Path:
    """``folder/<name>.zip`` (a copy of the shipped ``source``, or ``content``) with metadata beside it:
    ``metadata`` as JSON, or ``text`` verbatim (default: the shipped metadata without its hash)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.zip"
    path.write_bytes((POLICIES_DIR / f"{source}.zip").read_bytes() if content is None else content)
    meta = path.with_suffix(".json")
    if text is not None:
        (meta.write_bytes if isinstance(text, bytes) else meta.write_text)(text)  # type: ignore[operator]
    else:
        if metadata is None:
            metadata = shipped_metadata(source)
            metadata.pop("sha256")
        meta.write_text(json.dumps(metadata))
    return path


def changed(**changes: Any) -> dict[str, Any]:
    """The shipped DQN metadata (no hash) with top-level ``changes`` (None deletes a key)."""
    metadata = shipped_metadata()
    metadata.pop("sha256")
    for key, value in changes.items():
        if value is None:
            metadata.pop(key, None)
        else:
            metadata[key] = value
    return metadata


def observation(**changes: Any) -> dict[str, Any]:
    return {**shipped_metadata()["observation"], **changes}


@pytest.fixture
def no_loading(monkeypatch):
    """SB3's loaders made to fail the test: the checks must refuse a file before it is loaded."""
    from stable_baselines3 import DQN, PPO

    def refuse(*args, **kwargs):
        raise AssertionError("the model was loaded (unpickled) although its files are bad")

    for algo in (DQN, PPO):
        monkeypatch.setattr(algo, "load", refuse)


def one_line_error(argv: list[str], capsys) -> str:
    """Run the CLI in-process; assert exit 2 with one line on stderr and no traceback; return that line."""
    code = cli_main(argv)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == cli.USAGE_EXIT, (argv, code, captured.err)
    assert "Traceback" not in captured.err + captured.out, captured.err
    assert len(lines) == 1, captured.err
    return lines[0]


# ------------------------------------------------------------------ metadata: checked before loading
#: (id, metadata JSON (or its text), a regex of the error after the file's name)
BAD_METADATA: list[tuple[str, Any, str]] = [
    ("empty", {}, r"not a policy metadata file: 'algo' missing"),
    ("list", [1, 2], r"not a policy metadata file: expected a JSON object, got an array"),
    ("algo", changed(algo="foo"), r"algo 'foo' is not one of \['ppo', 'dqn'\]"),
    ("algo-type", changed(algo=3), r"algo 3 is not one of \['ppo', 'dqn'\]"),
    ("action-mode", changed(action_mode="bogus"), r"action_mode 'bogus' is not one of \[.*'manoeuvre5'.*'pwm'"),
    ("dqn-pwm", changed(action_mode="pwm"), r"action_mode 'pwm' is not one of algo 'dqn''s: \['manoeuvre5'"),
    ("no-observation", changed(observation=None), r"'observation' missing"),
    ("observation-list", changed(observation=[1]), r"observation \[1\] is invalid: expected an object"),
    ("stack", changed(observation=observation(stack=0)), r"observation\.stack=0 is invalid: expected an integer"),
    ("bool-option", changed(observation=observation(previous="yes")), r"observation\.previous='yes' is invalid"),
    ("action-repeat", changed(action_repeat=0), r"action_repeat 0 is invalid: expected an integer >= 1"),
    ("name", changed(name="../../elsewhere"), r"name '\.\./\.\./elsewhere' is invalid: expected a file name"),
    ("training", changed(training=[1]), r"training \[1\] is invalid: expected an object"),
    ("sha256", changed(sha256=123), r"sha256 123 is invalid: expected the model file's SHA-256"),
    ("not-json", "garbage{", r"not a policy metadata file: not valid JSON \(Expecting value"),
    ("not-utf8", b"\xff\xfe{", r"not a policy metadata file: not UTF-8 text"),
]


def _write_bad(tmp_path: Path, metadata: Any, name: str = "model") -> Path:
    if isinstance(metadata, (str, bytes)):
        return make_model(tmp_path, name=name, text=metadata)
    return make_model(tmp_path, metadata, name=name)


@pytest.mark.parametrize(("metadata", "expected"), [c[1:] for c in BAD_METADATA], ids=[c[0] for c in BAD_METADATA])
def test_bad_metadata_is_refused_naming_the_file_before_loading(tmp_path, no_loading, metadata, expected):
    model = _write_bad(tmp_path, metadata)
    meta = model.with_suffix(".json")
    with pytest.raises(PolicyFileError, match=expected) as caught:
        load_policy(model, trust=True)
    assert isinstance(caught.value, ValueError)
    assert str(caught.value).startswith(f"{meta}: ") and "\n" not in str(caught.value)


@pytest.mark.parametrize("command", ["evaluate", "export", "learning-curve"])
@pytest.mark.parametrize(("metadata", "expected"), [c[1:] for c in BAD_METADATA], ids=[c[0] for c in BAD_METADATA])
def test_the_commands_answer_bad_metadata_in_one_line(tmp_path, capsys, no_loading, command, metadata, expected):
    if command == "learning-curve":
        model = _write_bad(tmp_path / "run", metadata, name="model_100_steps")
        argv = [command, str(tmp_path / "run"), "--trust", "--out", str(tmp_path / "curve.png")]
    else:
        model = _write_bad(tmp_path, metadata)
        argv = (
            [command, "--policy", str(model), "--trust", "--route", "route1"]
            if command == "evaluate"
            else [command, str(model), "--trust", "--out", str(tmp_path / "out"), "--no-heldout"]
        )
    line = one_line_error(argv, capsys)
    assert line.startswith(f"linefollow {command}: {model.with_suffix('.json')}: "), line
    assert re.search(expected, line), line


# ------------------------------------------------------------------ archives: not SB3, another algorithm's
def _zip(entries: dict[str, bytes]) -> bytes:
    import io

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    return buffer.getvalue()


def _shipped_entries(name: str = DQN_MODEL) -> dict[str, bytes]:
    with zipfile.ZipFile(POLICIES_DIR / f"{name}.zip") as archive:
        return {item: archive.read(item) for item in archive.namelist()}


def _with_hash(path: Path) -> Path:
    """Record the file's own SHA-256 in its metadata (a trusted file of unknown origin may carry one)."""
    meta = path.with_suffix(".json")
    metadata = json.loads(meta.read_text())
    metadata["sha256"] = _sha256(path)
    meta.write_text(json.dumps(metadata))
    return path


BAD_ARCHIVES: list[tuple[str, Any, str]] = [
    ("text", lambda: b"this is text", r"is not an SB3 model archive: not a zip file"),
    ("junk-zip", lambda: _zip({"data": b"xx"}), r"is not an SB3 model archive: no 'policy.pth' entry"),
    (
        "junk-data",
        lambda: _zip({**_shipped_entries(), "data": b"xx"}),
        r"is not an SB3 model archive: its 'data' entry is not SB3's JSON",
    ),
    (
        "no-policy-class",
        lambda: _zip({**_shipped_entries(), "data": b'{"gamma": 0.99}'}),
        r"is not an SB3 model archive: its 'data' entry records no policy_class",
    ),
]


@pytest.mark.parametrize(("content", "expected"), [c[1:] for c in BAD_ARCHIVES], ids=[c[0] for c in BAD_ARCHIVES])
def test_a_file_that_is_no_sb3_archive_is_named_as_such(tmp_path, capsys, no_loading, content, expected):
    model = _with_hash(make_model(tmp_path, content=content()))
    with pytest.raises(PolicyFileError, match=expected) as caught:
        load_policy(model, trust=True)
    assert str(caught.value).startswith(f"{model} is not an SB3 model archive")
    line = one_line_error(["evaluate", "--policy", str(model), "--trust", "--route", "route2"], capsys)
    assert str(model) in line and "not an SB3 model archive" in line
    line = one_line_error(["export", str(model), "--trust", "--out", str(tmp_path / "out")], capsys)
    assert str(model) in line and "not an SB3 model archive" in line


@pytest.mark.parametrize(
    ("source", "algo", "held"),
    [(DQN_MODEL, "ppo", "DQN"), (PPO_MODEL, "dqn", "PPO")],
    ids=["dqn-zip-as-ppo", "ppo-zip-as-dqn"],
)
def test_a_model_of_another_algorithm_is_refused_before_loading(tmp_path, capsys, no_loading, source, algo, held):
    metadata = shipped_metadata(source)
    metadata.pop("sha256")
    metadata.update(algo=algo, action_mode="manoeuvre5")  # allowed for both algorithms
    model = make_model(tmp_path, metadata, source=source)
    expected = rf"the model in {model} is not a {algo.upper()} model \(its metadata says algo '{algo}'\).* {held} one"
    with pytest.raises(PolicyFileError, match=expected):
        load_policy(model, trust=True)
    line = one_line_error(["evaluate", "--policy", str(model), "--trust", "--route", "route2"], capsys)
    assert f"is not a {algo.upper()} model" in line and str(model) in line
    line = one_line_error(["export", str(model), "--trust"], capsys)
    assert f"is not a {algo.upper()} model" in line and str(model) in line


def test_a_model_whose_spaces_are_not_its_metadatas_is_refused(tmp_path, capsys):
    """The DQN sees 27 features (reading, last different reading, last command): metadata saying it
    sees the reading alone (8) would feed it vectors of the wrong size."""
    reading_only = {"stack": 1, "previous": False, "last_action": False}
    model = make_model(tmp_path, changed(observation=observation(**reading_only)))
    with pytest.raises(PolicyFileError, match=rf"the model in {model} sees features of shape \(27,\).*\(8,\)"):
        load_policy(model, trust=True)
    line = one_line_error(["evaluate", "--policy", str(model), "--trust", "--route", "route2"], capsys)
    assert str(model) in line and "shape (27,)" in line
    # The checks refuse nothing this package writes: every shipped policy, and a trusted copy of one.
    for zipped in sorted(POLICIES_DIR.glob("*.zip")):
        assert load_policy(zipped, shipped_only=True).name == zipped.stem
    copy = load_policy(make_model(tmp_path / "copy"), trust=True)
    assert copy.name == DQN_MODEL and copy.path == (tmp_path / "copy" / "model.zip").resolve()


def test_a_trusted_archive_sb3_cannot_load_is_named(tmp_path, capsys):
    model = _with_hash(make_model(tmp_path, content=_zip({**_shipped_entries(), "policy.pth": b"not torch"})))
    with pytest.raises(PolicyFileError, match=rf"{model}: cannot load it as the DQN model its metadata says \("):
        load_policy(model, trust=True)
    line = one_line_error(["evaluate", "--policy", str(model), "--trust", "--route", "route2"], capsys)
    assert str(model) in line and "cannot load it" in line


# ------------------------------------------------------------------ the trust check at the command line
def test_export_refuses_an_untrusted_or_tampered_file_in_one_line(tmp_path, capsys, no_loading):
    model = make_model(tmp_path)
    line = one_line_error(["export", str(model), "--out", str(tmp_path / "ex"), "--no-heldout"], capsys)
    assert line.startswith("linefollow export: ") and str(model) in line and "--trust" in line
    fake = make_model(tmp_path, shipped_metadata(), name="fake", content=b"hello")  # the real model's hash
    line = one_line_error(["export", str(fake), "--trust", "--out", str(tmp_path / "ex")], capsys)
    assert str(fake) in line and "SHA-256 differs" in line


def test_export_refusal_has_no_traceback_from_the_real_command(tmp_path):
    model = make_model(tmp_path)
    script = Path(sys.executable).parent / "linefollow"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "linefollow_experiments.cli"]
    done = subprocess.run(
        [*command, "export", str(model), "--out", str(tmp_path / "ex"), "--no-heldout"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert done.returncode == cli.USAGE_EXIT, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert str(model) in done.stderr and "--trust" in done.stderr


def test_the_trust_hint_is_given_only_where_trust_would_help(tmp_path, capsys):
    fake = make_model(tmp_path, shipped_metadata(), name="fake", content=b"hello")  # the real model's hash
    with pytest.raises(UntrustedModelError, match="SHA-256 differs") as caught:
        load_policy(fake, trust=True)
    assert caught.value.needs_trust is False
    with pytest.raises(UntrustedModelError, match="not a shipped policy") as caught:
        load_policy(fake)
    assert caught.value.needs_trust is True
    with pytest.raises(UntrustedModelError) as caught:
        load_policy(fake, shipped_only=True, trust=True)
    assert caught.value.needs_trust is False

    run = tmp_path / "run"
    make_model(run, name="model_100_steps")
    out = str(tmp_path / "curve.png")
    line = one_line_error(["learning-curve", str(run), "--trust", "--final", str(fake), "--out", out], capsys)
    assert "SHA-256 differs" in line and str(fake) in line and "give --trust" not in line
    line = one_line_error(["learning-curve", str(run), "--final", str(fake), "--out", out], capsys)
    assert "not a shipped policy" in line and "give --trust for a run you made yourself" in line


# ------------------------------------------------------------------ export's positional argument
def test_export_names_its_positional_argument_and_what_it_takes(capsys):
    line = one_line_error(["export", "nope"], capsys)
    assert "policy 'nope' is not a shipped learned policy" in line and "--policy" not in line
    assert DQN_MODEL in line and ".zip" in line and "--trust" in line
    for controller in ("manoeuvre3", "pid", "observer", "'manoeuvre5'"):
        assert controller not in line
    line = one_line_error(["export", "manoeuvre5"], capsys)
    assert "policy 'manoeuvre5' is a hand-coded controller, not a learned policy" in line
    assert "--policy" not in line and DQN_MODEL in line
