"""The scenario files shipped with the package (``linefollow_env.routes``), by name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .model import Scenario
from .reader import ScenarioError, load_scenario

PAPER_ROUTES = ("route1", "route2", "route3", "route4")
#: Competition-like tracks (crossings, gaps, acute corners, tight arcs: docs/competition_routes.md).
COMPETITION_ROUTES = ("competition1", "competition2", "competition3", "competition4")
NAMED_ROUTES = PAPER_ROUTES + COMPETITION_ROUTES


def paper_route_path(name: str) -> Path:
    """Path of a shipped paper scenario (``'route1'`` .. ``'route4'``)."""
    if name not in PAPER_ROUTES:
        raise ScenarioError(f"unknown route {name!r}: expected one of {list(PAPER_ROUTES)} or a path to a file")
    return Path(str(resources.files("linefollow_env.routes").joinpath(f"{name}.xml")))


def shipped_scenarios() -> list[str]:
    """The names (stems) of every shipped scenario file: the paper's and the competition routes
    first, then the examples (``'two_robots'``, ``'textured_ground'``, ..)."""
    folder = resources.files("linefollow_env.routes")
    stems = sorted(Path(entry.name).stem for entry in folder.iterdir() if entry.name.endswith(".xml"))
    return [*NAMED_ROUTES, *(stem for stem in stems if stem not in NAMED_ROUTES)]


def example_path(name: str) -> Path:
    """Path of any shipped scenario file by stem (``'route3'``, ``'two_robots'``)."""
    if not isinstance(name, str) or name not in shipped_scenarios():
        raise ScenarioError(f"no shipped scenario {name!r}: expected one of {shipped_scenarios()}")
    return Path(str(resources.files("linefollow_env.routes").joinpath(f"{name}.xml")))


def _exists(path: Path) -> bool:
    """Whether ``path`` names something on disk (a name too long for the file system does not)."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def resolve_scenario(route: str | Path | Scenario) -> Scenario:
    """A scenario from a shipped route's name (paper or competition), a file path or a :class:`Scenario`."""
    if isinstance(route, Scenario):
        return route
    if isinstance(route, str) and route in PAPER_ROUTES:
        return load_scenario(paper_route_path(route))
    if isinstance(route, str) and route in shipped_scenarios() and not _exists(Path(route)):
        return load_scenario(example_path(route))
    if isinstance(route, (str, Path)):
        # "" is the current folder to Path: a name, most likely, as is a path to nothing (a typo of
        # "route3"): the reader's "cannot read" would not say which are valid.
        if str(route) == "" or not _exists(Path(route)):
            raise ScenarioError(
                f"neither a shipped scenario nor an existing file: expected one of {shipped_scenarios()} "
                "or a path to a scenario XML file",
                str(route) or "''",
            )
        if Path(route).is_dir():
            raise ScenarioError("is a directory: expected a scenario XML file or a shipped scenario's name", str(route))
        return load_scenario(route)
    raise ScenarioError(f"route={route!r} is invalid: expected one of {shipped_scenarios()}, a path or a Scenario")
