r"""Typed, validated, documented model parameters.

A model's parameters are a frozen dataclass deriving from :class:`ParameterSet`.
Each field is declared with :func:`param`, which records its unit, a one-line
description and its allowed range, and what an input for it needs: its symbol as
the papers write it, a label in words and the useful range of a slider (soft
bounds, inside the allowed range). Values are checked when the object is
built; a non-physical value raises :class:`~autobalancer.errors.ParameterError`
naming the parameter and its allowed range.

Per-item parameters (one value per ball, per support, per balancer ...) name
the field that holds their count (``per="balls"``) or a fixed count
(``per=2``). A single value given for such a parameter applies to every item;
values are stored as tuples, so a parameter set is hashable and can key a cache.

All values are SI: kg, m, s, rad, N. A nonzero value must lie between :data:`MAGNITUDE`
and its reciprocal in size: in SI no rotor comes near either (a gram is 1e-3 kg, a stiff
bearing 1e10 N/m), and products of a few parameters (a centrifugal force
:math:`m\omega^2 l`, a disk's inertia :math:`MR^2`) then stay far inside the range of
floating-point numbers, where 1e308 alone would overflow them.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Self

from autobalancer.errors import ParameterError

__all__ = ["MAGNITUDE", "ParameterSet", "Spec", "check_integer", "check_number", "param"]

#: Largest size of a parameter's value, and the reciprocal of the smallest nonzero one.
MAGNITUDE = 1e50


@dataclass(frozen=True)
class Spec:
    """What a parameter means and which values it may take.

    ``gt``, ``ge``, ``lt``, ``le`` are the hard bounds that validation enforces; ``soft`` is
    the useful range of a slider (lower, upper; in ``unit``, inside the hard bounds), or None
    where there is none (e.g. positions on the shaft, whose range is its length). ``symbol``
    is the parameter's symbol as the papers write it (empty if they have none; per-item
    parameters without the item's index) and ``label`` its name in words.
    """

    unit: str
    description: str
    symbol: str = ""
    label: str = ""
    soft: tuple[float, float] | None = None
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    per: str | int | None = None
    integer: bool = False

    def range_text(self) -> str:
        """Human-readable allowed range, e.g. ``> 0`` or ``>= 0 and <= 1``."""
        parts = []
        for op, bound in ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le)):
            if bound is not None:
                parts.append(f"{op} {bound:g}")
        text = " and ".join(parts) if parts else "finite"
        if self.integer:
            return f"an integer {text} {self.unit}".rstrip()
        zero = "0 or " if self.admits(0.0) else ""
        return f"{text} {self.unit}".rstrip() + f", {zero}from 1e-50 to 1e50 in size"

    def admits(self, value: float) -> bool:
        """True when ``value`` is finite and inside the allowed range."""
        if not math.isfinite(value):
            return False
        if self.integer and value != int(value):
            return False
        if not self.integer and value != 0 and not 1 / MAGNITUDE <= abs(value) <= MAGNITUDE:
            return False
        return not (
            (self.gt is not None and not value > self.gt)
            or (self.ge is not None and not value >= self.ge)
            or (self.lt is not None and not value < self.lt)
            or (self.le is not None and not value <= self.le)
        )


def param(
    default: Any,
    unit: str,
    description: str,
    *,
    symbol: str = "",
    label: str = "",
    soft: tuple[float, float] | None = None,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    per: str | int | None = None,
    integer: bool = False,
) -> Any:
    """Declare a dataclass field of a :class:`ParameterSet` (keywords: see :class:`Spec`)."""
    spec = Spec(
        unit,
        description,
        symbol=symbol,
        label=label,
        soft=soft,
        gt=gt,
        ge=ge,
        lt=lt,
        le=le,
        per=per,
        integer=integer,
    )
    if isinstance(default, list | tuple):
        default_tuple = tuple(default)
        return dataclasses.field(default_factory=lambda: default_tuple, metadata={"spec": spec})
    return dataclasses.field(default=default, metadata={"spec": spec})


def check_integer(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int where it is an integer from ``low`` to ``high`` (an argument of
    an analysis, e.g. a count of runs or points); else a ParameterError naming ``name``
    and the range."""
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (number and math.isfinite(value) and value == int(value) and low <= value <= high):
        raise ParameterError(f"{name} must be from {low:g} to {high:g}, an integer (got {value!r})")
    return int(value)


def check_number(
    name: str,
    value: Any,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
) -> float:
    """``value`` as a float where it is a finite number inside the bounds and, if nonzero,
    from 1/:data:`MAGNITUDE` to :data:`MAGNITUDE` in size (an argument of an analysis, e.g.
    a time); else a ParameterError naming ``name`` and the range."""
    spec = Spec(unit, "", gt=gt, ge=ge, le=le)
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (number and spec.admits(float(value))):
        raise ParameterError(f"{name} must be {spec.range_text()} (got {value!r})")
    return float(value)


def _as_number(name: str, value: Any, spec: Spec) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParameterError(
                f"parameter '{name}' must be a number {spec.range_text()} (got {value!r})"
            ) from None
    if not spec.admits(float(value)):
        raise ParameterError(f"parameter '{name}' must be {spec.range_text()} (got {value!r})")
    return int(value) if spec.integer else float(value)


@dataclass(frozen=True)
class ParameterSet:
    """Base class of a model's parameters; subclasses are frozen dataclasses."""

    model: ClassVar[str] = ""

    def __post_init__(self) -> None:
        counts: dict[str, int] = {}
        specs = self.specs()
        # Scalars first, since they give the counts of the per-item parameters.
        for name, spec in specs.items():
            if spec.per is None:
                value = _as_number(name, getattr(self, name), spec)
                object.__setattr__(self, name, value)
                if spec.integer:
                    counts[name] = int(value)
        for name, spec in specs.items():
            if spec.per is None:
                continue
            count = spec.per if isinstance(spec.per, int) else counts[spec.per]
            raw = getattr(self, name)
            items = list(raw) if isinstance(raw, list | tuple) else [raw]
            if len(items) == 1 and count != 1:
                items = items * count
            if len(items) != count:
                what = f"'{spec.per}' = {count}" if isinstance(spec.per, str) else str(count)
                raise ParameterError(
                    f"parameter '{name}' needs one value or {count} values ({what}), "
                    f"got {len(items)}"
                )
            values = tuple(_as_number(name, v, spec) for v in items)
            object.__setattr__(self, name, values)
        self.check()

    def check(self) -> None:
        """Cross-parameter checks; subclasses override and raise ParameterError."""

    @classmethod
    def specs(cls) -> dict[str, Spec]:
        """The parameters of this model, by name, in declaration order."""
        return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls)}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Self:
        """Build from a mapping of parameter names to values; unknown names are errors."""
        specs = cls.specs()
        unknown = sorted(set(values) - set(specs))
        if unknown:
            raise ParameterError(
                f"unknown parameter '{unknown[0]}' for the {cls.model} model; "
                f"known: {', '.join(specs)}"
            )
        return cls(**dict(values))

    def replace(self, **overrides: Any) -> Self:
        """A copy with some parameters changed (validated again)."""
        values = self.to_dict()
        specs = self.specs()
        # A changed count re-broadcasts per-item values that are all equal (and gives
        # items counted from none their declared default).
        fields = {f.name: f for f in dataclasses.fields(self)}
        for name, spec in specs.items():
            if isinstance(spec.per, str) and spec.per in overrides and name not in overrides:
                items = values[name]
                if _is_zero(overrides[spec.per]):
                    values[name] = []
                elif not items:  # from none to some: the declared default
                    field = fields[name]
                    values[name] = (
                        field.default_factory()
                        if field.default is dataclasses.MISSING
                        else field.default
                    )
                elif all(v == items[0] for v in items):
                    values[name] = items[0]
        values.update(overrides)
        return type(self).from_mapping(values)

    def with_assignments(self, assignments: Iterable[str]) -> Self:
        """A copy with ``KEY=VALUE`` overrides applied; lists are comma-separated."""
        specs = self.specs()
        overrides: dict[str, Any] = {}
        for text in assignments:
            key, sep, value = text.partition("=")
            key = key.strip()
            if not sep or not key:
                raise ParameterError(f"--set expects KEY=VALUE, got {text!r}")
            if key not in specs:
                raise ParameterError(
                    f"unknown parameter '{key}' for the {self.model} model; "
                    f"known: {', '.join(specs)}"
                )
            parts = [p.strip() for p in value.split(",")]
            if any(not p for p in parts):
                raise ParameterError(f"parameter '{key}' has an empty value in {text!r}")
            overrides[key] = parts if len(parts) > 1 else parts[0]
        return self.replace(**overrides)

    def to_dict(self) -> dict[str, Any]:
        """Parameter values by name (per-item values as lists), JSON- and TOML-ready."""
        out: dict[str, Any] = {}
        for name in self.specs():
            value = getattr(self, name)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out

    def to_toml(self, title: str = "") -> str:
        """The parameters as a preset file that :func:`autobalancer.presets.load` reads back."""
        lines = [f'model = "{self.model}"']
        if title:
            lines.append(f"title = {_toml_string(title)}")
        lines += ["", "[parameters]"]
        specs = self.specs()
        for name, value in self.to_dict().items():
            lines.append(f"{name} = {_toml_value(value)}  # {specs[name].unit}".rstrip(" #"))
        return "\n".join(lines) + "\n"


def _is_zero(value: Any) -> bool:
    try:
        return float(value) == 0.0
    except (TypeError, ValueError):
        return False


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))
