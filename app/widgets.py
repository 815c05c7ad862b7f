"""Widgets shared by the dashboard's sections: captions and the model-parameter panel."""

from __future__ import annotations

from collections.abc import Callable, Collection

import panel as pn
import param

from autobalancer.parameters import ParameterSet
from autobalancer.presets import available, load

__all__ = ["ParameterPanel", "label", "preset_names", "set_throttled"]


def label(text: str) -> dict[str, str]:
    """Widget caption keyword: ``label`` (Panel >= 1.9 deprecates ``name``), else ``name``."""
    return {"label": text} if "label" in pn.widgets.FloatSlider.param else {"name": text}


def set_throttled(widget: pn.widgets.Widget, value: float) -> None:
    """Set ``value`` and ``value_throttled`` together, as a released slider does."""
    with param.edit_constant(widget):
        widget.param.update(value=value, value_throttled=value)


def preset_names(model: str, accept: Callable[[ParameterSet], bool] = lambda p: True) -> list[str]:
    """The shipped presets of ``model`` whose parameters ``accept`` admits."""
    names = []
    for name in available():
        preset = load(name)
        if preset.model == model and accept(preset.params):
            names.append(name)
    return names


def _text(value: object) -> str:
    """A parameter value as the text of its input: numbers with 10 digits, lists by commas."""
    if isinstance(value, tuple | list):
        return ", ".join(_text(v) for v in value)
    if isinstance(value, int):
        return str(value)
    return f"{float(value):.10g}"


class ParameterPanel:
    """A collapsed card listing a model's parameters (except ``exclude``, which the section's
    sliders set) with units and descriptions, one text input each.

    Per-item values are comma-separated (one value applies to every item). Parameters in
    ``fixed`` (counts the section's plots depend on) are shown but not editable.
    :meth:`apply` puts the typed values on a parameter set, validated by the model
    (:meth:`ParameterSet.with_assignments` raises a
    :class:`~autobalancer.errors.ParameterError` naming the parameter and its range).
    ``on_change`` is called with no arguments when a value is entered.
    """

    def __init__(
        self,
        params: ParameterSet,
        exclude: Collection[str],
        fixed: Collection[str],
        on_change: Callable[[], object],
    ) -> None:
        self.inputs: dict[str, pn.widgets.TextInput] = {}
        for name, spec in params.specs().items():
            if name in exclude:
                continue
            unit = f" ({spec.unit})" if spec.unit else ""
            self.inputs[name] = pn.widgets.TextInput(
                **label(f"{name}{unit}: {spec.description}"),
                value=_text(getattr(params, name)),
                disabled=name in fixed,
                sizing_mode="stretch_width",
            )
        self._on_change = on_change
        self._quiet = False
        for widget in self.inputs.values():
            widget.param.watch(self._changed, "value")
        self.card = pn.Card(
            *self.inputs.values(),
            title="Model parameters",
            collapsed=True,
            sizing_mode="stretch_width",
        )

    def _changed(self, _event: param.parameterized.Event) -> None:
        if not self._quiet:
            self._on_change()

    def apply(self, params: ParameterSet) -> ParameterSet:
        """``params`` with every editable input's value (raises ParameterError if invalid)."""
        assignments = [
            f"{name}={widget.value}"
            for name, widget in self.inputs.items()
            if not widget.disabled and widget.value.strip() != _text(getattr(params, name))
        ]
        return params.with_assignments(assignments) if assignments else params

    def show(self, params: ParameterSet) -> None:
        """Put the values of ``params`` in the inputs (e.g. a preset's; no ``on_change``)."""
        self._quiet = True
        try:
            for name, widget in self.inputs.items():
                widget.value = _text(getattr(params, name))
        finally:
            self._quiet = False
