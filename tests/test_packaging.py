"""Install metadata and entry points: what a new user meets before the first env.step."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_license_is_an_spdx_expression_without_a_license_classifier():
    project = PYPROJECT["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert not [c for c in project.get("classifiers", []) if c.startswith("License ::")]
    requires = PYPROJECT["build-system"]["requires"]
    assert any(re.fullmatch(r"setuptools>=(\d+)", r) and int(r.split(">=")[1]) >= 77 for r in requires)  # SPDX support


def test_every_folder_of_the_packages_is_declared():
    """A folder left out of ``packages`` is missing from the wheel (or warned about as data)."""
    setuptools = PYPROJECT["tool"]["setuptools"]
    declared = set(setuptools["packages"])
    for name, folder in setuptools["package-dir"].items():
        base = ROOT / folder
        for path in [base, *base.rglob("*")]:
            if not path.is_dir() or "__pycache__" in path.parts or not any(p.is_file() for p in path.iterdir()):
                continue
            dotted = ".".join([name, *path.relative_to(base).parts])
            owner = max((n for n in setuptools["package-dir"] if dotted == n or dotted.startswith(n + ".")), key=len)
            if owner == name:
                assert dotted in declared, f"{path.relative_to(ROOT)} ({dotted}) is not in [tool.setuptools] packages"


def test_readme_states_the_required_python():
    required = PYPROJECT["project"]["requires-python"]
    version = re.fullmatch(r">=(3\.\d+)", required).group(1)
    readme = (ROOT / "README.md").read_text()
    stated = set(re.findall(r"Python (3\.\d+)\+", readme))
    assert stated == {version}, f"README states Python {stated}, requires-python is {required}"


def test_readme_links_the_docs():
    readme = (ROOT / "README.md").read_text()
    for doc in ("docs/scenario_schema.md", "docs/calibration.md", "docs/architecture.md", "docs/render_top_view.png"):
        assert f"]({doc})" in readme, f"README does not link {doc}"


def test_generator_script_runs_without_a_runpy_warning():
    result = subprocess.run(
        [sys.executable, "-m", "linefollow_env.generator", "2"], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr
    assert "RuntimeWarning" not in result.stderr and "found in sys.modules" not in result.stderr
    # One line per (preset, mode) with its completion, each followed by its end causes.
    heads = [line.split() for line in result.stdout.splitlines() if not line.startswith("  causes:")]
    assert [(h[0], h[1], h[2]) for h in heads] == [
        (preset, f"{mode}-manoeuvre:", "2/2") for preset in ("paper", "competition") for mode in (3, 5)
    ]
    from linefollow_env import RouteGeneratorConfig, random_route  # the package's names stay where they were

    assert callable(random_route) and RouteGeneratorConfig().__class__.__name__ == "RouteGeneratorConfig"
