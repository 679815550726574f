"""Model files are pickles: only the shipped policies load silently, anything else needs --trust.

The hostile file is a shipped model whose ``data`` entry has one cloudpickled value replaced by a
pickle that creates a file when unpickled (``open(target, "w")``), with a metadata JSON beside it
that records the zip's own SHA-256 (anyone can write that). Refused, the target must not exist;
trusted, it does (that is what trusting a file means).
"""

from __future__ import annotations

import base64
import hashlib
import json
import pickle
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents import evaluate as evaluate_module
from linefollow_agents import policy_files
from linefollow_agents.evaluate import LearnedPolicy, UntrustedModelError, load_policy, resolve_policy
from linefollow_agents.train_config import POLICIES_DIR
from linefollow_experiments import evaluate_command
from linefollow_experiments.cli import main as cli_main

SHIPPED = "ppo_pwm"


class _CreatesFile:
    """Unpickles as ``open(target, "w")``: a stand-in for any code a pickle may run."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self):
        return (open, (str(self.target), "w"))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def make_evil(directory: Path, target: Path, name: str = "evil", record_hash: bool = True) -> Path:
    """A copy of a shipped model with a file-creating pickle in its ``data``, and metadata beside it."""
    source = POLICIES_DIR / f"{SHIPPED}.zip"
    path = directory / f"{name}.zip"
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(path, "w") as evil:
        for item in original.infolist():
            content = original.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                payload = base64.b64encode(pickle.dumps(_CreatesFile(target))).decode()
                data["_last_obs"] = {":type:": "<class 'numpy.ndarray'>", ":serialized:": payload}
                content = json.dumps(data).encode()
            evil.writestr(item, content)
    metadata = json.loads((POLICIES_DIR / f"{SHIPPED}.json").read_text())
    metadata["name"] = name
    if record_hash:
        metadata["sha256"] = _sha256(path)  # its own hash: proves nothing about who made it
    else:
        metadata.pop("sha256")
    path.with_suffix(".json").write_text(json.dumps(metadata))
    return path


@pytest.mark.parametrize("record_hash", [True, False])
def test_an_evil_zip_is_refused_without_trust_and_runs_nothing(tmp_path, record_hash):
    target = tmp_path / "pwned"
    evil = make_evil(tmp_path, target, record_hash=record_hash)
    with pytest.raises(UntrustedModelError, match=r"not a shipped policy.*pickles.*--trust"):
        load_policy(evil)
    with pytest.raises(UntrustedModelError):
        resolve_policy(str(evil))
    assert not target.exists()


def test_the_cli_refuses_an_evil_zip_in_one_line(tmp_path, capsys):
    target = tmp_path / "pwned"
    evil = make_evil(tmp_path, target)
    assert cli_main(["evaluate", "--policy", str(evil), "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--trust" in err and str(evil) in err
    assert not target.exists()


def test_a_bare_name_never_resolves_to_a_file_in_the_working_directory(tmp_path, monkeypatch, capsys):
    target = tmp_path / "pwned"
    make_evil(tmp_path, target)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=r"'evil' is not a hand-coded mode or shipped policy.*ppo_pwm"):
        resolve_policy("evil", trust=True)
    assert cli_main(["evaluate", "--policy", "evil", "--trust", "--json"]) == 2
    assert "shipped policy" in capsys.readouterr().err
    assert not target.exists()


def test_with_trust_the_file_loads_and_its_pickle_runs(tmp_path):
    target = tmp_path / "pwned"
    evil = make_evil(tmp_path, target)
    policy = load_policy(evil, trust=True)
    assert isinstance(policy, LearnedPolicy) and policy.name == "evil"
    assert target.exists()  # trusting a file means letting it run code


def test_the_cli_evaluates_a_trusted_file(tmp_path, capsys):
    target = tmp_path / "pwned"
    evil = make_evil(tmp_path, target)
    code = evaluate_command.main(["--policy", str(evil), "--trust", "--route", "route1", "--json"])
    row = json.loads(capsys.readouterr().out)
    assert row["policy"] == "evil" and row["route"] == "route1" and code in (0, 1)
    assert target.exists()


@pytest.fixture
def fake_shipped(tmp_path, monkeypatch):
    """A copy of the shipped folder's ppo_pwm files, made the package's policies folder."""
    folder = tmp_path / "policies"
    folder.mkdir()
    for suffix in (".zip", ".json"):
        (folder / f"{SHIPPED}{suffix}").write_bytes((POLICIES_DIR / f"{SHIPPED}{suffix}").read_bytes())
    for module in (evaluate_module, policy_files):  # names resolve in the one, trust is decided in the other
        monkeypatch.setattr(module, "POLICIES_DIR", folder)
    return folder


def test_a_shipped_file_loads_silently_by_name_and_path(fake_shipped, recwarn):
    assert resolve_policy(SHIPPED).name == SHIPPED
    assert load_policy(fake_shipped / f"{SHIPPED}.zip").name == SHIPPED
    assert not [w for w in recwarn if "trust" in str(w.message)]


def test_a_tampered_shipped_file_is_refused_even_with_trust(fake_shipped):
    model = fake_shipped / f"{SHIPPED}.zip"
    model.write_bytes(model.read_bytes() + b"\0")
    for load in (lambda: resolve_policy(SHIPPED), lambda: load_policy(model), lambda: load_policy(model, trust=True)):
        with pytest.raises(UntrustedModelError, match="SHA-256 differs"):
            load()


def test_a_shipped_file_without_a_recorded_hash_is_refused(fake_shipped):
    meta = fake_shipped / f"{SHIPPED}.json"
    data = json.loads(meta.read_text())
    data.pop("sha256")
    meta.write_text(json.dumps(data))
    with pytest.raises(UntrustedModelError, match="no SHA-256"):
        resolve_policy(SHIPPED)


def test_an_evil_file_put_in_place_of_a_shipped_model_is_refused(fake_shipped, tmp_path):
    """The shipped metadata's hash is the check: a different zip under a shipped name is refused
    before it is unpickled."""
    target = tmp_path / "pwned"
    evil = make_evil(tmp_path, target, name=SHIPPED)
    (fake_shipped / f"{SHIPPED}.zip").write_bytes(evil.read_bytes())  # the shipped metadata stays
    with pytest.raises(UntrustedModelError, match="SHA-256 differs"):
        resolve_policy(SHIPPED)
    assert not target.exists()
