"""Parameter presets: TOML files in ``assets/presets/``, installed as ``autobalancer.preset_files``.

A preset file names its ``model``, a ``title``, a ``[parameters]`` table and may carry
further tables (such as ``[initial]`` conditions) that analyses read by name. The default
preset of each model (:data:`DEFAULTS`) also has a ``[views]`` table: the grids and ranges
the plots show unless told otherwise (:func:`views`), for the dashboard and the export.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any

from autobalancer.errors import PresetError
from autobalancer.friction.params import FrictionParams
from autobalancer.parameters import ParameterSet
from autobalancer.shaft.params import ShaftParams

__all__ = ["DEFAULTS", "MODELS", "Preset", "available", "load", "parse", "views"]

#: Parameter class of each model name a preset may give.
MODELS: dict[str, type[ParameterSet]] = {
    FrictionParams.model: FrictionParams,
    ShaftParams.model: ShaftParams,
}

#: The preset every analysis, view and page of a model starts from.
DEFAULTS: dict[str, str] = {FrictionParams.model: "cd-drive", ShaftParams.model: "flexible-shaft"}


@dataclass(frozen=True)
class Preset:
    """A named, validated parameter set and the extra tables of its file."""

    name: str
    title: str
    params: ParameterSet
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> str:
        return self.params.model


def available() -> list[str]:
    """Names of the presets shipped with the package, sorted."""
    folder = resources.files("autobalancer.preset_files")
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load(name: str) -> Preset:
    """Load and validate a shipped preset by name."""
    names = available()
    if name not in names:
        raise PresetError(f"unknown preset '{name}'; available: {', '.join(names)}")
    text = resources.files("autobalancer.preset_files").joinpath(f"{name}.toml").read_text("utf-8")
    return parse(text, name)


def parse(text: str, name: str = "<string>") -> Preset:
    """Parse preset TOML text; malformed content raises :class:`PresetError`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"preset '{name}' is not valid TOML: {exc}") from None
    model = data.pop("model", None)
    if model not in MODELS:
        raise PresetError(
            f"preset '{name}' must set model to one of {', '.join(MODELS)} (got {model!r})"
        )
    title = data.pop("title", name)
    values = data.pop("parameters", None)
    if not isinstance(values, dict):
        raise PresetError(f"preset '{name}' has no [parameters] table")
    try:
        params = MODELS[model].from_mapping(values)
    except ValueError as exc:
        raise PresetError(f"preset '{name}': {exc}") from None
    return Preset(name=name, title=str(title), params=params, extra=data)


@cache
def views(model: str) -> dict[str, Any]:
    """The ``[views]`` table of the model's default preset: numbers, and ranges
    ``[start, stop, count]`` as tuples ``(float, float, int)``."""
    table = load(DEFAULTS[model]).extra.get("views")
    if not isinstance(table, dict):
        raise PresetError(f"preset '{DEFAULTS[model]}' has no [views] table")
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, list):
            if len(value) != 3:
                raise PresetError(f"views.{key} must be [start, stop, count] (got {value!r})")
            out[key] = (float(value[0]), float(value[1]), int(value[2]))
        else:
            out[key] = value
    return out
