"""Variations of a scenario by dotted key: ``garment.triangles=800``, ``seed=3``.

A key is a path into the :class:`~assistdress.scenario.Scenario` dataclasses; a value
given as text is parsed to that field's type. Suites (``regress``) and sweeps use this to
derive cases from a shipped scenario without editing its file.

>>> from assistdress.scenario import load_scenario
>>> sc = load_scenario("robe-assisted")
>>> parse_value("garment.triangles", "800")
800
>>> parse_value("assistant.position", "[-0.8, 0, 0]")
(-0.8, 0.0, 0.0)
>>> apply_overrides(sc, {"garment.triangles": 800, "seed": 3}).garment.triangles
800
"""

from __future__ import annotations

import dataclasses
import typing
from functools import cache
from pathlib import Path
from types import NoneType, UnionType
from typing import Any

from assistdress.scenario import Scenario, ScenarioError

# Fields that are not plain values (action queue, motions, file identity): not variable.
_NOT_VARIABLE = {"path", "actions", "human_motion", "assistant_motion", "name", "description"}
# Range checks the scenario parser applies to the same fields (file values are checked there).
_RANGES = {
    "garment.triangles": (50, 200_000),
    "human.height_m": (0.5, 2.5),
    "human.mass_kg": (10, 300),
    "assistant.height_m": (0.5, 2.5),
    "sim.control_rate_hz": (5, 1000),
    "sim.frame_rate_hz": (1, 120),
}
_CHOICES = {
    "human.pose": ("standing", "sitting"),
    "garment.kind": ("robe", "jacket", "vest", "shorts"),
    "assistant.kind": ("none", "human", "robot"),
}


class VariationError(ScenarioError):
    """An unknown key or a value that does not fit the field."""


@cache
def variable_fields() -> dict[str, Any]:
    """Every variable dotted key of a scenario and its (resolved) type annotation."""
    out: dict[str, Any] = {}

    def walk(cls, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if not prefix and f.name in _NOT_VARIABLE:
                continue
            t = hints[f.name]
            if isinstance(t, type) and dataclasses.is_dataclass(t):
                walk(t, f"{prefix}{f.name}.")
            else:
                out[f"{prefix}{f.name}"] = t

    walk(Scenario, "")
    return out


def _check_key(key: str) -> Any:
    fields = variable_fields()
    if key not in fields:
        raise VariationError(
            f"unknown scenario key {key!r}; valid keys: {', '.join(sorted(fields))}"
        )
    return fields[key]


def _split_top(text: str) -> list[str]:
    """Split at commas outside brackets: ``[1,0,0],[2,0,0]`` -> two items."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    parts.append(cur.strip())
    return [p for p in parts if p != ""]


def _coerce(key: str, t: Any, v: Any) -> Any:
    """``v`` (text or a TOML value) as a value of annotation ``t``."""
    args = typing.get_args(t)
    if isinstance(t, UnionType) or typing.get_origin(t) is typing.Union:
        if v is None or (isinstance(v, str) and v.lower() in ("none", "null")):
            if NoneType in args:
                return None
        errors = []
        for a in args:
            if a is NoneType:
                continue
            try:
                return _coerce(key, a, v)
            except VariationError as exc:
                errors.append(str(exc))
        raise VariationError(errors[0] if errors else f"{key}: cannot parse {v!r}")
    if typing.get_origin(t) is tuple:
        if isinstance(v, str):
            inner = v.strip()
            if inner[:1] in "[(" and inner[-1:] in "])":
                inner = inner[1:-1]
            v = _split_top(inner)
        if not isinstance(v, list | tuple):
            raise VariationError(f"{key}: expected a list like [1, 0, 0], got {v!r}")
        elem = args[0] if args else float
        if len(args) > 1 and args[1] is not Ellipsis:
            if len(v) != len(args):
                raise VariationError(f"{key}: expected {len(args)} values, got {v!r}")
        return tuple(_coerce(key, elem, x) for x in v)
    if t is bool:
        if isinstance(v, bool):
            return v
        if isinstance(v, str) and v.lower() in (
            "true",
            "yes",
            "on",
            "1",
            "false",
            "no",
            "off",
            "0",
        ):
            return v.lower() in ("true", "yes", "on", "1")
        raise VariationError(f"{key}: expected true or false, got {v!r}")
    if t is int:
        if isinstance(v, bool):
            raise VariationError(f"{key}: expected an integer, got {v!r}")
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise VariationError(f"{key}: expected an integer, got {v!r}") from None
        if f != int(f):
            raise VariationError(f"{key}: expected an integer, got {v!r}")
        return int(f)
    if t is float:
        if isinstance(v, bool):
            raise VariationError(f"{key}: expected a number, got {v!r}")
        try:
            return float(v)
        except (TypeError, ValueError):
            raise VariationError(f"{key}: expected a number, got {v!r}") from None
    if t is str:
        if not isinstance(v, str):
            raise VariationError(f"{key}: expected a string, got {v!r}")
        return v
    if t is Path:
        return Path(v).resolve()
    raise VariationError(f"{key}: cannot vary a field of type {t}")


def parse_value(key: str, value: Any) -> Any:
    """``value`` (command-line text or a TOML value) parsed to the type of field ``key``.

    Raises:
        VariationError: unknown key (the message lists the valid ones) or a bad value.
    """
    v = _coerce(key, _check_key(key), value)
    if key in _RANGES and v is not None:
        lo, hi = _RANGES[key]
        if not lo <= v <= hi:
            raise VariationError(f"{key}: expected a value within {lo:g}..{hi:g}, got {v!r}")
    if key in _CHOICES and v not in _CHOICES[key]:
        raise VariationError(f"{key}: expected one of {', '.join(_CHOICES[key])}, got {v!r}")
    if key == "garment.material" and v is not None:
        from sim.materials import MATERIALS

        if v not in MATERIALS:
            raise VariationError(
                f"{key}: unknown material {v!r}; known: {', '.join(sorted(MATERIALS))}"
            )
    return v


def parse_vary(text: str) -> tuple[str, list[Any]]:
    """``key=v1,v2,...`` -> (key, typed values); brackets group lists: ``k=[1,0,0],[2,0,0]``."""
    if "=" not in text:
        raise VariationError(f"expected KEY=V1,V2,... got {text!r}")
    key, _, values = text.partition("=")
    key = key.strip()
    items = _split_top(values)
    if not items:
        raise VariationError(f"{key}: no values given")
    return key, [parse_value(key, x) for x in items]


def apply_overrides(sc: Scenario, overrides: dict[str, Any] | tuple) -> Scenario:
    """A copy of ``sc`` with each dotted key set to its (already typed or text) value."""
    items = overrides.items() if isinstance(overrides, dict) else overrides
    for key, value in items:
        value = parse_value(key, value)
        head, _, rest = key.partition(".")
        if rest:
            sc = dataclasses.replace(
                sc, **{head: dataclasses.replace(getattr(sc, head), **{rest: value})}
            )
        else:
            sc = dataclasses.replace(sc, **{head: value})
    return sc
