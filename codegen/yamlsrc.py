"""YAML loading that keeps the source location of every key and value.

The frontend never sees bare Python dicts: each node carries the line and column it came
from, so that every later error can point at the exact key or expression.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import yaml

from .errors import Loc, SpecError


@dataclass
class Scalar:
    value: str | int | float | bool | None
    loc: Loc
    # Column offset from `loc` to the first character of the scalar's text: 1 for a quoted
    # scalar, 0 for a plain one; None for block scalars, whose columns cannot be mapped.
    text_offset: int | None = 0
    # The text as written, before YAML 1.1 resolved it (`on` for the boolean true, `1e2` for
    # the string "1e2"), so that messages can say how YAML read it.
    raw: str = ""
    plain: bool = True  # written without quotes or block style

    def yaml_reading(self) -> str | None:
        """How YAML 1.1 read an unquoted scalar, when that is likely not what was meant."""
        if not self.plain:
            return None
        if isinstance(self.value, bool) and self.raw.lower() not in ("true", "false"):
            return (f"YAML 1.1 reads unquoted {self.raw} as the boolean {str(self.value).lower()}: "
                    f"write \"{self.raw}\" for the text, or true / false")
        if isinstance(self.value, str) and _NUMBERLIKE.match(self.value):
            v = float(self.value.replace("_", ""))
            plain = f"{v:.0f} or " if v.is_integer() and abs(v) < 1e6 else ""
            return (f"YAML 1.1 reads {self.value} as text, not a number (a YAML float needs a dot and a "
                    f"signed exponent): write {plain}{_yaml_float(self.value)}")
        return None


@dataclass
class Seq:
    items: list[Node]
    loc: Loc


@dataclass
class Map:
    entries: dict[str, tuple[Scalar, Node]] = field(default_factory=dict)
    loc: Loc = field(default_factory=lambda: Loc("<none>", 0, 0))

    def get(self, key: str) -> Node | None:
        entry = self.entries.get(key)
        return entry[1] if entry else None

    def key_loc(self, key: str) -> Loc:
        return self.entries[key][0].loc


Node = Scalar | Seq | Map

# Numbers that YAML 1.1 leaves as strings: exponents without a dot or without a sign.
_NUMBERLIKE = re.compile(r"^[-+]?(\d[\d_]*\.?[\d_]*|\.\d[\d_]*)[eE][-+]?\d+$")
MAX_DEPTH = 64  # nesting of YAML collections; a spec needs 5 (frontend.LIMITS.yaml_depth)
# Values once aliases are expanded (the default spec has about 700): an alias repeats the whole
# value it names, so ten lines of aliases of aliases can stand for 10^10 values.
MAX_NODES = 20_000


def _yaml_float(text: str) -> str:
    """`text` (a number YAML 1.1 took for a string) written so that YAML reads a float."""
    mant, _, exp = text.replace("_", "").lower().partition("e")
    if "." not in mant:
        mant += ".0"
    elif mant.endswith("."):
        mant += "0"
    if exp[0] not in "+-":
        exp = "+" + exp
    return f"{mant}e{exp}"


def _loc(file: str, node: yaml.Node) -> Loc:
    return Loc(file, node.start_mark.line + 1, node.start_mark.column + 1)


def _scalar_value(node: yaml.ScalarNode) -> str | int | float | bool | None:
    # Resolve with YAML 1.1 core tags as PyYAML would, but without constructing objects.
    tag = node.tag
    text = str(node.value)
    if tag == "tag:yaml.org,2002:null":
        return None
    if tag == "tag:yaml.org,2002:bool":
        return text.lower() in ("true", "yes", "on", "y")
    if tag == "tag:yaml.org,2002:int":
        digits = text.replace("_", "")
        for base in (10, 0):  # YAML 1.1 also has 0x.. and 0o..; '010' reads as ten
            try:
                value = int(digits, base)
            except ValueError:  # also a decimal of more than 4300 digits, which int() refuses
                continue
            # a hex or octal integer that long stays text too (str() would refuse to print it)
            return value if value.bit_length() <= 12_000 else text
        return text
    if tag == "tag:yaml.org,2002:float":
        low = text.lower().replace("_", "")
        if low in (".inf", "+.inf"):
            return float("inf")
        if low == "-.inf":
            return float("-inf")
        if low == ".nan":
            return float("nan")
        try:
            return float(low)
        except ValueError:  # an explicit !!float tag on text: the text, refused where a number is wanted
            return text
    return text


def _convert(file: str, node: yaml.Node, depth: int = 0, count: list[int] | None = None) -> Node:
    loc = _loc(file, node)
    if depth > MAX_DEPTH:
        raise SpecError(loc, f"the YAML nests collections more than {MAX_DEPTH} deep")
    count = count if count is not None else [0]
    count[0] += 1
    if count[0] > MAX_NODES:
        raise SpecError(loc, f"the YAML holds more than {MAX_NODES} values once its aliases are expanded")
    if isinstance(node, yaml.ScalarNode):
        offset: int | None = 0
        if node.style in ("'", '"'):
            offset = 1
        elif node.style in ("|", ">"):
            offset = None
        return Scalar(_scalar_value(node), loc, offset, str(node.value), node.style in (None, ""))
    if isinstance(node, yaml.SequenceNode):
        return Seq([_convert(file, item, depth + 1, count) for item in node.value], loc)
    if isinstance(node, yaml.MappingNode):
        out = Map(loc=loc)
        for key_node, value_node in node.value:
            key = _convert(file, key_node, depth + 1, count)
            if not isinstance(key, Scalar) or not isinstance(key.value, (str, int, float, bool)):
                raise SpecError(key.loc, "mapping keys must be plain names")
            # A key is a name as written: `on:` names 'on', not the boolean YAML 1.1 reads.
            name = key.raw
            if name in out.entries:
                first = out.entries[name][0].loc
                raise SpecError(key.loc, f"duplicate key '{name}' (first defined at line {first.line})")
            out.entries[name] = (key, _convert(file, value_node, depth + 1, count))
        return out
    raise SpecError(loc, f"unsupported YAML node {node.tag}")


# libyaml's parser when PyYAML has it (15 times faster, same nodes and marks), else PyYAML's own.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str, file: str) -> Node:
    """Parse one YAML document into located nodes; syntax errors become SpecError."""
    try:
        root = yaml.compose(text, Loader=_LOADER)
    except RecursionError:
        raise SpecError(Loc(file, 1, 1), f"the YAML nests collections more than {MAX_DEPTH} deep") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        loc = Loc(file, mark.line + 1, mark.column + 1) if mark else Loc(file, 1, 1)
        raise SpecError(loc, f"YAML syntax error: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise SpecError(Loc(file, 1, 1), f"YAML error: {exc}") from None
    if root is None:
        raise SpecError(Loc(file, 1, 1), "the file is empty")
    return _convert(file, root)
