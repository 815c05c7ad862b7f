"""What the dashboard's two sections share: :class:`Section`, their base class, the checks of
the inputs that are not model parameters and the texts of ``app/text/``."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from functools import cache
from importlib import resources
from typing import Any, ClassVar, TypeVar

import panel as pn
import param

from autobalancer.errors import AutobalancerError, ParameterError
from autobalancer.parameters import ParameterSet
from autobalancer.presets import load, parse

from .background import Job
from .state import Inputs
from .widgets import (
    ParameterPanel,
    PromptFloatSlider,
    case_download,
    case_filename,
    label,
    preset_names,
)

__all__ = ["Section", "checked_int", "checked_time", "help_text"]

T = TypeVar("T")


@cache
def help_text(name: str) -> str:
    """The Markdown text ``app/text/{name}.md`` (package data of ``autobalancer.app``)."""
    return (resources.files("autobalancer.app") / "text" / f"{name}.md").read_text("utf-8")


def checked_int(value: int | None, name: str, low: int, high: int) -> int:
    """``value`` if it is an integer from ``low`` to ``high``, else a ParameterError."""
    if value is None or not low <= value <= high:
        raise ParameterError(f"{name} must be an integer from {low} to {high} (got {value!r})")
    return int(value)


def checked_time(value: float | None, name: str, high: float) -> float:
    """``value`` if it is a time > 0 and <= ``high`` s, else a ParameterError."""
    if value is None or not (math.isfinite(value) and 0 < value <= high):
        raise ParameterError(f"{name} must be > 0 s and <= {high:g} s (got {value!r})")
    return float(value)


class Section(ABC):
    """One section of the page: a preset, its model parameters as sliders and in a
    collapsed card, reset, the alert for invalid inputs and the parameters' download.

    A subclass sets the class attributes, builds its plots after ``super().__init__`` and
    implements :meth:`recompute`; it has a :attr:`job` (its progress goes below the
    sliders) and a :attr:`download_data`. Results follow a released slider or an entered
    value (the inputs' ``value_throttled``) and an entered model parameter.

    Attributes
    ----------
    base : ParameterSet
        The preset's parameters (what *Reset to preset* puts back).
    params : ParameterSet
        The parameters of the results shown (the subclass keeps it up to date).
    preset : pn.widgets.Select
        The section's presets; choosing one loads it (:meth:`load_preset`).
    inputs : Inputs
        The values of the sliders; a change recomputes the section (:meth:`refresh`).
    sliders : dict[str, PromptFloatSlider]
        A slider for each input, built from its Spec (caption, range, tooltip).
    parameters : ParameterPanel
        The other model parameters, typed (the counts in :attr:`fixed` shown, not editable).
    reset : pn.widgets.Button
        *Reset to preset* (:meth:`reset_inputs`).
    alert : pn.pane.Alert
        Visible only while an input is invalid.
    download_parameters : pn.widgets.FileDownload
        The parameters shown, as a preset file (TOML) named after them (:meth:`filename`).
    upload : pn.widgets.FileInput
        A preset file to start from (:meth:`load_file`): what :attr:`download_parameters`
        wrote, or one written by hand.
    """

    #: The section's model and the class of its sliders' values.
    model: ClassVar[type[ParameterSet]]
    Inputs: ClassVar[type[Inputs]]
    #: What a preset of the section is, in words ("two-ball friction").
    kind: ClassVar[str]
    #: Counts the section's plots depend on: shown in the card, not editable.
    fixed: ClassVar[frozenset[str]]
    #: Further keywords of each slider by input (format, CSS classes).
    slider_options: ClassVar[dict[str, dict[str, Any]]] = {}
    #: Title and file name (its start: :meth:`filename`) of the parameters' download.
    parameters_title: ClassVar[str]
    parameters_file: ClassVar[str]
    #: Follows the alert's message: what the plots show meanwhile.
    kept: ClassVar[str] = ""

    job: Job
    download_data: pn.widgets.FileDownload

    def __init__(self, preset: str) -> None:
        self.base: ParameterSet = self._load(preset)
        self.params: ParameterSet = self.base
        self.preset = pn.widgets.Select(
            **label("preset"),
            options=preset_names(self.model.model, self.accepts),
            value=preset,
            sizing_mode="stretch_width",
        )
        self.preset.param.watch(lambda event: self.load_preset(event.new), "value")
        self.inputs = self.Inputs(self.base)
        self.parameters = ParameterPanel(
            self.base, exclude=self.inputs.fields(), fixed=self.fixed, on_change=self.refresh
        )
        self.sliders = {
            name: PromptFloatSlider.from_param(
                self.inputs.param[name],
                throttled=True,  # the inputs follow a released slider or an entered value
                sizing_mode="stretch_width",
                **self.slider_options.get(name, {}),
            )
            for name in self.inputs.names()
        }
        self.reset = pn.widgets.Button(**label("Reset to preset"))
        self.reset.on_click(lambda _event: self.reset_inputs())
        self.alert = pn.pane.Alert("", alert_type="danger", visible=False)
        self.download_parameters = case_download(
            lambda: self.params.to_toml(self.parameters_title),
            lambda: self.filename(self.parameters_file, "toml"),
            "Download parameters (TOML)",
        )
        self.upload = pn.widgets.FileInput(
            accept=".toml", multiple=False, sizing_mode="stretch_width"
        )
        self.upload.param.watch(
            lambda event: self.load_file(self.upload.filename or "the file", event.new), "value"
        )
        names = list(self.sliders)
        # Every setting recomputes, also of an unchanged value (reset with only typed
        # parameters changed); a setting of several inputs at once recomputes once.
        self.inputs.param.watch(lambda *_events: self.refresh(), names, onlychanged=False)
        self.inputs.param.watch(self._new_range, names, what="softbounds")

    @staticmethod
    @abstractmethod
    def accepts(params: ParameterSet) -> bool:
        """Whether the section can show a preset's ``params``."""

    @staticmethod
    @abstractmethod
    def case(params: ParameterSet) -> dict[str, float | tuple[float, ...]]:
        """The section's main inputs in ``params`` by short ASCII names (``omega``, ``D``):
        what names a download's file (:meth:`filename`)."""

    def filename(
        self,
        stem: str,
        suffix: str,
        params: ParameterSet | None = None,
        keep: str = "",
        **extra: float,
    ) -> str:
        """The file name of a download of the results of ``params`` (default: those shown):
        ``stem``, the values of :meth:`case` (only those named in ``keep``, a space-separated
        list, if given: the inputs the data depend on), then ``extra`` values (e.g. a seed)
        and ``.suffix``."""
        values = self.case(self.params if params is None else params)
        if keep:
            values = {name: values[name] for name in keep.split()}
        return case_filename(stem, {**values, **extra}, suffix)

    @abstractmethod
    def recompute(self, params: ParameterSet) -> None:
        """Show the results of the valid parameters ``params`` (and hide the alert)."""

    def controls(self, *extra: pn.viewable.Viewable) -> list[pn.viewable.Viewable]:
        """The section's inputs: preset, sliders, ``extra``, the progress (bar and line) of
        :attr:`job`, the parameter card, reset and the downloads of the parameters and of
        :attr:`download_data`."""
        return [
            self.preset,
            *self.sliders.values(),
            *extra,
            self.job.view,
            self.parameters.card,
            self.reset,
            self.download_parameters,
            pn.pane.Markdown("Start from a parameter file (TOML):", margin=(5, 10, 0, 10)),
            self.upload,
            self.download_data,
        ]

    def refresh(self) -> bool:
        """Recompute the section from its inputs (sliders and card); False (and the alert
        shown, the plots keeping the last valid results) if one of them is invalid."""
        return self.refresh_from(self.base)

    def refresh_from(self, base: ParameterSet) -> bool:
        """:meth:`refresh` with the inputs applied to ``base``."""
        try:
            params = self.inputs.apply(self.parameters.apply(base))
            if not self.accepts(params):
                raise ParameterError(f"these parameters are not a {self.kind} preset")
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.recompute(params)
        return True

    def load_preset(self, name: str) -> None:
        """Start from preset ``name``: its values in every input (recomputes the section)."""
        try:
            base = self._load(name)
        except AutobalancerError as exc:
            self._invalid(exc)
            return
        self.base = base
        self.reset_inputs()

    def load_file(self, filename: str, content: bytes | None) -> bool:
        """Start from the preset file ``filename`` with ``content`` (its values in every
        input, recomputing the section); False (and the alert shown) if it is not a valid
        preset of this section."""
        if content is None:
            return False
        try:
            try:
                text = content.decode("utf-8")
            except UnicodeDecodeError:
                raise ParameterError(f"'{filename}' is not a UTF-8 text file") from None
            params = parse(text, filename).params
            if not self.accepts(params):
                raise ParameterError(f"'{filename}' is not a {self.kind} preset")
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.base = params
        self.reset_inputs()
        return True

    def reset_inputs(self) -> None:
        """Put every input back to the preset value (recomputes the section)."""
        self.parameters.show(self.base)
        self.inputs.show(self.base)

    def _load(self, name: str) -> ParameterSet:
        params = load(name).params
        if not self.accepts(params):
            raise ParameterError(f"preset '{name}' is not a {self.kind} preset")
        return params

    def _new_range(self, event: param.parameterized.Event) -> None:
        start, end = event.new
        self.sliders[event.name].param.update(start=start, end=end)

    def checked(self, read: Callable[[], T]) -> T | None:
        """``read()`` (the checked value of inputs that are not model parameters) with the
        alert hidden; or None with the alert showing why, if it raises."""
        try:
            value = read()
        except AutobalancerError as exc:
            self._invalid(exc)
            return None
        self.alert.visible = False
        return value

    def _invalid(self, exc: AutobalancerError) -> None:
        self.alert.object = f"**Invalid input:** {exc}.{self.kept}"
        self.alert.visible = True
