"""Bad variants of the shipped good files, made programmatically.

YAML files (configs, scenarios, attitude profiles): every leaf of the good document given
a value of the wrong type, NaN, 1e308 or -1, where the schema (the dataclass the file loads
into, its ``spec`` bounds) says which must be refused and with which key path; unknown and
duplicate keys; cuts inside a flow list. Any file: cut at offsets, bits flipped, a block
of random bytes written over the middle.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import random
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Literal, get_args, get_origin

import yaml
from refusals import Bad

from solo_ilc.configio import yaml_key

Kind = Literal["float", "int", "bool", "str", "choice", "list", "mapping"]


@dataclass(frozen=True)
class Leaf:
    path: str  # the key path as the loader names it (vehicle.mass)
    value: Any
    kind: Kind
    bounds: dict[str, float]


_SCALARS: dict[Any, Kind] = {bool: "bool", int: "int", float: "float", str: "str"}


def _kind(tp: Any) -> tuple[Kind, Any]:
    """What a field holds, and for lists and optional values, the element type."""
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in get_args(tp) if a is not type(None)]
        # a scalar or one per axis (float | Vec3): the per-axis list has more to get wrong
        lists = [a for a in inner if get_origin(a) is tuple]
        return _kind(lists[0] if len(inner) > 1 and lists else inner[0])
    if origin is tuple:
        return "list", get_args(tp)[0]
    if origin is Literal:
        return "choice", None
    if origin is dict or dataclasses.is_dataclass(tp):
        return "mapping", None if origin is dict else tp
    return _SCALARS[tp], None


def schema(root: type) -> dict[str, tuple[Kind, Any, dict[str, float]]]:
    """Key path -> (kind, element type, bounds) of every field of a config dataclass."""
    out: dict[str, tuple[Kind, Any, dict[str, float]]] = {}

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            path = f"{prefix}.{yaml_key(f)}" if prefix else yaml_key(f)
            kind, inner = _kind(hints[f.name])
            if kind == "mapping" and inner is not None:
                walk(inner, path)
                continue
            bounds = {
                b: f.metadata[b] for b in ("gt", "ge", "lt", "le") if f.metadata.get(b) is not None
            }
            out[path] = (kind, inner, bounds)

    walk(root, "")
    return out


def leaves(doc: dict[str, Any], root: type) -> Iterator[Leaf]:
    """The leaves of a good document that its schema knows (not free-form mappings)."""
    known = schema(root)

    def walk(d: dict[str, Any], prefix: str) -> Iterator[Leaf]:
        for key, value in d.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            if path in known:
                kind, _, bounds = known[path]
                if kind != "mapping":
                    yield Leaf(path, value, kind, bounds)
            elif isinstance(value, dict):
                yield from walk(value, path)

    yield from walk(doc, "")


def with_value(doc: dict[str, Any], path: str, value: Any) -> bytes:
    d = copy.deepcopy(doc)
    *parents, last = path.split(".")
    cur = d
    for key in parents:
        cur = cur[key]
    cur[last] = value
    return yaml.safe_dump(d, sort_keys=False).encode()


def wrong_type(leaf: Leaf) -> Any:
    """A value of another type than the leaf holds (YAML 1.1: 'yes' is a bool, so none of
    those)."""
    return {
        "float": "fast",
        "int": "many",
        "bool": 1,
        "str": 7,
        "choice": 7,
        "list": 1.0,
    }[leaf.kind]


def element(leaf: Leaf, value: Any) -> tuple[Any, str]:
    """``value`` in the leaf's place (the first element of a list); the path named."""
    if leaf.kind == "list":
        n = len(leaf.value) if isinstance(leaf.value, list) else 3
        return [value] * n, f"{leaf.path}[0]"
    return value, leaf.path


def numeric(leaf: Leaf, inner: Any) -> bool:
    return leaf.kind in ("float", "int") or (leaf.kind == "list" and inner in (float, int))


def refuses_huge(leaf: Leaf, inner: Any) -> bool:
    """1e308 is refused by an upper bound, or by an integer field (it is a float)."""
    return "lt" in leaf.bounds or "le" in leaf.bounds or leaf.kind == "int" or inner is int


def refuses_negative(leaf: Leaf) -> bool:
    return any(leaf.bounds.get(b, -math.inf) >= 0 for b in ("gt", "ge"))


def cuts(data: bytes, fractions: tuple[float, ...]) -> dict[str, bytes]:
    return {f"cut {f:g}": data[: int(len(data) * f)] for f in fractions}


def flips(data: bytes, positions: list[int]) -> dict[str, bytes]:
    out = {}
    for pos in positions:
        b = bytearray(data)
        b[pos] ^= 0x10
        out[f"flip at {pos}"] = bytes(b)
    return out


def overwritten(data: bytes, at: int, size: int, seed: int = 1) -> bytes:
    rng = random.Random(seed)
    b = bytearray(data)
    b[at : at + size] = rng.randbytes(size)
    return bytes(b)


def random_bytes(size: int, seed: int = 2) -> bytes:
    return random.Random(seed).randbytes(size)


def escape(path: str) -> str:
    """A key path as a regex."""
    return path.replace(".", r"\.").replace("[", r"\[").replace("]", r"\]")


def schema_cases(
    good: bytes, root: type, *, skip: tuple[str, ...] = (), infinite: bool = False
) -> list[Bad]:
    """Every leaf of ``good`` wrong-typed; every numeric one NaN (and infinite), and 1e308
    and -1 where the schema's bounds refuse them: refused naming the leaf's key path."""
    doc = yaml.safe_load(good)
    known = schema(root)
    cases = []
    for leaf in leaves(doc, root):
        if leaf.path in skip:
            continue
        _, inner, _ = known[leaf.path]
        wrong = with_value(doc, leaf.path, wrong_type(leaf))
        cases.append(Bad(f"{leaf.path} wrong type", wrong, rf"{escape(leaf.path)}: must be"))
        if not numeric(leaf, inner):
            continue
        for label, x, when in (
            ("NaN", math.nan, True),
            ("infinite", math.inf, infinite),
            ("1e308", 1e308, refuses_huge(leaf, inner)),
            ("-1", -1.0, refuses_negative(leaf)),
        ):
            if when:
                value, path = element(leaf, x)
                bad = with_value(doc, leaf.path, value)
                cases.append(Bad(f"{leaf.path} {label}", bad, rf"{escape(path)}: must be"))
    return cases
