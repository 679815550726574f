"""The core's layering: ``linefollow_env`` imports nothing above it, and its modules stay readable.

Arrows point down only: agents (``linefollow_agents``) and experiments (``linefollow_experiments``)
build on the core, never the other way, and the core needs none of the training or plotting
stacks. The check reads every file's syntax tree, so an import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import linefollow_env

CORE = Path(linefollow_env.__file__).resolve().parent
#: Top-level packages the core must not import (the layers above it, the heavy optional stacks).
FORBIDDEN = (
    "linefollow_agents",
    "linefollow_experiments",
    "agents",
    "experiments",
    "torch",
    "stable_baselines3",
    "matplotlib",
    "ray",
)
#: A module past this many lines holds more than one concept (the project's standard).
MAX_LINES = 700


def core_files() -> list[Path]:
    return sorted(p for p in CORE.rglob("*.py") if "__pycache__" not in p.parts)


def imported_modules(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import statement and ``import_module("...")`` /
    ``__import__("...")`` call with a literal name, wherever it stands in the file."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.append((node.lineno, node.args[0].value))
    return sorted(found)


def upward_imports(source: str, path: str = "<source>") -> list[str]:
    """``path:line module`` of each forbidden import in ``source``."""
    tree = ast.parse(source, filename=path)
    return [f"{path}:{line} {module}" for line, module in imported_modules(tree) if module.split(".")[0] in FORBIDDEN]


def test_the_core_has_files_to_check():
    names = {p.name for p in core_files()}
    assert {"__init__.py", "simulator.py", "controller.py", "env.py"} <= names


def test_the_check_sees_imports_anywhere_in_a_file():
    source = """
import numpy as np
from . import route

def later():
    from linefollow_agents.manoeuvre import ManoeuvreController
    import torch.nn
    return importlib.import_module("matplotlib.pyplot")

class Plot:
    def draw(self):
        import linefollow_experiments.figures as figures
"""
    assert [entry.split(" ")[1] for entry in upward_imports(source)] == [
        "linefollow_agents.manoeuvre",
        "torch.nn",
        "matplotlib.pyplot",
        "linefollow_experiments.figures",
    ]
    assert upward_imports("import agents_helper\nfrom experimental import x\nimport rayon\n") == []


def test_the_core_imports_nothing_above_it():
    offences = [
        entry for path in core_files() for entry in upward_imports(path.read_text(), str(path.relative_to(CORE.parent)))
    ]
    assert offences == []


def test_relative_imports_stay_inside_the_core():
    """``from .. import x`` from the package root would leave linefollow_env."""
    offences = []
    for path in core_files():
        depth = len(path.relative_to(CORE).parts) - 1  # 0 for linefollow_env/*.py
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level > depth + 1:
                offences.append(f"{path.relative_to(CORE.parent)}:{node.lineno}")
    assert offences == []


def test_no_core_module_is_over_700_lines():
    lines = {str(p.relative_to(CORE.parent)): len(p.read_text().splitlines()) for p in core_files()}
    assert {path: n for path, n in lines.items() if n > MAX_LINES} == {}


def test_there_is_no_vague_interface_module():
    assert not (CORE / "interface.py").exists()


# ---------------------------------------------------------------------------- the map stays true
ARCHITECTURE = CORE.parent / "docs" / "architecture.md"


def core_siblings(path: Path) -> set[str]:
    """The core modules (first name below ``linefollow_env``) that ``path`` imports relatively."""
    depth = len(path.relative_to(CORE).parts) - 1
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level > 0:
            if node.level == depth + 1 and node.module:
                names.add(node.module.split(".")[0])
            elif node.level == depth + 1:
                names.update(alias.name for alias in node.names)
    return names


def architecture_rows() -> dict[str, set[str]]:
    """The core table of docs/architecture.md: module (``x.py`` or package ``x/``) -> the imports it lists."""
    rows = {}
    for line in ARCHITECTURE.read_text().splitlines():
        cells = [cell.strip() for cell in line.split("|")]
        if len(cells) == 5 and cells[1].startswith("`") and cells[1].endswith(("py`", "/`")):
            listed = cells[3]
            rows[cells[1].strip("`")] = set() if listed == "—" else {name.strip() for name in listed.split(",")}
    return rows


def test_architecture_map_lists_every_core_module_with_its_real_imports():
    """docs/architecture.md is the newcomer's map: every module of the core has a row, and the row's
    import list is what the module really imports from the core (a package's rows: all its files)."""
    actual: dict[str, set[str]] = {}
    for path in core_files():
        parts = path.relative_to(CORE).parts
        if parts == ("__init__.py",):
            continue
        key = f"{parts[0]}/" if len(parts) > 1 else parts[0]
        inner = {p.stem for p in (CORE / parts[0]).glob("*.py")} if len(parts) > 1 else set()
        actual.setdefault(key, set()).update(core_siblings(path) - inner - {"__init__"})
    assert architecture_rows() == actual
