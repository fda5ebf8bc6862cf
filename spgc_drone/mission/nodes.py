"""YAML nodes -> typed frozen dataclasses, with errors that name the file, line, key, expectation and finding.

``from_node(cls, node, source)`` is the generic helper every section uses (the arm module too): it maps a
yaml MappingNode (from ``yaml.compose``, so every node knows its line) onto a (nested) frozen dataclass,
checking types, broadcasting scalars onto fixed-length float tuples and rejecting unknown keys.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import types
import typing
from pathlib import Path

import yaml


class MissionYamlLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """Safe YAML loader (libyaml when present) that also reads YAML 1.2 floats such as 1e308 and 1e-6.

    YAML 1.1, PyYAML's schema, needs a dot and a signed exponent (1.0e+308); without this resolver 1e308
    would silently be the text '1e308'. Both spellings are numbers here.
    """


MissionYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def compose(text: str) -> yaml.Node | None:
    """The node tree of a YAML text (line marks kept), with the mission loader's resolvers."""
    return yaml.compose(text, Loader=MissionYamlLoader)


class MissionError(ValueError):
    """Bad mission input. str(err) reads 'file:line: key: expected ..., found ...'."""

    def __init__(self, file: str, line: int | None, key: str, expected: str, found: str) -> None:
        self.file, self.line, self.key, self.expected, self.found = str(file), line, key, expected, found
        loc = f"{self.file}:{line}" if line else self.file
        super().__init__(f"{loc}: {key or '(top level)'}: expected {expected}, found {found}")


def line_of(node: yaml.Node | None) -> int | None:
    """1-based line of a node (None when unknown)."""
    return node.start_mark.line + 1 if node is not None and node.start_mark is not None else None


def describe(node: yaml.Node | None) -> str:
    """How a node reads to a user, for 'found ...' in messages."""
    if node is None:
        return "nothing"
    if isinstance(node, yaml.ScalarNode):
        if node.tag.endswith(":null"):
            return "nothing (null)"
        kind = node.tag.rsplit(":", 1)[-1]
        return f"{kind} {node.value!r}" if kind == "str" else f"{node.value} ({kind})"
    if isinstance(node, yaml.SequenceNode):
        return f"a list of {len(node.value)} items"
    return "a mapping with keys " + ", ".join(repr(k.value) for k, _ in node.value)


def fail(
    source, node: yaml.Node | None, key: str, expected: str, found: str | None = None
) -> typing.NoReturn:
    raise MissionError(str(source), line_of(node), key, expected, describe(node) if found is None else found)


def scalar(node: yaml.Node):
    """Python value of a scalar node by its YAML 1.1 tag (int, float, bool, str, null)."""
    return yaml.SafeLoader("").construct_object(node)


def as_float(node: yaml.Node, source, key: str) -> float:
    """A finite number: .inf and .nan are refused here, so no NaN or infinity reaches the planner or the plant."""
    if isinstance(node, yaml.ScalarNode) and (node.tag.endswith(":int") or node.tag.endswith(":float")):
        try:
            value = float(scalar(node))
        except OverflowError:  # an int literal beyond the float range
            value = math.inf
        if not math.isfinite(value):
            fail(source, node, key, "a finite number")
        return value
    fail(source, node, key, "a number")


def as_floats(node: yaml.Node, source, key: str, n: int | None = None, broadcast: bool = False) -> tuple:
    """A list of n numbers; a scalar is broadcast to n entries when ``broadcast``."""
    what = f"a list of {n} numbers" if n else "a list of numbers"
    if broadcast:
        what = f"a number or {what}"
    if broadcast and isinstance(node, yaml.ScalarNode):
        assert n is not None, "broadcast needs the length"
        if not (node.tag.endswith(":int") or node.tag.endswith(":float")):
            fail(source, node, key, what)  # a word where either form would do: say both
        return (as_float(node, source, key),) * n
    if not isinstance(node, yaml.SequenceNode) or (n is not None and len(node.value) != n):
        fail(source, node, key, what)
    return tuple(as_float(v, source, f"{key}[{i}]") for i, v in enumerate(node.value))


def items(node: yaml.Node, source, key: str) -> list[tuple[str, yaml.Node, yaml.Node]]:
    """(key, key node, value node) of a mapping node; a non-mapping is an error."""
    if not isinstance(node, yaml.MappingNode):
        fail(source, node, key, "a mapping (key: value lines)")
    out, seen = [], set()
    for k, v in node.value:
        name = str(k.value)
        if name in seen:
            fail(source, k, f"{key}.{name}" if key else name, "each key once", f"'{name}' repeated")
        seen.add(name)
        out.append((name, k, v))
    return out


def child(node: yaml.Node | None, *names: str) -> yaml.Node | None:
    """The value node at the path of keys, or the deepest node that exists on the way (for error lines)."""
    for name in names:
        if not isinstance(node, yaml.MappingNode):
            return node
        nxt = next((v for k, v in node.value if k.value == name), None)
        if nxt is None:
            return node
        node = nxt
    return node


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def convert(tp, node: yaml.Node, source, key: str):
    """Convert one node to the Python type ``tp`` (resolved type hint)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return _union(typing.get_args(tp), node, source, key)
    if dataclasses.is_dataclass(tp):
        return from_node(tp, node, source, key=key)
    if origin is tuple:
        return _tuple(typing.get_args(tp), node, source, key)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        allowed = [e.value for e in tp]
        if isinstance(node, yaml.ScalarNode) and node.value in allowed:
            return tp(node.value)
        fail(source, node, key, "one of " + ", ".join(repr(a) for a in allowed))
    if tp in _SCALARS:
        return _SCALARS[tp](node, source, key)
    if tp is typing.Any or tp is yaml.Node:
        return node
    raise TypeError(f"from_node: unsupported field type {tp!r} at {key}")


def _union(args: tuple, node: yaml.Node, source, key: str):
    """X | None (a YAML null is None), or the first of several types the node converts to."""
    if type(None) in args and isinstance(node, yaml.ScalarNode) and node.tag.endswith(":null"):
        return None
    rest = [a for a in args if a is not type(None)]
    if len(rest) == 1:
        return convert(rest[0], node, source, key)
    for a in rest:
        try:
            return convert(a, node, source, key)
        except MissionError:
            continue
    fail(source, node, key, " or ".join(getattr(a, "__name__", str(a)) for a in rest))


def _tuple(args: tuple, node: yaml.Node, source, key: str) -> tuple:
    """tuple[X, ...], a fixed tuple of floats (a scalar broadcasts), or a fixed tuple of types."""
    if len(args) == 2 and args[1] is Ellipsis:
        if not isinstance(node, yaml.SequenceNode):
            fail(source, node, key, "a list")
        return tuple(convert(args[0], v, source, f"{key}[{i}]") for i, v in enumerate(node.value))
    if all(a is float for a in args):
        return as_floats(node, source, key, len(args), broadcast=True)
    if not isinstance(node, yaml.SequenceNode) or len(node.value) != len(args):
        fail(source, node, key, f"a list of {len(args)} items")
    return tuple(
        convert(a, v, source, f"{key}[{i}]")
        for i, (a, v) in enumerate(zip(args, node.value, strict=True))
    )


def _scalar_of(tag: str, expected: str, make):
    """A converter for scalars of one YAML tag (``make`` turns the node into the value)."""

    def conv(node: yaml.Node, source, key: str):
        if isinstance(node, yaml.ScalarNode) and node.tag.endswith(tag):
            return make(node)
        fail(source, node, key, expected)

    return conv


_SCALARS = {
    float: as_float,
    bool: _scalar_of(":bool", "true or false", lambda n: bool(scalar(n))),
    int: _scalar_of(":int", "an integer", lambda n: int(scalar(n))),
    str: _scalar_of(":str", "a text", lambda n: str(n.value)),
}


def from_node(cls, node: yaml.Node, source, key: str = "", base=None):
    """Map a YAML mapping node onto the frozen dataclass ``cls`` (nested dataclasses recurse).

    Keys absent from the node keep the value of ``base`` (an instance of cls) or the dataclass default;
    a field without a default is required. Unknown keys, wrong types and missing keys raise MissionError
    naming ``source`` (the file), the line and the dotted key.
    """
    source = str(source) if isinstance(source, Path) else source
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    values = {}
    for name, knode, vnode in items(node, source, key):
        if name not in fields:
            fail(source, knode, _join(key, name), "one of " + ", ".join(fields), f"unknown key '{name}'")
        sub_base = getattr(base, name) if base is not None else None
        tp = hints[name]
        if dataclasses.is_dataclass(tp) and sub_base is not None:
            values[name] = from_node(tp, vnode, source, _join(key, name), base=sub_base)
        else:
            values[name] = convert(tp, vnode, source, _join(key, name))
    for name, f in fields.items():
        if name in values:
            continue
        if base is not None:
            values[name] = getattr(base, name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            fail(source, node, _join(key, name), f"a value for required key '{name}'", "it missing")
    return cls(**values)
