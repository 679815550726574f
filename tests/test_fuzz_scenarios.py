"""Property-based tests of the scenario loader (issue 12): files generated from the schema, then
mutated as a hostile or careless user would.

Documents are drawn element by element from :data:`linefollow_env.scenario.SCHEMA` (which
elements may appear where, each attribute's kind and valid range: values inside the range, at
its ends and in a plausible sub-range), then mutated: attribute values swapped for hostile
strings and numbers (``nan``, ``1e300``, ``1.7976931348623157e308``, ``5e-324``, 400 nines,
``0x10``, ``1_0``, full-width digits, empty), elements dropped, duplicated or nested inside
others, unknown attributes and elements added, text put inside elements; and shipped files are
byte-mutated (flipped, cut, inserted). Robot properties (``<robot track_width_m>``, ``<motor>``,
``<sensors>``, ``<manoeuvres>``) take plausible values only and are not swapped for hostile ones:
their ranges are ``RobotParams``' (linefollow_env.parameters), fuzzed by the parameter suites;
the byte mutations still reach them.

The invariant: ``parse_scenario`` either raises :class:`ScenarioError` whose message begins with
the file's name and names its field (``error.field``), or returns a scenario on which an env
(in two action modes) and a :class:`~linefollow_env.Scene` of all its robots reset and step
with every observation, reward, info and result value finite. Nothing else may escape
(no numpy, overflow, lookup or recursion error), and no load may take unbounded memory (the
limits, tests/test_scenario_limits.py). The budget is the LINEFOLLOW_FUZZ profile's
(tests/conftest.py); the outcome counts are printed at the end of the run.
"""

from __future__ import annotations

import copy
import math
import re
import warnings
from dataclasses import dataclass, field
from xml.sax.saxutils import escape, quoteattr

import numpy as np
from conftest import fuzz_examples
from fuzzing import assert_finite, mostly, outcome
from hypothesis import given, settings
from hypothesis import strategies as st

from linefollow_env import LineFollowEnv, Scene, default_robot
from linefollow_env.scenario import ROBOT_FIELDS, SCHEMA, AttributeSpec, ScenarioError, example_path, parse_scenario
from linefollow_env.scenario.limits import number_text

SOURCE = "fuzz.xml"
STEPS = 30

#: Values a careless or hostile user might put in any attribute.
HOSTILE = st.sampled_from(
    [
        "nan",
        "NaN",
        "inf",
        "-inf",
        "1e309",
        "-1e309",
        "1e300",
        "-1e300",
        "1.7976931348623157e308",
        "5e-324",
        "-5e-324",
        "1e-300",
        "0",
        "-0",
        "-1",
        "",
        " ",
        "9" * 400,
        "0x10",
        "1_0",
        "1,5",
        "\uff11\uff12",
        "1e",
        "true",
        "yes",
        "none",
        "2**1024",
        "1" + "0" * 30,
        "-" + "9" * 40,
        "0.1 0.2",
        "1e-7",
        "360.0000001",
    ]
)
NAMES = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)


@dataclass
class Element:
    tag: str
    attrib: dict[str, str] = field(default_factory=dict)
    children: list[Element] = field(default_factory=list)
    text: str = ""

    def xml(self) -> str:
        attrs = "".join(f" {name}={quoteattr(value)}" for name, value in self.attrib.items())
        inner = escape(self.text) + "".join(child.xml() for child in self.children)
        return f"<{self.tag}{attrs}>{inner}</{self.tag}>" if inner else f"<{self.tag}{attrs}/>"

    def walk(self) -> list[tuple[Element | None, Element]]:
        """(parent, element) for this element and every descendant."""
        out: list[tuple[Element | None, Element]] = [(None, self)]
        for child in self.children:
            out += [(parent or self, node) for parent, node in child.walk()]
        return out


# ---------------------------------------------------------------------- generation from the schema
#: Plausible sub-ranges by unit, so that many generated files also pass the cross-element rules.
PLAUSIBLE = {"m": (-8.0, 8.0), "deg": (-90.0, 90.0), "s": (0.005, 0.05)}
#: ... and by attribute name where the unit says too little (a bright line on a dark ground).
PLAUSIBLE_BY_NAME = {"line_brightness": (0.6, 1.0), "brightness": (0.0, 0.4)}


def _number(spec: AttributeSpec) -> st.SearchStrategy[float]:
    lo = -1e4 if spec.minimum is None else spec.minimum
    hi = 1e4 if spec.maximum is None else spec.maximum
    full = st.floats(lo, hi, exclude_min=spec.min_open, exclude_max=spec.max_open, allow_nan=False)
    bounds = ((spec.minimum, spec.min_open), (spec.maximum, spec.max_open))
    ends = [v for v, open_ in bounds if v is not None and not open_]
    p_lo, p_hi = PLAUSIBLE_BY_NAME.get(spec.name, PLAUSIBLE.get(spec.unit, (lo, hi)))
    p_lo, p_hi = max(p_lo, lo), min(p_hi, hi)
    if spec.minimum is not None and spec.minimum >= 0:
        p_lo = max(p_lo, spec.minimum, 0.05 * min(p_hi, 10.0))
    plausible = (
        st.floats(p_lo, p_hi, exclude_min=spec.min_open and p_lo == lo, exclude_max=spec.max_open and p_hi == hi)
        if p_lo < p_hi
        else full
    )
    return mostly(plausible, st.one_of(full, *(st.just(v) for v in ends)), parts=4)


def _robot_default(key: tuple[str, str]) -> object:
    """The calibrated robot's value of a robot property a file may set (``ROBOT_FIELDS``)."""
    group, name = ROBOT_FIELDS[key]
    owner = getattr(default_robot(), group) if group else default_robot()
    if name.endswith("]"):
        return getattr(owner, name.split("[")[0])[int(name[-2])]
    return getattr(owner, name)


def robot_property(key: tuple[str, str], spec: AttributeSpec) -> st.SearchStrategy[str]:
    """A plausible value of a robot property: the calibrated one scaled by 0.7-1.4 (ranges of robot
    properties are RobotParams', fuzzed with hostile values by reliab-env's parameter suites)."""
    default = _robot_default(key)
    if spec.kind in ("choice", "integer") or default is None:
        return attribute_value(spec)
    scale = st.floats(0.7, 1.4)
    if isinstance(default, tuple):
        return scale.map(lambda k: " ".join(number_text(round(v * k, 6)) for v in default))
    if default == 0.0:
        return st.floats(0.0, 0.05).map(number_text)
    return scale.map(lambda k: number_text(round(default * k, 6)))


#: (element tag, attribute) of every robot property: drawn by robot_property, never mutated.
ROBOT_PROPERTIES = set(ROBOT_FIELDS)


def attribute_value(spec: AttributeSpec) -> st.SearchStrategy[str]:
    """A valid text for the attribute, drawn from its schema entry."""
    if spec.kind == "choice":
        return st.sampled_from(spec.choices)
    if spec.kind == "boolean":
        return st.sampled_from(["true", "false"])
    if spec.kind == "text":
        return NAMES
    if spec.kind == "integer":
        lo = int(spec.minimum if spec.minimum is not None else -100)
        hi = int(spec.maximum if spec.maximum is not None else 100)
        return st.one_of(st.integers(lo, min(hi, lo + 100)), st.just(hi)).map(str)
    if spec.kind == "numbers":
        values = st.lists(
            st.floats(0.01, 0.5).map(lambda v: round(v, 4)), min_size=spec.size, max_size=spec.size, unique=True
        )
        return values.map(lambda v: " ".join(number_text(x) for x in sorted(v)))
    return _number(spec).map(number_text)


def _children_of(path: str) -> list[tuple[str, int, int | None]]:
    return list(SCHEMA[path].children)


@st.composite
def element(draw, path: str, depth: int = 0) -> Element:
    """An element at ``path``: required attributes always, optional ones sometimes, children
    within their counts (few of each)."""
    spec = SCHEMA[path]
    node = Element(spec.tag)
    for attribute in spec.attributes:
        if attribute.required or draw(st.integers(0, 3)) == 0:
            key = (spec.tag, attribute.name)
            value = robot_property(key, attribute) if key in ROBOT_PROPERTIES else attribute_value(attribute)
            node.attrib[attribute.name] = draw(value)
    for tag, lo, hi in spec.children:
        most = min(hi if hi is not None else 3, lo + 3)
        for _ in range(draw(st.integers(lo, most))):
            node.children.append(draw(element(f"{path}/{tag}", depth + 1)))
    return node


@st.composite
def route(draw) -> Element:
    """A route: its start, then 1-5 pieces (the start first, as the format requires)."""
    node = Element("route")
    for attribute in SCHEMA["scenario/route"].attributes:
        if draw(st.integers(0, 3)) == 0:
            node.attrib[attribute.name] = draw(attribute_value(attribute))
    node.children.append(draw(element("scenario/route/start")))
    tags = st.sampled_from(["straight", "straight", "arc", "corner", "polyline"])
    for tag in draw(st.lists(tags, min_size=1, max_size=5)):
        node.children.append(draw(element(f"scenario/route/{tag}")))
    return node


@st.composite
def document(draw) -> Element:
    root = Element("scenario", {"format_version": "2", "name": draw(NAMES)})
    for tag, lo, hi in _children_of("scenario"):
        if tag == "route":
            root.children.append(draw(route()))
            continue
        for _ in range(draw(st.integers(lo, min(hi or 3, 3)))):
            root.children.append(draw(element(f"scenario/{tag}")))
    return root


# ---------------------------------------------------------------------- mutations
def _pick(draw, nodes: list) -> int:
    return draw(st.integers(0, len(nodes) - 1))


@st.composite
def mutated(draw, root: Element) -> Element:
    """``root`` after 0-3 mutations of the kinds a hostile or careless user makes."""
    root = copy.deepcopy(root)
    for _ in range(draw(st.integers(0, 3))):
        nodes = root.walk()
        parent, node = nodes[_pick(draw, nodes)]
        kind = draw(st.sampled_from(["value", "value", "drop", "duplicate", "nest", "unknown", "text"]))
        names = sorted(name for name in node.attrib if (node.tag, name) not in ROBOT_PROPERTIES)
        if kind == "value" and names:
            name = draw(st.sampled_from(names))
            node.attrib[name] = draw(st.one_of(HOSTILE, st.text(max_size=6)))
        elif kind == "drop" and parent is not None:
            parent.children.remove(node)
        elif kind == "duplicate" and parent is not None:
            parent.children.insert(parent.children.index(node), copy.deepcopy(node))
        elif kind == "nest":
            host = nodes[_pick(draw, nodes)][1]
            if host is not node:
                host.children.append(copy.deepcopy(node))
        elif kind == "unknown":
            if draw(st.booleans()):
                node.attrib[draw(NAMES)] = draw(HOSTILE)
            else:
                node.children.append(Element(draw(NAMES)))
        elif kind == "text":
            node.text = draw(st.text(max_size=5))
    return root


def check(text: str | bytes, record: bool = True) -> None:
    """The invariant: a ScenarioError naming the file and a field, or a scenario an env steps
    finitely; ``record`` counts the outcome (inside a hypothesis test)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scenario = parse_scenario(text, SOURCE)
    except ScenarioError as error:
        message = str(error)
        assert message.startswith(SOURCE), message
        assert error.field, f"no field named: {message}"
        if record:
            outcome(False)
        return
    if record:
        outcome(True)
    for action_mode in ("manoeuvre5", "pwm"):
        env = LineFollowEnv(route=scenario, action_mode=action_mode)
        env.action_space.seed(0)
        observation, info = env.reset(seed=0)
        assert_finite(observation, "observation")
        assert_finite(info, "info")
        for _ in range(STEPS):
            observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert math.isfinite(reward)
            assert_finite(observation, "observation")
            assert_finite(info, "info")
            if terminated or truncated:
                break
        env.close()
    # All robots together, with their collisions (the env drives only the first).
    scene = Scene(scenario)
    assert_finite(scene.reset(seed=0), "scene")
    rng = np.random.default_rng(0)
    for _ in range(STEPS):
        assert_finite(scene.step(rng.uniform(-1.0, 1.0, size=(scene.num_robots, 2))), "scene")


# ---------------------------------------------------------------------- the suites
@settings(max_examples=fuzz_examples(1.5))
@given(document())
def test_schema_generated_scenarios_load_or_are_refused_cleanly(root):
    check(root.xml())


@settings(max_examples=fuzz_examples(3.0))
@given(st.data())
def test_mutated_scenarios_load_or_are_refused_cleanly(data):
    root = data.draw(document())
    check(data.draw(mutated(root)).xml())


SHIPPED = {name: example_path(name).read_bytes() for name in ("route2", "route4", "two_robots", "textured_ground")}


@settings(max_examples=fuzz_examples(1.0))
@given(
    st.sampled_from(sorted(SHIPPED)),
    st.lists(
        st.tuples(st.sampled_from(["flip", "cut", "insert"]), st.floats(0, 1), st.binary(min_size=1, max_size=4)),
        min_size=1,
        max_size=3,
    ),
)
def test_byte_mutated_shipped_files_load_or_are_refused_cleanly(name, edits):
    data = bytearray(SHIPPED[name])
    for kind, where, blob in edits:
        at = int(where * (len(data) - 1))
        if kind == "flip":
            data[at] ^= blob[0] or 1
        elif kind == "cut":
            del data[at:]
            if not data:
                data = bytearray(b"<")
        else:
            data[at:at] = blob
    check(bytes(data))


@settings(max_examples=fuzz_examples(1.0))
@given(st.sampled_from(sorted(SHIPPED)), st.data())
def test_shipped_files_with_one_hostile_value_load_or_are_refused_cleanly(name, data):
    """Every attribute value of a shipped file is a candidate for one hostile replacement."""
    text = SHIPPED[name].decode()
    robot_attributes = {attribute for _, attribute in ROBOT_PROPERTIES if attribute != "name"}
    values = [m for m in re.finditer(r'(\w+)="([^"]*)"', text) if m.group(1) not in robot_attributes]
    match = data.draw(st.sampled_from(values))
    replacement = data.draw(mostly(HOSTILE, st.text(alphabet="0123456789.-e+ ", max_size=8), parts=2))
    check(text[: match.start(2)] + escape(replacement, {'"': "&quot;"}) + text[match.end(2) :])


def test_the_invariant_accepts_the_shipped_files():
    """The accepting half of the invariant on known-good files (two robots with collisions, a
    textured ground): they load, and the env and the scene step finitely."""
    for name in ("two_robots", "textured_ground"):
        assert _loads(SHIPPED[name].decode())
        check(SHIPPED[name], record=False)


def _loads(text: str) -> bool:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parse_scenario(text, SOURCE)
    except ScenarioError:
        return False
    return True
