"""The inputs of the dashboard's sections as ``param.Parameterized`` classes, declared from
the models' parameter specifications.

Each section keeps the model parameters that it shows as sliders in one :class:`Inputs`
object (:class:`FrictionInputs`, :class:`ShaftInputs`) and builds the sliders from its
parameters (``PromptFloatSlider.from_param``). :func:`spec_number` declares each of them
from the model's :class:`~autobalancer.parameters.Spec`: the caption ("symbol, label
(unit)"), the slider's range (the soft bounds) and the tooltip (the description). The
values themselves are not bounded here: a typed value outside the model's range reaches
:meth:`Inputs.apply`, whose validation names the parameter and its range.
"""

from __future__ import annotations

from typing import Any, TypeVar

import param

from autobalancer.friction.params import FrictionParams
from autobalancer.parameters import ParameterSet, Spec
from autobalancer.presets import shaft_speeds
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "MAX_PAGE_BALANCERS",
    "FrictionInputs",
    "Inputs",
    "ShaftInputs",
    "SpecNumber",
    "spec_label",
    "spec_number",
]

P = TypeVar("P", bound=ParameterSet)


def spec_label(spec: Spec, item: int | None = None, scope: str = "") -> str:
    """An input's caption, "symbol, label (unit)": ``item`` (counted from 0) numbers the
    symbol from 1 (``z_b1``), ``scope`` follows the unit (which items the input sets)."""
    symbol = spec.symbol + ("" if item is None or not spec.symbol else str(item + 1))
    words = f"{symbol}, {spec.label}" if symbol else spec.label
    details = ", ".join(part for part in (spec.unit, scope) if part)
    return f"{words} ({details})" if details else words


class SpecNumber(param.Number):
    """A number input for one model parameter (``field``) or one item of it (``item``,
    counted from 0; None: every item), declared from its ``spec`` by :func:`spec_number`."""

    __slots__ = ["field", "item", "spec"]

    def __init__(
        self,
        field: str | None = None,
        item: int | None = None,
        spec: Spec | None = None,
        **params: Any,
    ) -> None:
        super().__init__(**params)
        self.field, self.item, self.spec = field, item, spec


def spec_number(
    model: type[ParameterSet],
    name: str,
    step: float,
    item: int | None = None,
    scope: str = "",
) -> SpecNumber:
    """An input for the parameter ``name`` of ``model``, declared from its Spec.

    For a per-item parameter it sets item ``item`` (counted from 0), or every item when
    None (the input shows the first). ``step`` is the slider's step in the parameter's
    unit, ``scope`` says in the caption which items it sets. The value may be None (an
    emptied box) or outside the model's range: the model reports it.
    """
    spec = model.specs()[name]
    return SpecNumber(
        field=name,
        item=item,
        spec=spec,
        default=None,
        allow_None=True,
        softbounds=spec.soft,
        step=step,
        label=spec_label(spec, item, scope),
        doc=spec.description,
    )


class Inputs(param.Parameterized):
    """The model parameters a section shows as sliders, one parameter of this class each
    (declared by :func:`spec_number`), starting from the values of ``params``."""

    def __init__(self, params: ParameterSet) -> None:
        super().__init__()
        self.show(params)

    @classmethod
    def names(cls) -> list[str]:
        """The inputs, in the order of their declaration."""
        parameters = cls.param.objects(instance=False).items()
        return [name for name, p in parameters if isinstance(p, SpecNumber)]

    @classmethod
    def fields(cls) -> set[str]:
        """The model parameters that the inputs set."""
        return {cls.param[name].field for name in cls.names()}

    def apply(self, params: P) -> P:
        """``params`` with the inputs' values, validated by the model (it raises
        :class:`~autobalancer.errors.ParameterError` naming the parameter and its range)."""
        overrides: dict[str, Any] = {}
        for name in self.names():
            number, value = self.param[name], getattr(self, name)
            if number.item is None:
                overrides[number.field] = value
            else:
                items = overrides.setdefault(number.field, list(getattr(params, number.field)))
                if number.item < len(items):  # an item the parameters have
                    items[number.item] = value
        return params.replace(**overrides)

    def show(self, params: ParameterSet) -> None:
        """Put the values of ``params`` in the inputs (all at once: one event for the
        section), each slider's range first set by :meth:`soft_bounds`."""
        values = {}
        for name in self.names():
            number = self.param[name]
            value = getattr(params, number.field)
            if isinstance(value, tuple):  # an item the parameters lack shows their last
                value = value[min(number.item or 0, len(value) - 1)]
            values[name] = value
            number.softbounds = self.soft_bounds(name, params, values[name])
        self.param.update(values)

    def soft_bounds(self, name: str, params: ParameterSet, value: float) -> tuple[float, float]:
        """The range of the slider of input ``name`` showing ``value`` of ``params``: the
        soft bounds of its model parameter, widened to include the value."""
        low, high = self.param[name].spec.soft
        return min(low, value), max(high, value)


class FrictionInputs(Inputs):
    """The dry-friction section's sliders: drive speed Ω, Coulomb coefficient μ and viscous
    ball damping c (μ and c of both balls; the caption of c has no room to say so)."""

    omega = spec_number(FrictionParams, "omega", step=0.1)
    mu = spec_number(FrictionParams, "mu", step=1e-5, scope="both balls")
    ball_damping = spec_number(FrictionParams, "ball_damping", step=1e-7)


#: Most balancers the page shows (a position slider each).
MAX_PAGE_BALANCERS = 4


class ShaftInputs(Inputs):
    """The flexible-shaft section's sliders: shaft speed ω, fluid drag D (of the balls of
    every balancer) and the positions z_b1 .. z_b4 of up to :data:`MAX_PAGE_BALANCERS`
    balancers, whose range is the shaft (0 to its length); the sliders of balancers the
    rotor does not have are hidden and set nothing."""

    omega = spec_number(ShaftParams, "omega", step=1.0)
    ball_damping = spec_number(ShaftParams, "ball_damping", step=0.1)
    z1 = spec_number(ShaftParams, "balancer_z", step=0.05, item=0, scope="balancer 1")
    z2 = spec_number(ShaftParams, "balancer_z", step=0.05, item=1, scope="balancer 2")
    z3 = spec_number(ShaftParams, "balancer_z", step=0.05, item=2, scope="balancer 3")
    z4 = spec_number(ShaftParams, "balancer_z", step=0.05, item=3, scope="balancer 4")

    def positions(self, count: int) -> list[float | None]:
        """The first ``count`` balancer positions of the sliders, m."""
        return [getattr(self, f"z{k + 1}") for k in range(count)]

    def soft_bounds(self, name: str, params: ParameterSet, value: float) -> tuple[float, float]:
        """Positions range over the shaft, from its left end to ``shaft_length``, m; the
        speed over the stability diagram's speeds (:func:`~autobalancer.presets.shaft_speeds`,
        rad/s)."""
        field = self.param[name].field
        if field == "balancer_z":
            return 0.0, params.shaft_length
        if field == "omega":
            low, high = shaft_speeds(params.omega)[:2]
            return min(low, value), max(high, value)
        return super().soft_bounds(name, params, value)
