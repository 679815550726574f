"""Scenario files: the paper's XML configuration of a simulated scene, read strictly and safely.

The paper (section II) drives its simulator from one XML file that sets "the number of robots,
their properties, and the types and criteria of all objects", the ground and the geometry of
the line to follow, advanced every 20 ms. This package is that file: format version 2 (the
version-1 files of the first release still load). Example (``routes/two_robots.xml`` has more)::

    <scenario name="demo" format_version="2">
      <simulation time_step_s="0.02"/>
      <ground brightness="0.15"/>
      <route line_width_m="0.15" line_brightness="0.85">
        <start x_m="0" y_m="0" heading_deg="90"/>
        <straight length_m="10"/>
        <arc radius_m="5" angle_deg="90" direction="right"/>
      </route>
      <robot name="lead"><start progress_m="2"/></robot>
      <objects><circle name="cone" x_m="3" y_m="14" radius_m="0.3"/></objects>
    </scenario>

The schema lives once, in :data:`SCHEMA` (element by element: attributes, units, defaults,
valid ranges); the loader validates against it and ``docs/scenario_schema.md`` is generated
from it (:func:`schema_markdown`; a test keeps the two equal). Units are in attribute names:
metres ``_m``, degrees ``_deg``, seconds ``_s``; inside the package angles are radians.

Loading is strict (:mod:`.reader`): any fault raises :class:`ScenarioError` naming the file,
the line, the element and field, and what is valid; nothing is clamped. Every size that costs
memory or time has a documented limit (:data:`LIMITS`, ``docs/security.md``), checked before
anything of that size is built. :func:`save_scenario`
(:mod:`.writer`) writes a scenario that loads back equal.

Modules: :mod:`.schema` (the one schema table), :mod:`.model` (:class:`Scenario` and its
dataclasses), :mod:`.reader` (the strict parser), :mod:`.writer`, :mod:`.lookup` (the shipped
files by name). The floor and ground are :mod:`linefollow_env.floor`'s, shapes, footprints and
collisions :mod:`linefollow_env.collisions`', the start :mod:`linefollow_env.start`'s.
"""

from ..collisions import Collisions, Footprint, Shape, obstacle_hits
from ..floor import Ground, GroundNoise
from .limits import LIMITS, Limit, limits_markdown
from .lookup import COMPETITION_ROUTES, PAPER_ROUTES, example_path, paper_route_path, resolve_scenario
from .model import (
    ROBOT_FIELDS,
    AbsolutePose,
    PieceSpec,
    Scenario,
    ScenarioRobot,
    robot_with_properties,
    route_from_spec,
)
from .reader import (
    CLEARANCE_MARGIN_M,
    MAX_FILE_BYTES,
    _Reader,
    load_scenario,
    parse_scenario,
    start_rectangle,
)
from .safe_xml import Node, ScenarioError, parse_xml
from .schema import (
    FORMAT_VERSION,
    READABLE_VERSIONS,
    SCHEMA,
    AttributeSpec,
    ElementSpec,
    schema_markdown,
)
from .writer import save_scenario, scenario_to_xml

__all__ = [
    "CLEARANCE_MARGIN_M",
    "COMPETITION_ROUTES",
    "FORMAT_VERSION",
    "LIMITS",
    "MAX_FILE_BYTES",
    "PAPER_ROUTES",
    "READABLE_VERSIONS",
    "ROBOT_FIELDS",
    "SCHEMA",
    "AbsolutePose",
    "AttributeSpec",
    "Collisions",
    "ElementSpec",
    "Footprint",
    "Ground",
    "GroundNoise",
    "Limit",
    "Node",
    "PieceSpec",
    "Scenario",
    "ScenarioError",
    "ScenarioRobot",
    "Shape",
    "_Reader",
    "example_path",
    "limits_markdown",
    "load_scenario",
    "obstacle_hits",
    "paper_route_path",
    "parse_scenario",
    "parse_xml",
    "resolve_scenario",
    "robot_with_properties",
    "route_from_spec",
    "save_scenario",
    "scenario_to_xml",
    "schema_markdown",
    "start_rectangle",
]
