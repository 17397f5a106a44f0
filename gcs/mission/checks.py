"""Checks on composed PyYAML nodes that raise the loader's one-line MissionError.

Every method takes a node and its dotted path, returns a plain Python value, or raises
`<file>:<line>: <dotted.key> = <value>: <what is wrong>; <how to fix>` (docs/mission-file.md).
"""

from __future__ import annotations

import difflib
import math
import re
from typing import NoReturn

from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from gcs.errors import MissionError
from gcs.mission.model import Vec3

TAG = "tag:yaml.org,2002:"
STR, INT, FLOAT, BOOL, NULL = (TAG + t for t in ("str", "int", "float", "bool", "null"))
# YAML 1.1 (PyYAML) reads an exponent without a dot (`1e-3`) as a string; accept it when unquoted.
PLAIN_EXP_NUMBER = re.compile(r"[-+]?(\d[\d_]*(\.[\d_]*)?|\.\d[\d_]*)[eE][-+]?\d+\Z")
CONSTRUCTOR = SafeConstructor()
SHOW_LIMIT = 60


def one_line(text: str) -> str:
    return " ".join(text.split())


def _render(node: Node, depth: int = 0) -> str:
    if isinstance(node, ScalarNode):
        if node.tag == STR and node.style is not None:
            return repr(node.value)
        return node.value if node.value != "" else "null"
    if depth >= 3:
        return "..."
    if isinstance(node, SequenceNode):
        return "[" + ", ".join(_render(n, depth + 1) for n in node.value[:8]) + "]"
    if isinstance(node, MappingNode):
        items = (f"{_render(k, depth + 1)}: {_render(v, depth + 1)}" for k, v in node.value[:8])
        return "{" + ", ".join(items) + "}"
    return "?"


def show(node: Node | None) -> str:
    if node is None:
        return "<missing>"
    text = one_line(_render(node))
    return text if len(text) <= SHOW_LIMIT else text[: SHOW_LIMIT - 3] + "..."


def join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def kind(node: Node) -> str:
    if isinstance(node, MappingNode):
        return "a mapping"
    if isinstance(node, SequenceNode):
        return "a list"
    return {
        STR: "a string",
        BOOL: "a boolean",
        NULL: "null (an empty value)",
        INT: "an integer",
        FLOAT: "a number",
    }.get(node.tag, f"a value tagged {node.tag}")


class Checker:
    """Validates composed nodes; each method returns a plain Python value or raises MissionError."""

    def __init__(self, source: str, hints: dict[str, str] | None = None) -> None:
        self.source = source
        self.hints = hints or {}  # dotted key -> what to add when it is missing
        self._key_of: dict[int, Node] = {}  # id(value node) -> its key node, for "missing key" lines

    def error(self, node: Node | None, path: str, value: str, what: str, fix: str) -> MissionError:
        where = self.source if node is None else f"{self.source}:{node.start_mark.line + 1}"
        return MissionError(one_line(f"{where}: {path or '(document)'} = {value}: {what}; {fix}"))

    def fail(self, node: Node | None, path: str, value: str, what: str, fix: str) -> NoReturn:
        raise self.error(node, path, value, what, fix)

    # -- mappings --------------------------------------------------------------------------------
    def entries(self, node: Node, path: str, keys: dict[str, bool]) -> dict[str, tuple[Node, Node]]:
        """Key -> (key node, value node), with duplicate keys rejected; keys not yet checked."""
        where = path or "the top level"
        if not isinstance(node, MappingNode):
            self.fail(
                node,
                path,
                show(node),
                f"must be a mapping, not {kind(node)}",
                f"write {where} as `key: value` lines with keys {', '.join(keys)}",
            )
        found: dict[str, tuple[Node, Node]] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, ScalarNode):
                self.fail(
                    key_node,
                    join(path, show(key_node)),
                    show(value_node),
                    "a key must be a plain name",
                    f"use one of: {', '.join(keys)}",
                )
            name = key_node.value
            if len(name) > SHOW_LIMIT or not name.isprintable():
                self.fail(
                    key_node,
                    join(path, show(key_node)),
                    show(value_node),
                    "is not a valid key name",
                    f"use one of: {', '.join(keys)}",
                )
            if name in found:
                first = found[name][0].start_mark.line + 1
                self.fail(
                    key_node,
                    join(path, name),
                    show(value_node),
                    f"duplicate key (already given at line {first})",
                    "keep only one of them",
                )
            found[name] = (key_node, value_node)
            self._key_of[id(value_node)] = key_node
        return found

    def check_keys(
        self, node: Node, path: str, found: dict[str, tuple[Node, Node]], keys: dict[str, bool]
    ) -> dict[str, Node]:
        where = path or "the top level"
        for name, (key_node, value_node) in found.items():
            if name not in keys:
                close = difflib.get_close_matches(name, list(keys), n=1, cutoff=0.6)
                hint = f"did you mean '{close[0]}'? " if close else ""
                self.fail(
                    key_node,
                    join(path, name),
                    show(value_node),
                    f"unknown key in {where}",
                    f"{hint}allowed keys: {', '.join(keys)}",
                )
        for name, required in keys.items():
            if required and name not in found:
                dotted = join(path, name)
                hint = self.hints.get(dotted, f"{name}: ...")
                self.fail(
                    self.key_node(node), dotted, "<missing>", f"required key is missing in {where}", f"add {hint}"
                )
        return {name: value_node for name, (_key, value_node) in found.items()}

    def key_node(self, node: Node) -> Node:
        """The key line of a section (where "missing" is reported), else the node itself."""
        return self._key_of.get(id(node), node)

    def mapping(self, node: Node, path: str, keys: dict[str, bool]) -> dict[str, Node]:
        return self.check_keys(node, path, self.entries(node, path, keys), keys)

    # -- scalars ---------------------------------------------------------------------------------
    def _raw_number(self, node: Node, path: str) -> float | int:
        if isinstance(node, ScalarNode):
            try:
                if node.tag == INT:
                    return CONSTRUCTOR.construct_yaml_int(node)
                if node.tag == FLOAT:
                    return CONSTRUCTOR.construct_yaml_float(node)
            except (ValueError, TypeError, OverflowError):
                self.fail(node, path, show(node), "is not a valid number", "write a plain decimal number")
            if node.tag == STR and node.style is None and PLAIN_EXP_NUMBER.match(node.value):
                return float(node.value.replace("_", ""))
            if node.tag == STR and node.style is None:  # an unquoted word such as nan, inf, ten
                self.fail(node, path, show(node), "is not a number", "write a finite decimal number, e.g. 0.5")
            if node.tag == STR:
                self.fail(node, path, show(node), "must be a number, not a string", "write the number without quotes")
        raise self.error(node, path, show(node), f"must be a number, not {kind(node)}", "write a plain number")

    def number(
        self,
        node: Node,
        path: str,
        *,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = True,
        hi_open: bool = True,
        unit: str = "",
    ) -> float:
        raw = self._raw_number(node, path)
        try:
            value = float(raw)
        except OverflowError:
            self.fail(node, path, show(node), "is too large", "use a realistic value")
        if not math.isfinite(value):
            self.fail(node, path, show(node), "must be a finite number (not NaN or infinity)", "write a finite value")
        below = lo is not None and (value <= lo if lo_open else value < lo)
        above = hi is not None and (value >= hi if hi_open else value > hi)
        if below or above:
            left = "" if lo is None else f"{'(' if lo_open else '['}{lo:g}"
            right = "" if hi is None else f"{hi:g}{')' if hi_open else ']'}"
            if lo is None:
                rng = f"{'<' if hi_open else '<='} {hi:g}"
            elif hi is None:
                rng = f"{'>' if lo_open else '>='} {lo:g}"
            else:
                rng = f"in {left}, {right}"
            self.fail(node, path, show(node), f"out of range, must be {rng}{unit}", f"choose a value {rng}{unit}")
        return value

    def integer(self, node: Node, path: str, lo: int, hi: int) -> int:
        if not (isinstance(node, ScalarNode) and node.tag == INT):
            what = kind(node) if not (isinstance(node, ScalarNode) and node.tag == FLOAT) else "a fraction"
            self.fail(node, path, show(node), f"must be an integer, not {what}", f"write a whole number in {lo}..{hi}")
        try:
            value = CONSTRUCTOR.construct_yaml_int(node)
        except (ValueError, TypeError):
            self.fail(node, path, show(node), "is not a valid integer", f"write a whole number in {lo}..{hi}")
        if not lo <= value <= hi:
            self.fail(
                node, path, show(node), f"out of range, must be in {lo}..{hi}", f"choose a whole number in {lo}..{hi}"
            )
        return value

    def string(self, node: Node, path: str, choices: tuple[str, ...] = ()) -> str:
        if not (isinstance(node, ScalarNode) and node.tag == STR):
            fix = f"use one of: {', '.join(choices)}" if choices else "write a text value (quote it)"
            self.fail(node, path, show(node), f"must be a string, not {kind(node)}", fix)
        value = node.value
        if choices and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            self.fail(
                node,
                path,
                show(node),
                f"must be one of {', '.join(choices)}",
                f"{hint}use one of: {', '.join(choices)}",
            )
        if not value.strip():
            self.fail(node, path, show(node), "must not be empty", "write a non-empty value")
        if not value.isprintable():
            self.fail(
                node,
                path,
                show(node),
                "must be one line of printable text",
                "remove line breaks, tabs and control characters",
            )
        return value

    def sequence(self, node: Node, path: str, what: str) -> list[Node]:
        if not isinstance(node, SequenceNode):
            self.fail(node, path, show(node), f"must be a list, not {kind(node)}", f"write {what}")
        return list(node.value)

    def vec3(self, node: Node, path: str, unit: str) -> Vec3:
        items = self.sequence(node, path, f"a list of 3 numbers [x, y, z] in {unit}")
        if len(items) != 3:
            self.fail(
                node,
                path,
                show(node),
                f"must be 3 numbers [x, y, z], got {len(items)} items",
                f"write [x, y, z] in {unit}",
            )
        x, y, z = (self.number(n, f"{path}[{i}]") for i, n in enumerate(items))
        return (x, y, z)
