"""The safe XML layer of the scenario reader: defusedxml parsing with the size, depth and element
limits enforced while the tree is built, declared encodings checked, and every element's line kept.

Split from :mod:`.reader` (which turns the tree into a :class:`~.model.Scenario`): this module knows
XML and the limits, not the schema's meaning. :class:`ScenarioError` lives here because both raise it.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from .limits import MAX_ELEMENTS, MAX_FILE_BYTES, MAX_NESTING_DEPTH

ENCODINGS = ("utf-8", "utf8", "us-ascii", "ascii", "iso-8859-1", "latin-1", "latin1")
_DECLARED_ENCODING = re.compile(rb"""^\s*<\?xml[^>]*?\bencoding\s*=\s*["']([^"']*)["']""")


class ScenarioError(ValueError):
    """A scenario is invalid; the message names the file, the line, the element, the field and
    what would be valid (also kept as attributes for programs)."""

    def __init__(
        self, message: str, source: str = "<memory>", line: int | None = None, element: str = "", field: str = ""
    ) -> None:
        where = source if line is None else f"{source}, line {line}"
        super().__init__(f"{where}: {message}")
        self.source = source
        self.line = line
        self.element = element
        self.field = field


@dataclass
class Node:
    """A parsed element with the line its start tag is on (ElementTree keeps no line numbers)."""

    tag: str
    attrib: dict[str, str]
    line: int
    path: str = ""
    children: list[Node] = field(default_factory=list)
    text: str = ""


class _LineTreeBuilder:
    """Parser target building :class:`Node` trees, reading the expat parser's current line.

    It is driven by defusedxml's :class:`DefusedXMLParser` (the pure-Python XMLParser around
    expat), so the DTD / entity / external-reference guards stay in force.
    """

    def __init__(self, source: str = "<memory>") -> None:
        self.parser: Any = None
        self.source = source
        self.stack: list[Node] = []
        self.root: Node | None = None
        self.count = 0

    def start(self, tag: str, attrib: dict[str, str]) -> None:
        line = int(self.parser.parser.CurrentLineNumber) if self.parser is not None else 0
        # Limits checked here, element by element, so a hostile file stops before its tree is built.
        self.count += 1
        if len(self.stack) >= MAX_NESTING_DEPTH:
            raise ScenarioError(
                f"<{tag}> is nested {len(self.stack) + 1} elements deep: expected at most "
                f"{MAX_NESTING_DEPTH} (the nesting depth limit)",
                self.source,
                line,
                tag,
                "nesting depth",
            )
        if self.count > MAX_ELEMENTS:
            raise ScenarioError(
                f"<{tag}> is element number {self.count}: expected at most {MAX_ELEMENTS} elements "
                "in a file (the element limit)",
                self.source,
                line,
                tag,
                "elements",
            )
        node = Node(tag, dict(attrib), line)
        if self.stack:
            node.path = f"{self.stack[-1].path}/{tag}"
            self.stack[-1].children.append(node)
        else:
            node.path = tag
            self.root = node
        self.stack.append(node)

    def end(self, tag: str) -> None:
        self.stack.pop()

    def data(self, text: str) -> None:
        if self.stack:
            self.stack[-1].text += text

    def close(self) -> Node | None:
        return self.root


def parse_xml(data: bytes | str, source: str = "<memory>") -> Node:
    """Parse scenario XML into a :class:`Node` tree with line numbers; hostile input is refused."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(
            f"file size {len(data)} bytes is larger than the {MAX_FILE_BYTES}-byte limit", source, field="file size"
        )
    declared = _DECLARED_ENCODING.match(data[:200])
    if declared is not None and declared.group(1).decode("ascii", "replace").lower() not in ENCODINGS:
        shown = declared.group(1).decode("ascii", "replace")
        raise ScenarioError(
            f"encoding={shown!r} is not supported: expected UTF-8 (or ASCII, ISO-8859-1)", source, 1, "xml", "encoding"
        )
    builder = _LineTreeBuilder(source)
    parser = DefusedXMLParser(target=builder, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    builder.parser = parser
    try:
        parser.feed(data)
        root = parser.close()
    except (LookupError, UnicodeError) as exc:  # a codec expat hands to Python (belt and braces)
        raise ScenarioError(f"cannot decode the file ({exc}): expected UTF-8", source, 1, "xml", "encoding") from None
    except DefusedXmlException as exc:
        line = getattr(parser.parser, "CurrentLineNumber", None)
        raise ScenarioError(
            f"forbidden XML construct: {type(exc).__name__} (no DTD, entities or external references allowed)",
            source,
            line,
            field="DTD",
        ) from None
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise ScenarioError(f"not well-formed XML ({exc})", source, line, field="xml") from None
    if root is None:  # pragma: no cover - expat reports an empty document itself
        raise ScenarioError("empty document", source)
    return root
