"""Value checks declared beside each schema field, and the walk that runs them when a configuration is composed.

A schema field states its admissible values where its default is written::

    num_envs: int = count(1024)                      # an integer >= 1
    sim_dt: float = positive(0.005)                  # a finite number > 0
    standing_fraction: float = fraction(0.1)         # in [0, 1]
    friction_range: list[float] = interval([0.5, 1.25], lo=0.0)   # [low, high], low <= high, both >= 0
    type: str = choice("P", CONTROL_TYPES)

and a dataclass may add relations between its fields (``RELATIONS``, e.g. ``v_min < v_max``). :func:`check_values`
walks a composed configuration against its schema and raises :class:`~legged_design.errors.ConfigError` with one
line that names the key, the value and the admissible range, before any stage reads an input. Every numeric field
of the schema carries a check (a test walks them all), so a value out of range never reaches the code.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from legged_design.errors import ConfigError

CHECK = "check"
"""Key of a field's ``metadata`` that holds its :class:`Check`."""


@dataclass(frozen=True)
class Check:
    """Admissible values of one field: a numeric range (each bound closed or open), a set of choices, or both.

    For a list or mapping field the check applies to every element; ``length`` fixes a list's length and
    ``ordered`` asks a list to be non-decreasing (an interval ``[low, high]``)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    choices: tuple[Any, ...] | None = None
    length: int | None = None
    min_length: int = 0
    ordered: bool = False
    nullable: bool = False
    row_length: int | None = None

    def describe(self) -> str:
        """The admissible values in words, e.g. ``an integer >= 1`` or ``a number in [0, 1]``."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        kind = "an integer" if self.integer else "a finite number"
        if self.lo is not None and self.hi is not None:
            text = f"{kind} in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
        elif self.lo is not None:
            text = f"{kind} {'>' if self.lo_open else '>='} {self.lo:g}"
        elif self.hi is not None:
            text = f"{kind} {'<' if self.hi_open else '<='} {self.hi:g}"
        else:
            text = kind
        return text + (" or null" if self.nullable else "")

    def element_error(self, value: Any) -> str | None:
        """Why one scalar value is not admissible, or None."""
        if value is None:
            if self.nullable or (self.choices is not None and None in self.choices):
                return None
            return f"must be {self.describe()}, not null"
        if self.row_length is not None:
            if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != self.row_length:
                return f"must be a row of {self.row_length} numbers"
            rows = dataclasses.replace(self, row_length=None)
            return next((f"{why}" for v in value if (why := rows.element_error(v))), None)
        if self.choices is not None:
            return None if value in self.choices else f"must be {self.describe()}"
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"must be {self.describe()}"
        v = float(value)
        if not math.isfinite(v):
            return f"must be {self.describe()}"
        if self.integer and v != int(v):
            return f"must be {self.describe()}"
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return f"must be {self.describe()}"
        if self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi):
            return f"must be {self.describe()}"
        return None

    def error(self, value: Any) -> str | None:
        """Why ``value`` (a scalar, list or mapping) is not admissible, or None."""
        if isinstance(value, Mapping):
            for k, v in value.items():
                why = self.element_error(v)
                if why:
                    return f"entry {k!r} ({v!r}) {why}"
            return None
        if isinstance(value, Sequence) and not isinstance(value, str):
            if self.length is not None and len(value) != self.length:
                return f"must have {self.length} entries ({self.describe()} each), not {len(value)}"
            if len(value) < self.min_length:
                return f"must have at least {self.min_length} entr{'y' if self.min_length == 1 else 'ies'}"
            for i, v in enumerate(value):
                why = self.element_error(v)
                if why:
                    return f"entry {i} ({v!r}) {why}"
            if self.ordered and any(b < a for a, b in zip(value, value[1:], strict=False)):
                return "must be ordered low to high"
            return None
        return self.element_error(value)

    def out_of_range(self) -> Any:
        """A value this check refuses (for tests that walk every key)."""
        if self.choices is not None:
            return "not-an-option"
        if self.lo is not None:
            return self.lo - 1 if self.integer else (self.lo if self.lo_open else self.lo - 1.0)
        if self.hi is not None:
            return self.hi + 1 if self.integer else (self.hi if self.hi_open else self.hi + 1.0)
        return float("nan")


def _field(default: Any, check: Check) -> Any:
    if isinstance(default, list | dict):
        return field(default_factory=lambda d=default: type(d)(d), metadata={CHECK: check})
    return field(default=default, metadata={CHECK: check})


def count(default: int, lo: int = 1) -> Any:
    """An integer >= ``lo`` (default 1): robots, iterations, samples, points."""
    return _field(default, Check(lo=lo, integer=True))


def integer(default: int | None, lo: int | None = None, hi: int | None = None, nullable: bool = False) -> Any:
    """An integer in [lo, hi] (either side open when None)."""
    return _field(default, Check(lo=lo, hi=hi, integer=True, nullable=nullable))


def positive(default: Any) -> Any:
    """A finite number > 0 (times, steps, rates); for a list or mapping, each entry."""
    return _field(default, Check(lo=0.0, lo_open=True))


def nonneg(default: Any, nullable: bool = False) -> Any:
    """A finite number >= 0 (masses, gains, noise); for a list or mapping, each entry."""
    return _field(default, Check(lo=0.0, nullable=nullable))


def fraction(default: Any) -> Any:
    """A share or probability in [0, 1]."""
    return _field(default, Check(lo=0.0, hi=1.0))


def number(default: Any, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           hi_open: bool = False, nullable: bool = False) -> Any:
    """A finite number in a range (both sides optional); for a list or mapping, each entry."""
    return _field(default, Check(lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, nullable=nullable))


def interval(default: list[float], lo: float | None = None, hi: float | None = None) -> Any:
    """A ``[low, high]`` pair with low <= high, both within [lo, hi]."""
    return _field(default, Check(lo=lo, hi=hi, length=2, ordered=True))


def mass_list(default: list[float], min_length: int = 1) -> Any:
    """A non-empty list of added base masses [kg], each >= 0."""
    return _field(default, Check(lo=0.0, min_length=min_length))


def choice(default: Any, choices: Sequence[Any]) -> Any:
    """One of ``choices``; for a list, each entry."""
    return _field(default, Check(choices=tuple(choices)))


@dataclass(frozen=True)
class Relation:
    """A condition between fields of one dataclass: ``test(*values)`` must hold, else ``text`` is shown."""

    keys: tuple[str, ...]
    test: Callable[..., bool]
    text: str


def relation(keys: str, test: Callable[..., bool], text: str) -> Relation:
    """``relation("v_min v_max", lambda a, b: a < b, "v_min < v_max")``."""
    return Relation(tuple(keys.split()), test, text)


def field_check(cls: type, name: str) -> Check | None:
    """The :class:`Check` declared for ``cls.name``, or None."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get(CHECK)
    return None


def _value(node: Any, key: str) -> Any:
    from omegaconf import OmegaConf

    value = node[key] if isinstance(node, Mapping) or hasattr(node, "__getitem__") else getattr(node, key)
    if OmegaConf.is_config(value):
        return OmegaConf.to_container(value, resolve=True)
    return value


def _nested(tp: Any) -> tuple[str, Any]:
    """("node", cls) for a dataclass field, ("map", cls) for ``dict[str, cls]``, else ("leaf", None)."""
    if dataclasses.is_dataclass(tp):
        return "node", tp
    if typing.get_origin(tp) is dict:
        args = typing.get_args(tp)
        if len(args) == 2 and dataclasses.is_dataclass(args[1]):
            return "map", args[1]
    return "leaf", None


def check_values(cfg: Any, schema: type, prefix: str = "") -> None:
    """Check every field of ``cfg`` (a composed DictConfig, a dataclass or a mapping) against the checks and
    relations of ``schema``; raise :class:`ConfigError` naming the first key out of range."""
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        name = f"{prefix}{f.name}"
        try:
            raw = cfg[f.name] if isinstance(cfg, Mapping) or _is_dictconfig(cfg) else getattr(cfg, f.name)
        except (KeyError, AttributeError):
            continue  # an unknown or missing key is reported by the key check, not here
        kind, cls = _nested(hints.get(f.name))
        if kind == "node":
            if raw is not None:
                check_values(raw, cls, f"{name}.")
            continue
        if kind == "map":
            for key in (raw or {}):
                check_values(raw[key], cls, f"{name}.{key}.")
            continue
        check = f.metadata.get(CHECK)
        if check is None:
            continue
        value = _value(cfg, f.name)
        if _interpolation(value):
            continue  # a plain dataclass's ``${...}`` or ``???`` default: checked once composed and set
        why = check.error(value)
        if why:
            shown = value if not isinstance(value, str) else repr(value)
            raise ConfigError(f"{name} = {shown} is out of range: {why}")
    for rel in getattr(schema, "RELATIONS", ()):
        values = [_value(cfg, k) for k in rel.keys]
        if any(v is None for v in values):
            continue
        if not rel.test(*values):
            shown = ", ".join(f"{prefix}{k} = {v}" for k, v in zip(rel.keys, values, strict=True))
            raise ConfigError(f"{shown}: must satisfy {_prefixed(rel.text, rel.keys, prefix)}")


def _interpolation(value: Any) -> bool:
    """An unresolved ``${...}`` string or an unset ``???``, alone or as a list entry (a plain dataclass's default)."""
    values = value if isinstance(value, list) else [value]
    return any(isinstance(v, str) and ((v.startswith("${") and v.endswith("}")) or v == "???") for v in values)


def _prefixed(text: str, keys: tuple[str, ...], prefix: str) -> str:
    import re

    for k in sorted(keys, key=len, reverse=True):
        text = re.sub(rf"(?<![\w.]){re.escape(k)}(?![\w])", prefix + k, text)
    return text


def _is_dictconfig(node: Any) -> bool:
    from omegaconf import DictConfig

    return isinstance(node, DictConfig)


def numeric_fields(schema: type, prefix: str = "") -> list[tuple[str, type, dataclasses.Field[Any]]]:
    """Every numeric field (int, float, optional number, list or mapping of numbers) below ``schema``, as
    (dotted key, owning dataclass, field); nested dataclasses are walked, ``dict[str, dataclass]`` maps are not."""
    out: list[tuple[str, type, dataclasses.Field[Any]]] = []
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        tp = hints[f.name]
        kind, cls = _nested(tp)
        if kind == "node":
            out += numeric_fields(cls, f"{prefix}{f.name}.")
        elif kind == "leaf" and _is_numeric(tp):
            out.append((f"{prefix}{f.name}", schema, f))
    return out


def _is_numeric(tp: Any) -> bool:
    if tp in (int, float):
        return True
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    origin = typing.get_origin(tp)
    if origin in (list, typing.Union, types.UnionType, dict):
        return any(_is_numeric(a) for a in (args[-1:] if origin is dict else args))
    return False
